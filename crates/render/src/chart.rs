//! Line charts: axes with 1-2-5 ticks, grid, labels, title, legend, solid and dashed series.

use tiny_skia::{LineCap, Pixmap, PixmapPaint, Transform};

use crate::draw::{self, LineStyle, Px};
use crate::map_view::MAX_SIDE_PX;
use crate::palette::{self as pal, Rgba};
use crate::text::{self, HAlign, VAlign};
use crate::ticks::{self, Range};
use crate::{Chart, RenderError, legend};

const TITLE_PX: f32 = 15.0;
const LABEL_PX: f32 = 12.0;
pub(crate) const TICK_PX: f32 = 11.0;
pub(crate) const SERIES_WIDTH_PX: f32 = 2.0;
const DASH_PX: [f32; 2] = [7.0, 4.0];
/// Fraction of the data span left free at each end of an axis.
const PAD: f64 = 0.04;

/// Plot area in pixels and the data ranges it shows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub(crate) left: f32,
    pub(crate) top: f32,
    pub(crate) right: f32,
    pub(crate) bottom: f32,
    pub(crate) x: Range,
    pub(crate) y: Range,
}

impl Frame {
    pub(crate) fn width(&self) -> f32 {
        self.right - self.left
    }

    pub(crate) fn height(&self) -> f32 {
        self.bottom - self.top
    }

    /// Data to pixels relative to the plot's top-left corner.
    pub(crate) fn local(&self, p: [f64; 2]) -> Option<Px> {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let fx = (p[0] - self.x.lo) / self.x.span();
        let fy = (p[1] - self.y.lo) / self.y.span();
        let x = (fx * f64::from(self.width())).clamp(-1e6, 1e6) as f32;
        let y = ((1.0 - fy) * f64::from(self.height())).clamp(-1e6, 1e6) as f32;
        Some((x, y))
    }
}

/// Draws the chart onto a new pixmap.
pub fn draw_chart(chart: &Chart) -> Result<Pixmap, RenderError> {
    let (w, h) = chart.size_px;
    if w == 0 || h == 0 || w > MAX_SIDE_PX || h > MAX_SIDE_PX {
        return Err(RenderError::BadSize(w, h));
    }
    let mut pm = Pixmap::new(w, h).ok_or(RenderError::BadSize(w, h))?;
    pm.fill(pal::PAPER.color());

    let all = || chart.series.iter().flat_map(|s| s.points.iter());
    let x = Range::of(all().map(|p| p[0]), PAD);
    let y = Range::of(all().map(|p| p[1]), PAD);

    let has_title = !chart.title.trim().is_empty();
    let top = if has_title { 36.0 } else { 14.0 };
    let bottom_band = 10.0
        + TICK_PX
        + 8.0
        + if chart.x_label.is_empty() {
            0.0
        } else {
            LABEL_PX + 10.0
        };
    // The y tick labels decide the left margin; their count depends on the plot height.
    let plot_h_guess = h as f32 - top - bottom_band;
    let (y_step, y_ticks) = ticks::ticks(y, tick_target(plot_h_guess, 45.0));
    let y_labels: Vec<String> = y_ticks
        .iter()
        .map(|&t| ticks::tick_label(t, y_step))
        .collect();
    let y_label_w = y_labels
        .iter()
        .map(|s| text::text_width(s, TICK_PX))
        .fold(0.0, f32::max);
    let left = 12.0
        + y_label_w
        + 8.0
        + if chart.y_label.is_empty() {
            0.0
        } else {
            LABEL_PX + 10.0
        };
    let frame = Frame {
        left: left.round(),
        top,
        right: (w as f32 - 18.0).round(),
        bottom: (h as f32 - bottom_band).round(),
        x,
        y,
    };
    if has_title {
        let mut size = TITLE_PX;
        let tw = text::text_width(chart.title.trim(), size);
        let avail = w as f32 - 20.0;
        if tw > avail && tw > 0.0 {
            size = (size * avail / tw).max(8.0);
        }
        text::draw_text(
            &mut pm,
            chart.title.trim(),
            (w as f32 / 2.0, 18.0),
            size,
            pal::TEXT,
            (HAlign::Center, VAlign::Middle),
        );
    }
    if frame.width() < 20.0 || frame.height() < 20.0 {
        return Ok(pm); // too small for a plot: the title is all there is room for
    }
    let (x_step, x_ticks) = ticks::ticks(x, tick_target(frame.width(), 80.0));
    draw_grid_and_axes(&mut pm, &frame, (&x_ticks, x_step), (&y_ticks, &y_labels));
    draw_axis_labels(&mut pm, chart, &frame);
    draw_series(&mut pm, chart, &frame);
    legend::draw_legend(&mut pm, chart, &frame);
    Ok(pm)
}

