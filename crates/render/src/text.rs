//! Text: DejaVu Sans (embedded, licence in `assets/`) rasterised with `ab_glyph` and blended
//! onto the pixmap.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};
use tiny_skia::{Pixmap, PremultipliedColorU8};

use crate::palette::Rgba;

/// The embedded font file (DejaVu Sans, Bitstream Vera licence, see `assets/`).
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Longest text drawn, in characters; the rest is cut (keeps buffers bounded).
const MAX_CHARS: usize = 400;
/// Largest font size drawn, pixels.
const MAX_SIZE_PX: f32 = 160.0;

/// The parsed embedded font, or `None` if it cannot be parsed (then no text is drawn).
pub fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok())
        .as_ref()
}

/// Horizontal placement of a text relative to its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HAlign {
    /// The text starts at the anchor.
    Left,
    /// The text is centred on the anchor.
    Center,
    /// The text ends at the anchor.
    Right,
}

/// Vertical placement of a text relative to its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VAlign {
    /// The top of the line (ascent) is at the anchor.
    Top,
    /// The line is centred on the anchor.
    Middle,
    /// The bottom of the line (descent) is at the anchor.
    Bottom,
}

/// A rasterised line of text: coverage in [0, 1], row-major, with its placement relative to
/// the pen origin (start of the line, on the baseline).
struct Coverage {
    width: usize,
    height: usize,
    values: Vec<f32>,
    /// Pixel offset of column 0 from the pen origin.
    left: i32,
    /// Pixel offset of row 0 from the baseline (negative: above).
    top: i32,
}

fn valid_size(size_px: f32) -> Option<f32> {
    (size_px.is_finite() && size_px >= 1.0).then_some(size_px.min(MAX_SIZE_PX))
}

fn glyph_ids(text: &str, size_px: f32) -> Option<Vec<(GlyphId, f32)>> {
    let font = font()?;
    let scaled = font.as_scaled(PxScale::from(size_px));
    let mut pen_x = 0.0_f32;
    let mut prev: Option<GlyphId> = None;
    let mut out = Vec::new();
    for ch in text.chars().filter(|c| !c.is_control()).take(MAX_CHARS) {
        let id = scaled.glyph_id(ch);
        if let Some(p) = prev {
            pen_x += scaled.kern(p, id);
        }
        out.push((id, pen_x));
        pen_x += scaled.h_advance(id);
        prev = Some(id);
    }
    out.push((GlyphId(0), pen_x)); // sentinel carrying the advance width
    Some(out)
}

/// The advance width of `text` at `size_px`, pixels (0 if nothing would be drawn).
pub fn text_width(text: &str, size_px: f32) -> f32 {
    valid_size(size_px)
        .and_then(|s| glyph_ids(text, s))
        .and_then(|g| g.last().map(|&(_, x)| x))
        .unwrap_or(0.0)
}

/// Ascent (positive, up) and descent (negative, down) of a line at `size_px`, pixels.
fn line_metrics(size_px: f32) -> (f32, f32) {
    match font() {
        Some(f) => {
            let s = f.as_scaled(PxScale::from(size_px));
            (s.ascent(), s.descent())
        }
        None => (0.8 * size_px, -0.2 * size_px),
    }
}

fn rasterize(text: &str, size_px: f32) -> Option<Coverage> {
    let font = font()?;
    let glyphs = glyph_ids(text, size_px)?;
    let n = glyphs.len().saturating_sub(1);
    let outlined: Vec<_> = glyphs[..n]
        .iter()
        .filter_map(|&(id, x)| {
            font.outline_glyph(id.with_scale_and_position(size_px, point(x, 0.0)))
        })
        .collect();
    let mut min = [f32::INFINITY; 2];
    let mut max = [f32::NEG_INFINITY; 2];
    for o in &outlined {
        let b = o.px_bounds();
        min = [min[0].min(b.min.x), min[1].min(b.min.y)];
        max = [max[0].max(b.max.x), max[1].max(b.max.y)];
    }
    if !(min[0].is_finite() && max[0].is_finite() && min[1].is_finite() && max[1].is_finite()) {
        return None;
    }
    let left = min[0].floor() as i32;
    let top = min[1].floor() as i32;
    let width = (max[0].ceil() as i32 - left).max(0) as usize;
    let height = (max[1].ceil() as i32 - top).max(0) as usize;
    let mut values = vec![0.0_f32; width * height];
    for o in &outlined {
        let b = o.px_bounds();
        let ox = b.min.x as i32 - left;
        let oy = b.min.y as i32 - top;
        o.draw(|gx, gy, c| {
            let x = ox + gx as i32;
            let y = oy + gy as i32;
            if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                let v = &mut values[y as usize * width + x as usize];
                *v = (*v + c).min(1.0);
            }
        });
    }
    Some(Coverage {
        width,
        height,
        values,
        left,
        top,
    })
}

