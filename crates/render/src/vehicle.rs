//! One vehicle in the map view: view circle (blue), exploration rays (grey), hazard rays (red),
//! body disc (grey), heading arrow and label, as in the paper's Figures 2 and 3.

use tiny_skia::Pixmap;

use crate::VehicleMark;
use crate::draw::{self, LineStyle};
use crate::map_view::{View, label};
use crate::palette as pal;
use crate::text::{HAlign, VAlign};

/// Draws the vehicle without its label.
pub(crate) fn draw_vehicle(pm: &mut Pixmap, v: &VehicleMark, view: &View) {
    let c = view.px(v.pose.position());
    if !(c.0.is_finite() && c.1.is_finite()) {
        return;
    }
    let view_r = view.len(v.view_radius_m.max(0.0));
    draw::circle(pm, c, view_r, Some(pal::VIEW.with_alpha(40)), None);
    let explo = LineStyle::solid(2.0, pal::EXPLORATION_RAY.with_alpha(235));
    for &e in &v.exploration_ray_ends {
        draw::line(pm, c, view.px(e), &explo);
    }
    let hazard = LineStyle::solid(1.0, pal::HAZARD_RAY.with_alpha(230));
    for &e in &v.hazard_ray_ends {
        draw::line(pm, c, view.px(e), &hazard);
    }
    draw::circle(pm, c, view_r, None, Some(&LineStyle::solid(2.0, pal::VIEW)));
    let body_r = view.len(v.body_radius_m.max(0.0)).max(3.0);
    draw::circle(
        pm,
        c,
        body_r,
        Some(pal::BODY),
        Some(&LineStyle::solid(1.0, pal::BODY_EDGE)),
    );
    let yaw = v.pose.yaw_rad;
    if yaw.is_finite() {
        let len = (2.2 * body_r).max(12.0);
        let tip = (c.0 + len * yaw.cos() as f32, c.1 - len * yaw.sin() as f32);
        let width = (0.25 * body_r).clamp(2.0, 4.0);
        draw::arrow(pm, c, tip, width, (0.45 * len).max(6.0), pal::HEADING);
    }
}

/// The vehicle's label, up and right of the body; drawn after every vehicle so none hides one.
pub(crate) fn draw_vehicle_label(pm: &mut Pixmap, v: &VehicleMark, view: &View) {
    let c = view.px(v.pose.position());
    if v.label.is_empty() || !(c.0.is_finite() && c.1.is_finite()) {
        return;
    }
    let body_r = view.len(v.body_radius_m.max(0.0)).max(3.0);
    let anchor = (c.0 + 0.8 * body_r + 3.0, c.1 - 0.8 * body_r - 3.0);
    label(pm, &v.label, anchor, 12.0, (HAlign::Left, VAlign::Bottom));
}