fn tick_target(length_px: f32, spacing_px: f32) -> usize {
    ((length_px / spacing_px).floor().max(2.0) as usize).min(10)
}

/// A crisp 1 px line coordinate.
fn crisp(v: f32) -> f32 {
    v.floor() + 0.5
}

fn draw_grid_and_axes(pm: &mut Pixmap, f: &Frame, xt: (&[f64], f64), yt: (&[f64], &[String])) {
    let grid = LineStyle {
        cap: LineCap::Butt,
        ..LineStyle::solid(1.0, pal::GRID)
    };
    let tick = LineStyle {
        cap: LineCap::Butt,
        ..LineStyle::solid(1.0, pal::AXIS)
    };
    let (x_ticks, x_step) = xt;
    for &t in x_ticks {
        let Some((lx, _)) = f.local([t, f.y.lo]) else {
            continue;
        };
        let px = crisp(f.left + lx);
        draw::line(pm, (px, f.top), (px, f.bottom), &grid);
        draw::line(pm, (px, f.bottom), (px, f.bottom + 4.0), &tick);
        text::draw_text(
            pm,
            &ticks::tick_label(t, x_step),
            (px, f.bottom + 7.0),
            TICK_PX,
            pal::TEXT_MUTED,
            (HAlign::Center, VAlign::Top),
        );
    }
    let (y_ticks, y_labels) = yt;
    for (&t, label) in y_ticks.iter().zip(y_labels) {
        let Some((_, ly)) = f.local([f.x.lo, t]) else {
            continue;
        };
        let py = crisp(f.top + ly);
        draw::line(pm, (f.left, py), (f.right, py), &grid);
        draw::line(pm, (f.left - 4.0, py), (f.left, py), &tick);
        text::draw_text(
            pm,
            label,
            (f.left - 7.0, py),
            TICK_PX,
            pal::TEXT_MUTED,
            (HAlign::Right, VAlign::Middle),
        );
    }
    let (l, t, r, b) = (crisp(f.left), crisp(f.top), crisp(f.right), crisp(f.bottom));
    draw::polygon(
        pm,
        &[(l, t), (r, t), (r, b), (l, b)],
        None,
        Some(&LineStyle {
            cap: LineCap::Butt,
            ..LineStyle::solid(1.0, pal::AXIS)
        }),
    );
}

fn draw_axis_labels(pm: &mut Pixmap, chart: &Chart, f: &Frame) {
    if !chart.x_label.is_empty() {
        let y = f.bottom + 10.0 + TICK_PX + 8.0;
        text::draw_text(
            pm,
            &chart.x_label,
            (0.5 * (f.left + f.right), y),
            LABEL_PX,
            pal::TEXT,
            (HAlign::Center, VAlign::Top),
        );
    }
    if !chart.y_label.is_empty() {
        text::draw_text_vertical(
            pm,
            &chart.y_label,
            (12.0 + 0.5 * LABEL_PX, 0.5 * (f.top + f.bottom)),
            LABEL_PX,
            pal::TEXT,
        );
    }
}

pub(crate) fn series_style(index: usize, dashed: bool) -> (Rgba, Option<&'static [f32]>) {
    (pal::series_color(index), dashed.then_some(&DASH_PX[..]))
}

/// Series are drawn on a transparent layer the size of the plot, so that they are clipped to it.
fn draw_series(pm: &mut Pixmap, chart: &Chart, f: &Frame) {
    let (w, h) = (f.width().max(1.0) as u32, f.height().max(1.0) as u32);
    let Some(mut layer) = Pixmap::new(w, h) else {
        return;
    };
    for (i, s) in chart.series.iter().enumerate() {
        let (color, dash) = series_style(i, s.dashed);
        let style = LineStyle {
            dash,
            ..LineStyle::solid(SERIES_WIDTH_PX, color)
        };
        let mut run: Vec<Px> = Vec::new();
        let flush = |run: &mut Vec<Px>, layer: &mut Pixmap| {
            match run.len() {
                0 => {}
                1 => draw::circle(layer, run[0], 2.5, Some(color), None),
                _ => draw::polyline(layer, run, &style),
            }
            run.clear();
        };
        for &p in &s.points {
            match f.local(p) {
                Some(q) => run.push(q),
                None => flush(&mut run, &mut layer),
            }
        }
        flush(&mut run, &mut layer);
    }
    pm.draw_pixmap(
        f.left as i32,
        f.top as i32,
        layer.as_ref(),
        &PixmapPaint::default(),
        Transform::identity(),
        None,
    );
}
