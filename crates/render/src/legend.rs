//! The legend of a line chart: one row per labelled series, in the plot corner it hides least.

use tiny_skia::{LineCap, Pixmap};

use crate::Chart;
use crate::chart::{Frame, SERIES_WIDTH_PX, TICK_PX, series_style};
use crate::draw::{self, LineStyle, Px};
use crate::palette as pal;
use crate::text::{self, HAlign, VAlign};

/// Draws the legend, if any series has a label and the box fits the plot.
pub(crate) fn draw_legend(pm: &mut Pixmap, chart: &Chart, f: &Frame) {
    let entries: Vec<(usize, &str, bool)> = chart
        .series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.label.trim().is_empty())
        .map(|(i, s)| (i, s.label.trim(), s.dashed))
        .collect();
    if entries.is_empty() {
        return;
    }
    let sample = 26.0;
    let row = 17.0;
    let text_w = entries
        .iter()
        .map(|e| text::text_width(e.1, TICK_PX))
        .fold(0.0, f32::max);
    let box_w = (8.0 + sample + 6.0 + text_w + 8.0).ceil();
    let box_h = 6.0 + row * entries.len() as f32 + 2.0;
    if box_w > f.width() - 16.0 || box_h > f.height() - 16.0 {
        return;
    }
    let (x0, y0) = legend_corner(chart, f, (box_w, box_h));
    let frame = [
        (x0, y0),
        (x0 + box_w, y0),
        (x0 + box_w, y0 + box_h),
        (x0, y0 + box_h),
    ];
    let edge = LineStyle::solid(1.0, pal::GRID.with_alpha(255));
    draw::polygon(pm, &frame, Some(pal::PAPER.with_alpha(225)), Some(&edge));
    for (k, &(i, label, dashed)) in entries.iter().enumerate() {
        let cy = y0 + 6.0 + row * (k as f32 + 0.5);
        let (color, dash) = series_style(i, dashed);
        let style = LineStyle {
            dash,
            cap: LineCap::Butt,
            ..LineStyle::solid(SERIES_WIDTH_PX, color)
        };
        draw::line(pm, (x0 + 8.0, cy), (x0 + 8.0 + sample, cy), &style);
        text::draw_text(
            pm,
            label,
            (x0 + 8.0 + sample + 6.0, cy),
            TICK_PX,
            pal::TEXT,
            (HAlign::Left, VAlign::Middle),
        );
    }
}

/// The plot corner (top right, top left, bottom right, bottom left, in that preference) whose
/// legend box of `size` covers the fewest series points (segments sampled every few pixels).
fn legend_corner(chart: &Chart, f: &Frame, size: (f32, f32)) -> Px {
    let corners = [
        (f.right - 8.0 - size.0, f.top + 8.0),
        (f.left + 8.0, f.top + 8.0),
        (f.right - 8.0 - size.0, f.bottom - 8.0 - size.1),
        (f.left + 8.0, f.bottom - 8.0 - size.1),
    ];
    let mut covered = [0usize; 4];
    for s in &chart.series {
        let pts: Vec<Option<Px>> = s.points.iter().map(|&p| f.local(p)).collect();
        for pair in pts.windows(2) {
            let (Some(a), Some(b)) = (pair[0], pair[1]) else {
                continue;
            };
            let n = ((b.0 - a.0).hypot(b.1 - a.1) / 4.0)
                .ceil()
                .clamp(1.0, 200.0) as usize;
            for k in 0..=n {
                let t = k as f32 / n as f32;
                let (x, y) = (
                    f.left + a.0 + t * (b.0 - a.0),
                    f.top + a.1 + t * (b.1 - a.1),
                );
                for (c, count) in corners.iter().zip(covered.iter_mut()) {
                    let inside = x >= c.0 - 4.0 && x <= c.0 + size.0 + 4.0;
                    if inside && y >= c.1 - 4.0 && y <= c.1 + size.1 + 4.0 {
                        *count += 1;
                    }
                }
            }
        }
        for &q in pts.iter().flatten() {
            let (x, y) = (f.left + q.0, f.top + q.1);
            for (c, count) in corners.iter().zip(covered.iter_mut()) {
                if x >= c.0 && x <= c.0 + size.0 && y >= c.1 && y <= c.1 + size.1 {
                    *count += 1;
                }
            }
        }
    }
    let best = (0..4).min_by_key(|&k| (covered[k], k)).unwrap_or(0);
    corners[best]
}