/// Blends `color` with `coverage` (0 to 1) over the pixel at (x, y); off-picture pixels are
/// ignored.
pub fn blend_pixel(pixmap: &mut Pixmap, x: i32, y: i32, color: Rgba, coverage: f32) {
    let (w, h) = (pixmap.width() as i32, pixmap.height() as i32);
    if x < 0 || y < 0 || x >= w || y >= h || coverage <= 0.0 {
        return;
    }
    let [r, g, b, a] = color.0;
    let sa = (a as f32 / 255.0) * coverage.min(1.0);
    let idx = (y * w + x) as usize;
    let Some(dst) = pixmap.pixels_mut().get_mut(idx) else {
        return;
    };
    let inv = 1.0 - sa;
    let out_a = sa * 255.0 + dst.alpha() as f32 * inv;
    let mix = |src: u8, d: u8| {
        (src as f32 * sa + d as f32 * inv)
            .round()
            .min(out_a.round())
    };
    let na = out_a.round().clamp(0.0, 255.0);
    let nr = mix(r, dst.red()).clamp(0.0, na);
    let ng = mix(g, dst.green()).clamp(0.0, na);
    let nb = mix(b, dst.blue()).clamp(0.0, na);
    if let Some(c) = PremultipliedColorU8::from_rgba(nr as u8, ng as u8, nb as u8, na as u8) {
        *dst = c;
    }
}

/// Draws one line of `text` with its anchor at pixel (x, y).
pub fn draw_text(
    pixmap: &mut Pixmap,
    text: &str,
    anchor: (f32, f32),
    size_px: f32,
    color: Rgba,
    align: (HAlign, VAlign),
) {
    let Some(size) = valid_size(size_px) else {
        return;
    };
    let Some(cov) = rasterize(text, size) else {
        return;
    };
    let width = text_width(text, size);
    let (ascent, descent) = line_metrics(size);
    let pen_x = match align.0 {
        HAlign::Left => anchor.0,
        HAlign::Center => anchor.0 - 0.5 * width,
        HAlign::Right => anchor.0 - width,
    };
    let baseline = match align.1 {
        VAlign::Top => anchor.1 + ascent,
        VAlign::Middle => anchor.1 + 0.5 * (ascent + descent),
        VAlign::Bottom => anchor.1 + descent,
    };
    let x0 = pen_x.round() as i32 + cov.left;
    let y0 = baseline.round() as i32 + cov.top;
    for row in 0..cov.height {
        for col in 0..cov.width {
            let c = cov.values[row * cov.width + col];
            blend_pixel(pixmap, x0 + col as i32, y0 + row as i32, color, c);
        }
    }
}

/// The pixel box (left, top, width, height) one line of `text` covers when drawn with
/// [`draw_text`] at `anchor` with `align`: advance width by ascent minus descent.
pub fn text_box(text: &str, anchor: (f32, f32), size_px: f32, align: (HAlign, VAlign)) -> [f32; 4] {
    let Some(size) = valid_size(size_px) else {
        return [anchor.0, anchor.1, 0.0, 0.0];
    };
    let width = text_width(text, size);
    let (ascent, descent) = line_metrics(size);
    let left = match align.0 {
        HAlign::Left => anchor.0,
        HAlign::Center => anchor.0 - 0.5 * width,
        HAlign::Right => anchor.0 - width,
    };
    let height = ascent - descent;
    let top = match align.1 {
        VAlign::Top => anchor.1,
        VAlign::Middle => anchor.1 - 0.5 * height,
        VAlign::Bottom => anchor.1 - height,
    };
    [left, top, width, height]
}

/// Draws one line of `text` turned 90 degrees counter-clockwise (reading upwards), centred on
/// pixel (x, y). Used for the y-axis label of charts.
pub fn draw_text_vertical(
    pixmap: &mut Pixmap,
    text: &str,
    center: (f32, f32),
    size_px: f32,
    color: Rgba,
) {
    let Some(size) = valid_size(size_px) else {
        return;
    };
    let Some(cov) = rasterize(text, size) else {
        return;
    };
    let width = text_width(text, size);
    let (ascent, descent) = line_metrics(size);
    // In the unrotated frame: pen origin at u = -width/2, baseline at v = (ascent+descent)/2
    // below the centre. Rotation CCW: screen x = cx + v, screen y = cy - u.
    let u0 = (-0.5 * width).round() as i32 + cov.left;
    let v0 = (0.5 * (ascent + descent)).round() as i32 + cov.top;
    let (cx, cy) = (center.0.round() as i32, center.1.round() as i32);
    for row in 0..cov.height {
        for col in 0..cov.width {
            let c = cov.values[row * cov.width + col];
            let u = u0 + col as i32;
            let v = v0 + row as i32;
            blend_pixel(pixmap, cx + v, cy - u, color, c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_font_parses_and_measures() {
        assert!(font().is_some());
        let w = text_width("Scoutflow", 20.0);
        assert!(w > 40.0 && w < 200.0, "width {w}");
        assert_eq!(text_width("", 20.0), 0.0);
        assert_eq!(text_width("abc", f32::NAN), 0.0);
        // Twice the size, twice the width (within rounding).
        let w2 = text_width("Scoutflow", 40.0);
        assert!((w2 - 2.0 * w).abs() < 1.0);
    }

    #[test]
    fn text_darkens_white_pixels() {
        let mut pm = Pixmap::new(120, 40).unwrap();
        pm.fill(tiny_skia::Color::WHITE);
        draw_text(
            &mut pm,
            "HHH",
            (10.0, 20.0),
            24.0,
            Rgba::rgb(0, 0, 0),
            (HAlign::Left, VAlign::Middle),
        );
        let dark = pm.pixels().iter().filter(|p| p.red() < 64).count();
        assert!(dark > 50, "{dark} dark pixels");
        // Nothing drawn left of the anchor.
        for y in 0..40 {
            assert_eq!(pm.pixel(5, y).unwrap().red(), 255);
        }
    }
}
