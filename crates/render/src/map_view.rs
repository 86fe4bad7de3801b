//! The map-management view (the paper's Figures 2, 3 and 10).

use scoutflow_map::{CELL_SIZE_M, Map, Vec2};
use tiny_skia::{LineCap, Pixmap};

use crate::draw::{self, LineStyle, Px};
use crate::palette::{self as pal, Rgba};
use crate::text::{self, HAlign, VAlign};
use crate::{CellState, MapScene, RenderError, vehicle};

/// The largest side of a picture, pixels.
pub const MAX_SIDE_PX: u32 = 8192;
/// Empty border around the map, pixels.
pub const MARGIN_PX: u32 = 16;
/// Height of the title band at the top when the scene has a title, pixels.
pub const TITLE_BAND_PX: u32 = 30;

/// World-to-pixel mapping: world x right, y up; pixel x right, y down.
#[derive(Debug, Clone, Copy)]
pub(crate) struct View {
    min: Vec2,
    max: Vec2,
    px_per_m: f64,
    left_px: f64,
    top_px: f64,
}

impl View {
    pub(crate) fn px(&self, p: Vec2) -> Px {
        (
            (self.left_px + (p[0] - self.min[0]) * self.px_per_m) as f32,
            (self.top_px + (self.max[1] - p[1]) * self.px_per_m) as f32,
        )
    }

    pub(crate) fn len(&self, m: f64) -> f32 {
        (m * self.px_per_m) as f32
    }
}

#[derive(Debug, Clone, Copy)]
struct Bounds {
    min: Vec2,
    max: Vec2,
}

impl Bounds {
    fn empty() -> Self {
        Self {
            min: [f64::INFINITY; 2],
            max: [f64::NEG_INFINITY; 2],
        }
    }

    fn add(&mut self, p: Vec2, pad: f64) {
        if p[0].is_finite() && p[1].is_finite() && pad.is_finite() {
            for (k, &v) in p.iter().enumerate() {
                self.min[k] = self.min[k].min(v - pad);
                self.max[k] = self.max[k].max(v + pad);
            }
        }
    }

    fn is_empty(&self) -> bool {
        !(self.min[0] <= self.max[0] && self.min[1] <= self.max[1])
    }
}

/// The world rectangle a scene shows: the map's rooms, walls and obstacles; without any, the
/// cells and vehicles; without those, a 1 m square at the origin.
fn world_bounds(scene: &MapScene<'_>) -> Bounds {
    let map = scene.map;
    let half_wall = 0.5 * map.wall_thickness_m.max(0.0);
    let mut b = Bounds::empty();
    for r in &map.rooms {
        b.add(r.min, half_wall);
        b.add(r.max, half_wall);
    }
    for w in &map.walls {
        b.add(w.from, half_wall);
        b.add(w.to, half_wall);
    }
    for o in &map.obstacles {
        for &p in &o.polygon {
            b.add(p, 0.0);
        }
    }
    if b.is_empty() {
        for c in &scene.cells {
            b.add(c.center, 0.5 * CELL_SIZE_M);
        }
        for &c in &scene.transit_cells {
            b.add(c, 0.5 * CELL_SIZE_M);
        }
        for v in &scene.vehicles {
            b.add(
                v.pose.position(),
                v.view_radius_m.max(v.body_radius_m).max(0.0),
            );
        }
    }
    if b.is_empty() {
        b = Bounds {
            min: [0.0, 0.0],
            max: [1.0, 1.0],
        };
    }
    b
}

