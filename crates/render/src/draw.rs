//! Small drawing helpers over `tiny-skia`: every shape in pixel coordinates, nothing drawn
//! (and no panic) for degenerate or non-finite input.

use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, Path, PathBuilder, Pixmap, Rect, Stroke, StrokeDash,
    Transform,
};

use crate::palette::Rgba;

/// A point in pixel coordinates (x right, y down).
pub type Px = (f32, f32);

fn paint(color: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(color.color());
    p.anti_alias = true;
    p
}

fn finite(p: Px) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// How a stroked line looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineStyle<'a> {
    /// Width, pixels.
    pub width_px: f32,
    /// Colour.
    pub color: Rgba,
    /// Dash pattern (on, off, ...), pixels; `None` for a solid line.
    pub dash: Option<&'a [f32]>,
    /// End caps.
    pub cap: LineCap,
}

impl<'a> LineStyle<'a> {
    /// A solid line with round caps.
    pub fn solid(width_px: f32, color: Rgba) -> Self {
        Self {
            width_px,
            color,
            dash: None,
            cap: LineCap::Round,
        }
    }
}

fn stroke_of(style: &LineStyle<'_>) -> Stroke {
    Stroke {
        width: style.width_px,
        line_cap: style.cap,
        line_join: LineJoin::Round,
        dash: style.dash.and_then(|d| StrokeDash::new(d.to_vec(), 0.0)),
        ..Stroke::default()
    }
}

fn stroke(pixmap: &mut Pixmap, path: Option<Path>, style: &LineStyle<'_>) {
    if !(style.width_px.is_finite() && style.width_px > 0.0) {
        return;
    }
    if let Some(path) = path {
        pixmap.stroke_path(
            &path,
            &paint(style.color),
            &stroke_of(style),
            Transform::identity(),
            None,
        );
    }
}

/// Strokes the open polyline through `points` (at least two finite points).
pub fn polyline(pixmap: &mut Pixmap, points: &[Px], style: &LineStyle<'_>) {
    if points.len() < 2 || !points.iter().all(|&p| finite(p)) {
        return;
    }
    let mut pb = PathBuilder::new();
    pb.move_to(points[0].0, points[0].1);
    for p in &points[1..] {
        pb.line_to(p.0, p.1);
    }
    stroke(pixmap, pb.finish(), style);
}

/// Strokes one segment.
pub fn line(pixmap: &mut Pixmap, from: Px, to: Px, style: &LineStyle<'_>) {
    polyline(pixmap, &[from, to], style);
}

/// Fills an axis-aligned rectangle given by its top-left corner and size, pixels.
pub fn fill_rect(pixmap: &mut Pixmap, top_left: Px, size: Px, color: Rgba) {
    if let Some(r) = Rect::from_xywh(top_left.0, top_left.1, size.0, size.1) {
        pixmap.fill_rect(r, &paint(color), Transform::identity(), None);
    }
}

/// Fills and/or outlines the closed polygon through `points` (at least three finite points).
pub fn polygon(
    pixmap: &mut Pixmap,
    points: &[Px],
    fill: Option<Rgba>,
    edge: Option<&LineStyle<'_>>,
) {
    if points.len() < 3 || !points.iter().all(|&p| finite(p)) {
        return;
    }
    let mut pb = PathBuilder::new();
    pb.move_to(points[0].0, points[0].1);
    for p in &points[1..] {
        pb.line_to(p.0, p.1);
    }
    pb.close();
    let Some(path) = pb.finish() else {
        return;
    };
    if let Some(c) = fill {
        pixmap.fill_path(
            &path,
            &paint(c),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    if let Some(style) = edge {
        stroke(pixmap, Some(path), style);
    }
}

/// Fills and/or outlines a circle.
pub fn circle(
    pixmap: &mut Pixmap,
    center: Px,
    radius_px: f32,
    fill: Option<Rgba>,
    edge: Option<&LineStyle<'_>>,
) {
    if !(finite(center) && radius_px.is_finite() && radius_px > 0.0) {
        return;
    }
    let Some(path) = PathBuilder::from_circle(center.0, center.1, radius_px) else {
        return;
    };
    if let Some(c) = fill {
        pixmap.fill_path(
            &path,
            &paint(c),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    if let Some(style) = edge {
        stroke(pixmap, Some(path), style);
    }
}

/// Draws an arrow from `from` to `to` with a filled head of length `head_px`.
pub fn arrow(pixmap: &mut Pixmap, from: Px, to: Px, width_px: f32, head_px: f32, color: Rgba) {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = dx.hypot(dy);
    if !(len.is_finite() && len > 1e-3) {
        return;
    }
    let (ux, uy) = (dx / len, dy / len);
    let head = head_px.min(0.6 * len);
    let base = (to.0 - ux * head, to.1 - uy * head);
    let half = 0.55 * head;
    line(
        pixmap,
        from,
        base,
        &LineStyle {
            cap: LineCap::Butt,
            ..LineStyle::solid(width_px, color)
        },
    );
    polygon(
        pixmap,
        &[
            to,
            (base.0 - uy * half, base.1 + ux * half),
            (base.0 + uy * half, base.1 - ux * half),
        ],
        Some(color),
        None,
    );
}