/// The picture size `render_map` makes for `scene`, pixels (width, height): the map's extent
/// times `px_per_m`, plus [`MARGIN_PX`] on every side and [`TITLE_BAND_PX`] when there is a
/// title. Refused with [`RenderError::BadSize`] when `px_per_m` is not a positive number or a
/// side would be 0 or over [`MAX_SIDE_PX`].
pub fn map_size_px(scene: &MapScene<'_>) -> Result<(u32, u32), RenderError> {
    let s = f64::from(scene.px_per_m);
    if !(s.is_finite() && s > 0.0) {
        return Err(RenderError::BadSize(0, 0));
    }
    let b = world_bounds(scene);
    // Rounded up, but not for the last bits of a float (10.100000000000001 m at 10 px/m).
    let px = |m: f64| (m * s - 1e-6).ceil();
    let w = px(b.max[0] - b.min[0]) + 2.0 * f64::from(MARGIN_PX);
    let h = px(b.max[1] - b.min[1]) + 2.0 * f64::from(MARGIN_PX) + title_band(scene);
    let clamp = |v: f64| {
        if v.is_finite() {
            v.clamp(0.0, f64::from(u32::MAX)) as u32
        } else {
            u32::MAX
        }
    };
    let (wu, hu) = (clamp(w), clamp(h));
    if wu == 0 || hu == 0 || wu > MAX_SIDE_PX || hu > MAX_SIDE_PX {
        return Err(RenderError::BadSize(wu, hu));
    }
    Ok((wu, hu))
}

fn title_band(scene: &MapScene<'_>) -> f64 {
    if scene.title.trim().is_empty() {
        0.0
    } else {
        f64::from(TITLE_BAND_PX)
    }
}

/// Draws the scene onto a new pixmap.
pub fn draw_map(scene: &MapScene<'_>) -> Result<Pixmap, RenderError> {
    let (w, h) = map_size_px(scene)?;
    let mut pm = Pixmap::new(w, h).ok_or(RenderError::BadSize(w, h))?;
    pm.fill(pal::BACKGROUND.color());
    let b = world_bounds(scene);
    let view = View {
        min: b.min,
        max: b.max,
        px_per_m: f64::from(scene.px_per_m),
        left_px: f64::from(MARGIN_PX),
        top_px: f64::from(MARGIN_PX) + title_band(scene),
    };
    let map = scene.map;
    draw_floors(&mut pm, map, &view);
    draw_cells(&mut pm, scene, &view);
    draw_obstacles(&mut pm, map, &view);
    draw_walls_and_doors(&mut pm, map, &view);
    draw_paths(&mut pm, scene, &view);
    for v in &scene.vehicles {
        vehicle::draw_vehicle(&mut pm, v, &view);
    }
    for v in &scene.vehicles {
        vehicle::draw_vehicle_label(&mut pm, v, &view);
    }
    draw_room_ids(&mut pm, map, &view);
    draw_title(&mut pm, &scene.title);
    Ok(pm)
}

fn rect_px(view: &View, min: Vec2, max: Vec2) -> (Px, Px) {
    let tl = view.px([min[0], max[1]]);
    let br = view.px([max[0], min[1]]);
    (tl, (br.0 - tl.0, br.1 - tl.1))
}

fn draw_floors(pm: &mut Pixmap, map: &Map, view: &View) {
    for r in &map.rooms {
        let (tl, size) = rect_px(view, r.min, r.max);
        draw::fill_rect(pm, tl, size, pal::FLOOR);
    }
}

fn draw_cells(pm: &mut Pixmap, scene: &MapScene<'_>, view: &View) {
    let side = view.len(CELL_SIZE_M);
    let inset = if side >= 4.0 {
        (0.05 * side).clamp(0.5, 1.5)
    } else {
        0.0
    };
    let square = |pm: &mut Pixmap, c: Vec2, color: Rgba| {
        let (x, y) = view.px(c);
        let half = 0.5 * side - inset;
        draw::fill_rect(pm, (x - half, y - half), (2.0 * half, 2.0 * half), color);
    };
    for cell in &scene.cells {
        match cell.state {
            CellState::Unexplored => square(pm, cell.center, pal::UNEXPLORED),
            CellState::Explored => square(pm, cell.center, pal::EXPLORED),
            CellState::Blocked => {}
        }
    }
    for &c in &scene.transit_cells {
        square(pm, c, pal::TRANSIT);
    }
}

fn draw_obstacles(pm: &mut Pixmap, map: &Map, view: &View) {
    let edge = LineStyle::solid(1.5, pal::OBSTACLE_EDGE);
    for o in &map.obstacles {
        let pts: Vec<Px> = o.polygon.iter().map(|&p| view.px(p)).collect();
        draw::polygon(pm, &pts, Some(pal::OBSTACLE), Some(&edge));
    }
}

fn wall_width_px(map: &Map, view: &View) -> f32 {
    let w = view.len(map.wall_thickness_m);
    if w.is_finite() { w.max(2.0) } else { 2.0 }
}

fn draw_walls_and_doors(pm: &mut Pixmap, map: &Map, view: &View) {
    let width = wall_width_px(map, view);
    let wall = LineStyle {
        cap: LineCap::Square,
        ..LineStyle::solid(width, pal::WALL)
    };
    for w in &map.walls {
        draw::line(pm, view.px(w.from), view.px(w.to), &wall);
    }
    let dash = [4.0, 3.0];
    let door = LineStyle {
        dash: Some(&dash),
        cap: LineCap::Butt,
        ..LineStyle::solid((0.5 * width).max(1.5), pal::DOOR.with_alpha(200))
    };
    let jamb = LineStyle {
        cap: LineCap::Butt,
        ..LineStyle::solid(1.5, pal::DOOR)
    };
    for d in &map.doors {
        let (a, b) = (view.px(d.from), view.px(d.to));
        draw::line(pm, a, b, &door);
        // Short jambs across the opening's ends.
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len > 1e-3 {
            let (nx, ny) = (-dy / len * width, dx / len * width);
            for p in [a, b] {
                draw::line(pm, (p.0 - nx, p.1 - ny), (p.0 + nx, p.1 + ny), &jamb);
            }
        }
    }
}

fn draw_paths(pm: &mut Pixmap, scene: &MapScene<'_>, view: &View) {
    let width = view.len(0.05).clamp(2.0, 4.0);
    for path in &scene.paths {
        let style = LineStyle::solid(width, pal::path_color(path.color).with_alpha(220));
        let mut run: Vec<Px> = Vec::new();
        for &p in &path.points {
            let q = view.px(p);
            if q.0.is_finite() && q.1.is_finite() {
                run.push(q);
            } else {
                draw::polyline(pm, &run, &style);
                run.clear();
            }
        }
        draw::polyline(pm, &run, &style);
    }
}

/// Text on a translucent white backdrop, so it reads over cells and rays.
pub(crate) fn label(pm: &mut Pixmap, s: &str, anchor: Px, size_px: f32, align: (HAlign, VAlign)) {
    let [x, y, w, h] = text::text_box(s, anchor, size_px, align);
    draw::fill_rect(pm, (x - 2.0, y), (w + 4.0, h), pal::PAPER.with_alpha(190));
    text::draw_text(pm, s, anchor, size_px, pal::TEXT, align);
}

fn draw_room_ids(pm: &mut Pixmap, map: &Map, view: &View) {
    let inner = 0.5 * wall_width_px(map, view) + 3.0;
    for r in &map.rooms {
        let (tl, size) = rect_px(view, r.min, r.max);
        let font_px = (0.45 * view.len(1.0)).clamp(11.0, 18.0);
        if size.0 < 2.0 * inner + font_px || size.1 < 2.0 * inner + font_px {
            continue;
        }
        label(
            pm,
            &r.id,
            (tl.0 + inner + 2.0, tl.1 + inner),
            font_px,
            (HAlign::Left, VAlign::Top),
        );
    }
}

fn draw_title(pm: &mut Pixmap, title: &str) {
    let title = title.trim();
    if title.is_empty() {
        return;
    }
    let avail = pm.width() as f32 - 2.0 * MARGIN_PX as f32;
    let mut size = 15.0_f32;
    let w = text::text_width(title, size);
    if w > avail && w > 0.0 {
        size = (size * avail / w).max(8.0);
    }
    let y = MARGIN_PX as f32 + 0.5 * TITLE_BAND_PX as f32 - 4.0;
    text::draw_text(
        pm,
        title,
        (MARGIN_PX as f32, y),
        size,
        pal::TEXT,
        (HAlign::Left, VAlign::Middle),
    );
}
