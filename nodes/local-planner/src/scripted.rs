//! The classical local planner: nearest-unexplored-sector search and bearing-following transit,
//! both with braking-distance hazard avoidance. It reads only the observation vector (and the
//! setpoint in force), the same information a learned policy gets, so it is a fair baseline.
//!
//! Hazard avoidance: for every hazard ray i (body angle 10 i degrees, distance h_i) the desired
//! velocity's component along the ray is limited to `sqrt(2 a (h_i - d_safe))`, the speed from
//! which the vehicle can still brake before it comes within `d_safe` of the surface; inside
//! `d_safe` the component is pushed negative (repulsion). What remains of the velocity slides
//! along walls and around obstacles. The cuts are repeated, so that between two surfaces the cut
//! for one does not push the vehicle into the other.
//!
//! Search round obstacles: where the chosen sector is blocked face-on, the search slides along the
//! obstacle toward the neighbouring sector it came from and keeps that side until the way opens;
//! a sector whose cells it cannot get to (it stands still for 2 s) is left out for 10 s.
//!
//! Yaw: the body is held at 45 degrees to the room axes ([`AxisYawHold`]), so that lanes and
//! transit legs along the walls are body-diagonal and flown at `sqrt(2)` times the per-axis limit
//! (SPEC.md's `v_diag`). The room axes come from the hazard rays alone: walls are axis-aligned,
//! so the hits of neighbouring rays lie on lines whose directions agree modulo 90 degrees.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use scoutflow_msg::{BodyVelocity, HAZARD_RAYS, LocalAction, SECTORS};
use scoutflow_vehicle::Limits;

use crate::{LocalPolicy, toward};

/// Tuning of the hazard avoidance, shared by search and transit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoidanceParams {
    /// Distance from the vehicle centre to a surface that must not be crossed, metres
    /// (body radius plus margin for lag and pose noise).
    pub d_safe_m: f64,
    /// Deceleration assumed for braking, m/s^2.
    pub brake_mps2: f64,
    /// Repulsion gain inside `d_safe_m`, (m/s) per metre.
    pub repulsion_gain: f64,
    /// Time before the braking takes hold, seconds: the braking curve keeps the distance flown
    /// meanwhile too (0: the search's curve, `sqrt(2 a (h - d_safe))`).
    pub reaction_s: f64,
    /// In a space narrower than `2 d_safe_m` (a ray and the opposite ray together shorter), the
    /// safe distance along that ray is half their sum, but not below this, metres: between two
    /// walls both inside `d_safe_m` (a 1.0 m corridor, 0.9 m between its faces) each would push
    /// the vehicle off at once, the cuts could not all hold, and the last one applied (the
    /// farther wall's) flew it toward the nearer wall; with the shared distance the two pushes
    /// balance on the centre line. At or above `d_safe_m`: off.
    pub squeeze_min_m: f64,
}

impl Default for AvoidanceParams {
    fn default() -> Self {
        Self {
            d_safe_m: 0.6,
            brake_mps2: 0.35,
            repulsion_gain: 1.5,
            reaction_s: 0.0,
            squeeze_min_m: 0.45,
        }
    }
}

/// The body-frame unit vector of hazard ray `i`.
fn ray_dir(i: usize) -> [f64; 2] {
    let a = (i as f64 * 360.0 / HAZARD_RAYS as f64).to_radians();
    [a.cos(), a.sin()]
}

/// Passes over the rays in [`avoid`]: a cut along one ray can add speed toward another (between
/// two surfaces), so the cuts are repeated until none is needed or the passes run out.
const AVOID_PASSES: usize = 4;

/// The fastest approach, m/s, allowed toward a surface `h_m` away along one ray: the speed `v`
/// from which the vehicle, reacting after `reaction_s` and then braking at `brake_mps2`, still
/// stops before it comes within `d_safe_m` (`v reaction_s + v^2 / (2 brake_mps2) = h_m -
/// d_safe_m`; with no reaction time, `sqrt(2 brake_mps2 (h_m - d_safe_m))`); inside `d_safe_m` a
/// negative speed (repulsion).
#[cfg(test)]
fn allowed_closing(h_m: f64, p: &AvoidanceParams) -> f64 {
    allowed_closing_within(h_m, p.d_safe_m, p)
}

/// [`allowed_closing`] with the safe distance `d_m` (see [`safe_distances`]).
fn allowed_closing_within(h_m: f64, d_m: f64, p: &AvoidanceParams) -> f64 {
    if h_m > d_m {
        let a = p.brake_mps2;
        let t = p.reaction_s.max(0.0);
        if t > 0.0 {
            -a * t + (a * a * t * t + 2.0 * a * (h_m - d_m)).sqrt()
        } else {
            (2.0 * a * (h_m - d_m)).sqrt()
        }
    } else {
        -p.repulsion_gain * (d_m - h_m)
    }
}

/// The safe distance along each hazard ray: `d_safe_m`, or in a space narrower than twice that
/// (the ray and its opposite together shorter), half their sum, not below `squeeze_min_m`
/// ([`AvoidanceParams::squeeze_min_m`]).
fn safe_distances(hazards: &[f32], p: &AvoidanceParams) -> Vec<f64> {
    let n = hazards.len();
    (0..n)
        .map(|i| {
            if p.squeeze_min_m >= p.d_safe_m || !n.is_multiple_of(2) {
                return p.d_safe_m;
            }
            let across = f64::from(hazards[i]) + f64::from(hazards[(i + n / 2) % n]);
            if across.is_finite() {
                p.d_safe_m.min(p.squeeze_min_m.max(0.5 * across))
            } else {
                p.d_safe_m
            }
        })
        .collect()
}

/// The hazard rays' indices, nearest first, ties (and NaN) in `f32::total_cmp`'s order, then by
/// index: the order a stable sort by distance gives, from one sort of distinct integers (the
/// planner asks it several times a step; a stable sort of the indices was most of the step).
fn nearest_first(hazards: &[f32]) -> Vec<usize> {
    let mut keys: Vec<u64> = hazards
        .iter()
        .enumerate()
        .map(|(i, h)| {
            // f32::total_cmp compares these bits as i32; the sign bit flipped, as u32.
            let b = h.to_bits() as i32;
            let ordered = (b ^ ((((b >> 31) as u32) >> 1) as i32)) as u32 ^ 0x8000_0000;
            (u64::from(ordered) << 32) | i as u64
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter()
        .map(|k| (k & 0xffff_ffff) as usize)
        .collect()
}

/// Limits `v` (body frame, m/s) so that no hazard ray is approached faster than it can brake.
pub fn avoid(v: [f64; 2], hazards: &[f32], p: &AvoidanceParams) -> [f64; 2] {
    let mut v = v;
    // Closest hazards first, so the tightest limit is applied before the looser ones.
    let order = nearest_first(hazards);
    let safe = safe_distances(hazards, p);
    for _ in 0..AVOID_PASSES {
        let mut changed = false;
        for &i in &order {
            let h = f64::from(hazards[i]);
            if !h.is_finite() {
                continue;
            }
            let u = ray_dir(i);
            let along = v[0] * u[0] + v[1] * u[1];
            let allowed = allowed_closing_within(h, safe[i], p);
            if along > allowed + 1e-9 {
                let cut = along - allowed;
                v = [v[0] - cut * u[0], v[1] - cut * u[1]];
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    v
}

/// Brakes on the vehicle's measured motion: where the measured velocity `moving` (body frame,
/// m/s) closes on the surface of a hazard ray faster than [`avoid`] allows there, the velocity
/// `v` (already passed through [`avoid`]) is cut along that ray to the allowed speed less
/// `gain` times the excess, so that the velocity loop brakes harder than the braking curve
/// (the vehicle lags its setpoint: after a turn-around, or where the curve falls faster than
/// the vehicle slows, it closes faster than `v` says). Rays the vehicle does not close on, or
/// closes on within the allowed speed, are left alone.
pub fn brake_on_motion(
    v: [f64; 2],
    moving: [f64; 2],
    hazards: &[f32],
    p: &AvoidanceParams,
    gain: f64,
) -> [f64; 2] {
    let mut v = v;
    if !(moving[0].is_finite() && moving[1].is_finite() && gain > 0.0) {
        return v;
    }
    let order = nearest_first(hazards);
    let safe = safe_distances(hazards, p);
    for _ in 0..AVOID_PASSES {
        let mut changed = false;
        for &i in &order {
            let h = f64::from(hazards[i]);
            if !h.is_finite() {
                continue;
            }
            let u = ray_dir(i);
            let allowed = allowed_closing_within(h, safe[i], p);
            let excess = moving[0] * u[0] + moving[1] * u[1] - allowed;
            if excess <= 0.0 {
                continue;
            }
            let cap = allowed - gain * excess;
            let along = v[0] * u[0] + v[1] * u[1];
            if along > cap + 1e-9 {
                crate::cap_along(&mut v, u, cap);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    v
}

/// A filter of the hazard rays against pose noise.
///
/// Under pose noise every scan is cast from an estimate off by about 0.1 m (SPEC.md), so all its
/// rays move together by up to 0.2 m from one sample to the next, though nothing moved. The raw
/// avoidance answers each sample in full: in a 0.9 m wide corridor or door its repulsion and
/// braking cuts kick the setpoint sideways by up to 0.5 m/s per sample, and the lagging vehicle
/// swings from wall to wall until it touches one. This filter predicts each ray from the
/// previous estimate and the measured motion, then moves the prediction part of the way
/// ([`HazardFilter::GAIN`]) toward the new measurement.
///
/// The prediction takes the surfaces as still: the previous hits of the ray's two neighbours,
/// where they lie on one straight surface with its own hit (a wall, a side of a box), give that
/// surface's line, and the ray from the body's new place (moved by the measured velocity, turned
/// by the measured yaw rate) is cut with it; elsewhere (a corner, a jamb's end, nothing hit)
/// the ray is shortened by the closing speed along it. A measurement much nearer than the
/// prediction (a surface that came into view, another vehicle) is taken at once.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HazardFilter {
    h_m: Vec<f64>,
}

impl HazardFilter {
    /// Weight of a new measurement.
    pub const GAIN: f64 = 0.5;
    /// A measurement this much nearer than the prediction replaces it, metres.
    pub const DROP_M: f64 = 0.3;

    /// No estimate yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The estimate of each ray, metres (empty before the first scan).
    pub fn estimate_m(&self) -> &[f64] {
        &self.h_m
    }

    /// The ray `i` of the previous estimate predicted from a body moved by `d` (metres, the
    /// previous body frame) and turned by `turn_rad`.
    fn predict(&self, i: usize, d: [f64; 2], turn_rad: f64, clip: f64) -> f64 {
        let n = self.h_m.len();
        let hit = |k: usize| {
            let h = self.h_m[k % n];
            let a = (k % n) as f64 * std::f64::consts::TAU / n as f64;
            (h.is_finite() && h > 0.0 && h < clip - 1e-3).then(|| [h * a.cos(), h * a.sin()])
        };
        let a = (i as f64) * std::f64::consts::TAU / n as f64 + turn_rad;
        let w = [a.cos(), a.sin()];
        let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
        // The ray from the new place cut with the line through two hits, if it meets it ahead.
        let cut = |p: [f64; 2], q: [f64; 2]| {
            let e = [q[0] - p[0], q[1] - p[1]];
            let len = norm(e);
            // Near each other (one surface, not a jamb's end and a wall behind it).
            if !(len > 1e-6 && len < 0.5 * (norm(p) + norm(q))) {
                return None;
            }
            let denom = cross(e, w);
            (denom.abs() > 1e-9)
                .then(|| cross(e, [p[0] - d[0], p[1] - d[1]]) / denom)
                .filter(|t| t.is_finite() && *t > 0.0)
        };
        let (before, here, after) = (hit(i + n - 1), hit(i), hit(i + 1));
        if let (Some(p0), Some(p1), Some(p2)) = (before, here, after) {
            let e = [p2[0] - p0[0], p2[1] - p0[1]];
            let off = cross([p1[0] - p0[0], p1[1] - p0[1]], e).abs() / norm(e).max(1e-12);
            // One straight surface: the middle hit on the line of the outer two (within 1 cm).
            if off < 0.01
                && let Some(t) = cut(p0, p2)
            {
                return t.min(clip);
            }
        }
        // The ray's own hit and a neighbour's (the other neighbour out of reach, or on another
        // surface).
        for other in [after, before] {
            if let (Some(p), Some(q)) = (here, other)
                && let Some(t) = cut(p, q)
            {
                return t.min(clip);
            }
        }
        // Nothing within reach stays so (what comes into reach, the measurement shows).
        if self.h_m[i].is_nan() || self.h_m[i] >= clip - 1e-3 {
            return clip;
        }
        let u = ray_dir(i);
        let h = self.h_m[i] - (d[0] * u[0] + d[1] * u[1]);
        if h.is_finite() {
            h.clamp(0.0, clip)
        } else {
            clip
        }
    }

    /// One 10 Hz step: the filtered rays for this scan, given the measured body velocity (m/s)
    /// and yaw rate (rad/s). Before the first scan, or with non-finite motion, the scan is
    /// taken as measured.
    pub fn update(&mut self, hazards: &[f32], vel: [f64; 2], yaw_rate_radps: f64) -> Vec<f32> {
        let n = hazards.len();
        let clip = hazards
            .iter()
            .copied()
            .filter(|h| h.is_finite())
            .fold(0.0f32, f32::max) as f64;
        let ok = |x: f64| x.is_finite();
        if self.h_m.len() != n || n < 3 || !(ok(vel[0]) && ok(vel[1]) && ok(yaw_rate_radps)) {
            self.h_m = hazards.iter().map(|h| f64::from(*h)).collect();
            return hazards.to_vec();
        }
        let d = [vel[0] * STEP_S, vel[1] * STEP_S];
        let turn = yaw_rate_radps * STEP_S;
        let next: Vec<f64> = hazards
            .iter()
            .enumerate()
            .map(|(i, raw)| {
                let raw = f64::from(*raw);
                if !raw.is_finite() {
                    return raw;
                }
                let pred = self.predict(i, d, turn, clip);
                let h = pred + Self::GAIN * (raw - pred);
                if raw < h - Self::DROP_M { raw } else { h }
            })
            .collect();
        let out = next.iter().map(|h| *h as f32).collect();
        self.h_m = next;
        out
    }

    /// Forgets the estimate.
    pub fn reset(&mut self) {
        self.h_m.clear();
    }
}

/// The fastest velocity in direction `angle_rad` (body frame) within the per-axis limit.
pub fn full_speed(angle_rad: f64, max_axis_mps: f64) -> [f64; 2] {
    let (s, c) = angle_rad.sin_cos();
    let scale = max_axis_mps / c.abs().max(s.abs()).max(1e-9);
    [c * scale, s * scale]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// The local planner's step, seconds (SPEC.md: 10 Hz).
const STEP_S: f64 = 0.1;

/// `a` wrapped into [-pi/4, pi/4): an angle between directions that repeat every 90 degrees.
pub fn wrap_quarter(a: f64) -> f64 {
    (a + FRAC_PI_4).rem_euclid(FRAC_PI_2) - FRAC_PI_4
}

/// The direction of the room axes in the body frame, modulo 90 degrees, in [-pi/4, pi/4), from
/// the hazard rays (`None` where too few rays hit a straight surface to tell).
///
/// Every three neighbouring rays whose hits lie on one line (a wall or an obstacle's side) give
/// that line's direction; the directions are averaged as vectors at four times their angle, so
/// that directions 90 degrees apart agree and a surface off the axes (a rotated box, a polygon's
/// slanted sides) is outvoted by the walls. A ray that reaches the clip distance hit nothing.
pub fn room_axes_in_body(hazards: &[f32]) -> Option<f64> {
    let n = hazards.len();
    if n < 3 {
        return None;
    }
    let clip = hazards
        .iter()
        .copied()
        .filter(|h| h.is_finite())
        .fold(0.0f32, f32::max);
    let hit = |i: usize| {
        let h = hazards[i % n];
        (h.is_finite() && h > 0.0 && h < clip - 1e-3).then(|| {
            let a = (i % n) as f64 * std::f64::consts::TAU / n as f64;
            [f64::from(h) * a.cos(), f64::from(h) * a.sin()]
        })
    };
    let (mut c, mut s, mut count) = (0.0, 0.0, 0usize);
    for i in 0..n {
        let (Some(p0), Some(p1), Some(p2)) = (hit(i + n - 1), hit(i), hit(i + 1)) else {
            continue;
        };
        let a = [p1[0] - p0[0], p1[1] - p0[1]];
        let b = [p2[0] - p1[0], p2[1] - p1[1]];
        let cross = a[0] * b[1] - a[1] * b[0];
        let dot = a[0] * b[0] + a[1] * b[1];
        // Collinear (within about half a degree) and in one direction: one straight surface.
        if dot <= 0.0 || cross.abs() > 0.01 * norm(a) * norm(b) {
            continue;
        }
        let theta = (p2[1] - p0[1]).atan2(p2[0] - p0[0]);
        c += (4.0 * theta).cos();
        s += (4.0 * theta).sin();
        count += 1;
    }
    // At least two straight stretches, and directions that mostly agree.
    if count < 2 || c.hypot(s) < 0.5 * count as f64 {
        return None;
    }
    Some(wrap_quarter(s.atan2(c) / 4.0))
}

/// Holds the body at 45 degrees to the room axes: a filtered estimate of the axes' direction in
/// the body frame (predicted with the measured yaw rate, corrected by [`room_axes_in_body`]) and
/// a proportional yaw-rate command that turns the body until the axes lie at +-45 degrees.
///
/// With noisy pose every hazard scan is rotated by that sample's yaw error; the filter averages
/// it out. Where no wall is in sight the estimate is carried by the yaw rate alone.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AxisYawHold {
    axes_rad: Option<f64>,
}

impl AxisYawHold {
    /// Weight of a new scan in the estimate.
    const GAIN: f64 = 0.2;
    /// Yaw rate per radian of heading error, 1/s.
    const YAW_GAIN_PER_S: f64 = 1.2;
    /// How far past the 45-degree tie a turn already under way keeps its direction, radians.
    const TIE_BAND_RAD: f64 = 0.2;

    /// No estimate yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The estimated direction of the room axes in the body frame, modulo 90 degrees, in
    /// [-pi/4, pi/4) (`None` before the first wall was seen).
    pub fn axes_rad(&self) -> Option<f64> {
        self.axes_rad
    }

    /// One 10 Hz step: predicts the estimate with the measured yaw rate, then corrects it with
    /// this scan of hazard distances.
    pub fn update(&mut self, hazards: &[f32], measured_yaw_rate_radps: f64) {
        let rate = if measured_yaw_rate_radps.is_finite() {
            measured_yaw_rate_radps
        } else {
            0.0
        };
        // Turning the body counter-clockwise turns every world direction clockwise in the body.
        let predicted = self.axes_rad.map(|a| wrap_quarter(a - rate * STEP_S));
        self.axes_rad = match (predicted, room_axes_in_body(hazards)) {
            (Some(a), Some(m)) => Some(wrap_quarter(a + Self::GAIN * wrap_quarter(m - a))),
            (None, m) => m,
            (a, None) => a,
        };
    }

    /// The yaw rate that turns the body toward 45 degrees to the axes, within `max_radps`; 0
    /// without an estimate. `current_radps` (the setpoint's yaw rate) keeps a turn that is under
    /// way going the same way near the tie, where both turning directions are equally far.
    pub fn yaw_rate(&self, current_radps: f64, max_radps: f64) -> f64 {
        let Some(a) = self.axes_rad else {
            return 0.0;
        };
        // Heading error: how far the body must turn counter-clockwise.
        let mut e = wrap_quarter(a - FRAC_PI_4);
        let other = e - FRAC_PI_2.copysign(e);
        if current_radps.abs() > 0.05
            && other.signum() == current_radps.signum()
            && other.abs() < FRAC_PI_4 + Self::TIE_BAND_RAD
        {
            e = other;
        }
        (Self::YAW_GAIN_PER_S * e).clamp(-max_radps, max_radps)
    }

    /// Forgets the estimate.
    pub fn reset(&mut self) {
        self.axes_rad = None;
    }
}

/// The measured body velocity (vx, vy, m/s) at `at` in an observation, 0 where absent.
fn measured_velocity(obs: &[f32], at: usize) -> [f64; 2] {
    match obs.get(at..at + 2) {
        Some(v) => [f64::from(v[0]), f64::from(v[1])],
        None => [0.0, 0.0],
    }
}

/// The last value of an observation: the measured yaw rate (SPEC.md layouts), 0 if absent.
fn measured_yaw_rate(obs: &[f32]) -> f64 {
    obs.last().map_or(0.0, |&r| f64::from(r))
}

/// Search: fly toward the sector whose nearest unexplored cell is closest, preferring to keep
/// the current direction and directions that the hazards leave open; yaw held at 45 degrees to
/// the room axes ([`AxisYawHold`]).
#[derive(Debug, Clone)]
pub struct ScriptedSearch {
    limits: Limits,
    avoidance: AvoidanceParams,
    current: Option<usize>,
    /// While the chosen sector is blocked: slide toward the next sector counter-clockwise
    /// (`true`) or clockwise (`false`).
    slide_ccw: Option<bool>,
    /// Steps in a row the vehicle has barely moved while heading for a sector.
    stuck_steps: u32,
    /// The measured motion (body vx, vy, yaw rate) of the last [`STUCK_STEPS`] steps while
    /// heading for a sector: how far the vehicle got.
    recent: std::collections::VecDeque<[f64; 3]>,
    /// A sector left out of the choice (its cells could not be reached), for this many steps.
    banned: Option<(usize, u32)>,
    yaw: AxisYawHold,
    /// The setpoint the last step steered toward.
    goal: Option<BodyVelocity>,
}

/// Below this measured speed, m/s, a vehicle heading for a sector is not getting there.
const STUCK_MPS: f64 = 0.1;
/// Steps (0.1 s each) without getting anywhere before the sector is left out of the choice.
const STUCK_STEPS: u32 = 20;
/// Steps a sector stays left out once it was given up.
const BAN_STEPS: u32 = 100;

/// Less than this far in [`STUCK_STEPS`] steps of heading for a sector is not getting there,
/// however fast the vehicle swings, metres.
const STUCK_DISPLACEMENT_M: f64 = 0.25;

/// How far the body got over `steps` (measured body velocity and yaw rate, one per 0.1 s step),
/// metres: the velocities integrated in the frame of the first step.
fn displacement_m(steps: &std::collections::VecDeque<[f64; 3]>) -> f64 {
    let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
    for [vx, vy, r] in steps {
        let (s, c) = yaw.sin_cos();
        x += (c * vx - s * vy) * STEP_S;
        y += (s * vx + c * vy) * STEP_S;
        yaw += r * STEP_S;
    }
    x.hypot(y)
}

/// A sector whose hazard-limited speed is below this fraction of its full speed is blocked
/// (an obstacle face-on): the search slides along it toward a neighbouring sector instead.
const BLOCKED_FREE: f64 = 0.25;

impl ScriptedSearch {
    /// The planner with default tuning.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            avoidance: AvoidanceParams::default(),
            current: None,
            slide_ccw: None,
            stuck_steps: 0,
            recent: std::collections::VecDeque::new(),
            banned: None,
            yaw: AxisYawHold::new(),
            goal: None,
        }
    }

    /// The sector chosen last (`None` before the first step or after a reset).
    pub fn current_sector(&self) -> Option<usize> {
        self.current
    }

    fn score(&self, k: usize, sectors: &[f32], hazards: &[f32]) -> f64 {
        let dist = f64::from(sectors[k]);
        let free = self.plan(k, sectors, hazards).free;
        let turn = match self.current {
            Some(c) => {
                let d = (k as f64 - c as f64) * 45.0;
                1.0 - d.to_radians().cos()
            }
            None => 0.0,
        };
        dist + 1.5 * turn + 4.0 * (1.0 - free)
    }

    /// How to fly toward sector `k`: straight at it, hazard-limited, or, where that is blocked,
    /// along the obstacle toward a neighbouring sector. The side is the one already slid along
    /// (kept while it is open, so the vehicle goes round the obstacle instead of turning back),
    /// else the sector flown before (the target crossed from it into `k`, so it lies toward that
    /// side), else the one whose unexplored cells are nearer, else the freer one.
    fn plan(&self, k: usize, sectors: &[f32], hazards: &[f32]) -> Plan {
        let toward_sector = |j: usize| {
            let raw = full_speed((j as f64 * 45.0).to_radians(), self.limits.max_vel_xy_mps);
            let v = avoid(raw, hazards, &self.avoidance);
            (v, norm(v) / norm(raw))
        };
        let (v, free) = toward_sector(k);
        if free >= BLOCKED_FREE {
            return Plan {
                v,
                free,
                slide_ccw: None,
            };
        }
        let (ccw_k, cw_k) = ((k + 1) % SECTORS, (k + SECTORS - 1) % SECTORS);
        let (ccw, ccw_free) = toward_sector(ccw_k);
        let (cw, cw_free) = toward_sector(cw_k);
        let dist = |j: usize| {
            sectors
                .get(j)
                .copied()
                .filter(|d| d.is_finite())
                .unwrap_or(f32::MAX)
        };
        let kept = self.slide_ccw.filter(|_| self.current == Some(k));
        let go_ccw = match kept {
            Some(true) if ccw_free >= BLOCKED_FREE => true,
            Some(false) if cw_free >= BLOCKED_FREE => false,
            _ if self.current == Some(ccw_k) => true,
            _ if self.current == Some(cw_k) => false,
            _ => match dist(ccw_k).total_cmp(&dist(cw_k)) {
                std::cmp::Ordering::Less => true,
                std::cmp::Ordering::Greater => false,
                std::cmp::Ordering::Equal => ccw_free >= cw_free,
            },
        };
        let (v, slide_free) = if go_ccw {
            (ccw, ccw_free)
        } else {
            (cw, cw_free)
        };
        Plan {
            v,
            // Sliding round an obstacle is worth half of flying straight.
            free: free.max(SLIDE_WORTH * slide_free),
            slide_ccw: Some(go_ccw),
        }
    }
}

/// What [`ScriptedSearch::plan`] makes of one sector.
struct Plan {
    /// Velocity, body frame, m/s.
    v: [f64; 2],
    /// How much of full speed the plan keeps, 0 to 1 (the score's hazard term).
    free: f64,
    /// Sliding toward the counter-clockwise (`true`) or clockwise neighbour, or straight.
    slide_ccw: Option<bool>,
}

/// The worth of sliding round an obstacle, per unit of its speed, against flying straight.
const SLIDE_WORTH: f64 = 0.5;

impl LocalPolicy for ScriptedSearch {
    fn name(&self) -> String {
        "scripted-search".to_string()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let hazards = &obs[..HAZARD_RAYS.min(obs.len())];
        let sectors = obs.get(HAZARD_RAYS..HAZARD_RAYS + SECTORS).unwrap_or(&[]);
        self.yaw.update(hazards, measured_yaw_rate(obs));
        let yaw_rate = self
            .yaw
            .yaw_rate(setpoint.yaw_rate_radps, self.limits.max_yaw_rate_radps);
        // Empty sectors carry the room diagonal, the largest value any sector can hold.
        let empty = sectors.iter().copied().fold(f32::MIN, f32::max);
        let mut candidates: Vec<usize> = (0..sectors.len())
            .filter(|&k| sectors[k].is_finite() && sectors[k] < empty - 1e-4)
            .collect();
        self.banned = self.banned.and_then(|(k, n)| (n > 1).then_some((k, n - 1)));
        if let Some((k, _)) = self.banned
            && candidates.len() > 1
        {
            candidates.retain(|&c| c != k);
        }
        let pick = if candidates.is_empty() {
            // One value everywhere: either nothing is left or every sector is equally near.
            (0..sectors.len()).find(|&k| sectors[k].is_finite() && f64::from(sectors[k]) < 1.0)
        } else {
            // Each candidate scored once (a score is several hazard-limited plans).
            let scores: Vec<(usize, f64)> = candidates
                .iter()
                .map(|&k| (k, self.score(k, sectors, hazards)))
                .collect();
            let score_of = |k: usize| scores.iter().find(|s| s.0 == k).map(|s| s.1);
            let best = scores
                .iter()
                .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
                .map(|s| s.0);
            // Hysteresis: keep the current sector unless another is clearly better.
            match (self.current, best) {
                (Some(c), Some(b)) if c != b && candidates.contains(&c) => {
                    match (score_of(c), score_of(b)) {
                        (Some(sc), Some(sb)) if sb + 0.4 < sc => Some(b),
                        _ => Some(c),
                    }
                }
                (_, b) => b,
            }
        };
        let target = match pick {
            Some(k) => {
                let plan = self.plan(k, sectors, hazards);
                self.current = pick;
                self.slide_ccw = plan.slide_ccw;
                let v = plan.v;
                BodyVelocity::new(v[0], v[1], yaw_rate)
            }
            None => {
                self.current = None;
                self.slide_ccw = None;
                let v = avoid([0.0, 0.0], hazards, &self.avoidance);
                BodyVelocity::new(v[0], v[1], yaw_rate)
            }
        };
        // Heading for cells it cannot reach (behind a corner it cannot fly into, within view
        // only from inside the safe distance): give that sector up for a while.
        let vel = obs
            .get(HAZARD_RAYS + SECTORS..HAZARD_RAYS + SECTORS + 2)
            .map_or(0.0, |v| f64::from(v[0]).hypot(f64::from(v[1])));
        if pick.is_some() && vel < STUCK_MPS {
            self.stuck_steps += 1;
        } else {
            self.stuck_steps = 0;
        }
        // Or it swings to and fro without getting anywhere (a gap between an obstacle and a
        // wall narrower than twice the safe distance: each side's cut pushes it back out).
        if pick.is_some() {
            let m = measured_velocity(obs, HAZARD_RAYS + SECTORS);
            self.recent.push_back([m[0], m[1], measured_yaw_rate(obs)]);
            if self.recent.len() > STUCK_STEPS as usize {
                self.recent.pop_front();
            }
        } else {
            self.recent.clear();
        }
        let swinging = self.recent.len() == STUCK_STEPS as usize
            && displacement_m(&self.recent) < STUCK_DISPLACEMENT_M;
        if self.stuck_steps >= STUCK_STEPS || swinging {
            self.banned = self.current.map(|k| (k, BAN_STEPS));
            self.stuck_steps = 0;
            self.recent.clear();
            self.current = None;
            self.slide_ccw = None;
        }
        let target = self.limits.clamp(target);
        self.goal = Some(target);
        toward(setpoint, &target)
    }

    fn reset(&mut self) {
        self.current = None;
        self.slide_ccw = None;
        self.stuck_steps = 0;
        self.recent.clear();
        self.banned = None;
        self.yaw.reset();
        self.goal = None;
    }

    fn goal(&self) -> Option<BodyVelocity> {
        self.goal
    }
}

/// Transit: fly along the bearing to the nearest remaining transit cell, avoiding hazards, with
/// yaw held at 45 degrees to the room axes ([`AxisYawHold`]).
#[derive(Debug, Clone)]
pub struct ScriptedTransit {
    limits: Limits,
    avoidance: AvoidanceParams,
    /// Gain of [`brake_on_motion`] (0: off, the expert of the shipped transit policy).
    brake_gain: f64,
    yaw: AxisYawHold,
    /// The hazard filter ([`HazardFilter`]; `None`: raw rays, the expert of the shipped
    /// transit policy).
    filter: Option<HazardFilter>,
}

impl ScriptedTransit {
    /// The planner with default tuning.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            avoidance: AvoidanceParams {
                d_safe_m: TRANSIT_D_SAFE_M,
                reaction_s: TRANSIT_REACTION_S,
                ..AvoidanceParams::default()
            },
            brake_gain: TRANSIT_BRAKE_GAIN,
            yaw: AxisYawHold::new(),
            filter: Some(HazardFilter::new()),
        }
    }

    /// The planner as it was when `policies/transit-dart` was collected, keeping `d_safe_m`
    /// from hazards and judging braking on its wish alone, not on the measured motion (the
    /// expert of a policy trained before the defaults changed keeps its own behaviour, so the
    /// policy can be made again).
    pub fn with_d_safe(limits: Limits, d_safe_m: f64) -> Self {
        let avoidance = AvoidanceParams {
            d_safe_m,
            squeeze_min_m: d_safe_m,
            ..AvoidanceParams::default()
        };
        Self {
            limits,
            avoidance,
            brake_gain: 0.0,
            yaw: AxisYawHold::new(),
            filter: None,
        }
    }
}

/// Gain of the transit's braking on its measured motion ([`brake_on_motion`]): where the
/// vehicle closes on a surface faster than the braking curve allows, the setpoint along that ray
/// is set below the curve by this many times the excess.
pub const TRANSIT_BRAKE_GAIN: f64 = 1.0;

/// Distance from the vehicle centre to a surface that transit keeps, metres (issue 18).
///
/// It was 0.55 (0.5 let noisy-pose transits touch a 1.5 m door's jamb in 4 of 700 swarm runs),
/// more than the 0.45 m from a jamb that a 1.0 m door leaves (0.9 m between the wall ends):
/// there both jambs repelled at once, the cuts along the rays to the jambs' corners left no
/// forward speed, and the transit stalled before the door (every 1.0 and 1.1 m door in
/// `crates/eval/tests/doors.rs`, clean pose). Now 0.42, just inside that, with the margin for
/// lag and pose noise moved where it belongs: into the braking curve's reaction time
/// ([`TRANSIT_REACTION_S`]: the faster the vehicle closes on a surface, the farther off it
/// starts braking) and into the [`HazardFilter`] against the noise.
pub const TRANSIT_D_SAFE_M: f64 = 0.42;

/// Reaction time of the transit's braking curve, seconds: the iris model's velocity loop and
/// the 10 Hz step take about this long before a new setpoint slows the vehicle. At 0.5 m/s the
/// curve starts braking 0.2 m earlier than one without it.
pub const TRANSIT_REACTION_S: f64 = 0.4;

/// The transit's distance from hazards before issue 18, metres (the expert of a policy trained
/// before then, and the old transit of `crates/runner/tests/swarm_door_jamb.rs`).
pub const TRANSIT_D_SAFE_M_BEFORE_ISSUE_18: f64 = 0.55;

/// Above this speed the setpoint has a direction that "behind" is judged against, m/s.
const MOVING_MPS: f64 = 0.1;

/// The bearing is behind the motion when it is more than this far from the setpoint's direction
/// (a corner overshot): transit slows down, radians (100 degrees).
const BEHIND_RAD: f64 = 100.0 * std::f64::consts::PI / 180.0;

/// Whether the bearing (body frame) lies well behind the motion: more than [`BEHIND_RAD`] from
/// the setpoint's direction while it moves faster than [`MOVING_MPS`]. Judged against the motion,
/// not body x, since the body need not face where it flies (and a bearing of exactly pi/2, a
/// straight leg to the side, must not count).
fn behind_motion(bearing_rad: f64, setpoint: &BodyVelocity) -> bool {
    let moving = [setpoint.vx_mps, setpoint.vy_mps];
    norm(moving) > MOVING_MPS && {
        let off = bearing_rad - moving[1].atan2(moving[0]);
        off.sin().atan2(off.cos()).abs() > BEHIND_RAD
    }
}

/// Index of the bearing in the transit observation.
const BEARING: usize = HAZARD_RAYS + SECTORS;

impl LocalPolicy for ScriptedTransit {
    fn name(&self) -> String {
        "scripted-transit".to_string()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let raw_hazards = &obs[..HAZARD_RAYS.min(obs.len())];
        let filtered = self.filter.as_mut().map(|f| {
            f.update(
                raw_hazards,
                measured_velocity(obs, BEARING + 1),
                measured_yaw_rate(obs),
            )
        });
        let hazards = filtered.as_deref().unwrap_or(raw_hazards);
        let bearing = obs.get(BEARING).copied().unwrap_or(0.0);
        let bearing = if bearing.is_finite() {
            f64::from(bearing)
        } else {
            0.0
        };
        self.yaw.update(raw_hazards, measured_yaw_rate(obs));
        let yaw_rate = self
            .yaw
            .yaw_rate(setpoint.yaw_rate_radps, self.limits.max_yaw_rate_radps);
        let raw = full_speed(bearing, self.limits.max_vel_xy_mps);
        // Slow down for sharp turns: the nearest cell well behind the motion means we overshot
        // a corner.
        let slow = if behind_motion(bearing, setpoint) {
            0.5
        } else {
            1.0
        };
        let v = avoid([raw[0] * slow, raw[1] * slow], hazards, &self.avoidance);
        let v = brake_on_motion(
            v,
            measured_velocity(obs, BEARING + 1),
            hazards,
            &self.avoidance,
            self.brake_gain,
        );
        toward(
            setpoint,
            &self.limits.clamp(BodyVelocity::new(v[0], v[1], yaw_rate)),
        )
    }

    fn reset(&mut self) {
        self.yaw.reset();
        if let Some(f) = self.filter.as_mut() {
            f.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_first_is_the_stable_sort_by_distance() {
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng
        };
        let special = [
            0.0f32,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            1.5,
            f32::MIN_POSITIVE,
        ];
        for round in 0..500 {
            let n = (next() % 40) as usize;
            let h: Vec<f32> = (0..n)
                .map(|_| match next() % 4 {
                    0 => special[(next() % special.len() as u64) as usize],
                    // few distinct values: many ties
                    1 => (next() % 3) as f32 * 0.5,
                    _ => (next() % 10_000) as f32 / 1000.0 - 1.0,
                })
                .collect();
            let mut want: Vec<usize> = (0..n).collect();
            want.sort_by(|&a, &b| h[a].total_cmp(&h[b]));
            assert_eq!(nearest_first(&h), want, "round {round}: {h:?}");
        }
    }

    fn obs_with(hazard_m: f32, sectors: [f32; 8]) -> Vec<f32> {
        let mut o = vec![hazard_m; HAZARD_RAYS];
        o.extend_from_slice(&sectors);
        o.extend_from_slice(&[0.0; 3]);
        o
    }

    #[test]
    fn avoidance_stops_short_of_a_wall_ahead() {
        let p = AvoidanceParams::default();
        let mut h = vec![6.0f32; HAZARD_RAYS];
        h[0] = p.d_safe_m as f32; // wall straight ahead at the safe distance
        let v = avoid([0.5, 0.0], &h, &p);
        // (The f32 ray rounds the safe distance up by ~2e-8 m, which allows ~1e-4 m/s.)
        assert!(v[0].abs() < 1e-3, "no speed toward the wall: {v:?}");
        // Sideways motion is kept (slides along the wall).
        let v = avoid([0.5, 0.5], &h, &p);
        assert!(v[0].abs() < 1e-3 && (v[1] - 0.5).abs() < 1e-9);
        // Inside the safe distance it is pushed away.
        h[0] = 0.4;
        assert!(avoid([0.0, 0.0], &h, &p)[0] < 0.0);
    }

    #[test]
    fn between_two_near_walls_the_avoidance_pushes_toward_the_centre() {
        // A 0.9 m gap: the left wall (ray 9, body +y) 0.40 m away, the right (ray 27) 0.50 m.
        let p = AvoidanceParams::default();
        let mut h = vec![6.0f32; HAZARD_RAYS];
        h[9] = 0.40;
        h[27] = 0.50;
        let v = avoid([0.3, 0.0], &h, &p);
        assert!(v[1] < -0.01, "away from the nearer wall: {v:?}");
        assert!(v[0] > 0.29, "along the gap at speed: {v:?}");
        // Mirrored.
        h[9] = 0.50;
        h[27] = 0.40;
        assert!(avoid([0.3, 0.0], &h, &p)[1] > 0.01);
        // On the centre line nothing pushes sideways.
        h[9] = 0.45;
        h[27] = 0.45;
        assert!(avoid([0.3, 0.0], &h, &p)[1].abs() < 1e-6);
        // Without the shared width the farther wall's cut, applied last, won (the drift).
        let off = AvoidanceParams {
            squeeze_min_m: p.d_safe_m,
            ..p
        };
        h[9] = 0.40;
        h[27] = 0.50;
        assert!(avoid([0.3, 0.0], &h, &off)[1] > 0.0);
    }

    #[test]
    fn search_heads_for_the_nearest_sector() {
        let mut s = ScriptedSearch::new(Limits::default());
        let d = 14.142f32;
        let obs = obs_with(6.0, [d, d, 3.0, d, d, d, d, 5.0]); // sector 2 (left) is nearest
        let a = s.act(&obs, &BodyVelocity::default());
        assert_eq!(s.current_sector(), Some(2));
        assert!(a.dvy_mps > 0.2 && a.dvx_mps.abs() < 1e-6, "{a:?}");
    }

    #[test]
    fn search_hovers_when_nothing_is_left() {
        let mut s = ScriptedSearch::new(Limits::default());
        let obs = obs_with(6.0, [14.142; 8]);
        let a = s.act(&obs, &BodyVelocity::new(0.1, 0.0, 0.0));
        assert_eq!(s.current_sector(), None);
        assert!(a.dvx_mps < 0.0);
    }

    #[test]
    fn transit_follows_the_bearing() {
        let mut t = ScriptedTransit::new(Limits::default());
        let mut obs = obs_with(2.5, [14.0; 8]);
        obs.insert(BEARING, std::f32::consts::FRAC_PI_2); // cell to the left
        assert_eq!(obs.len(), 48);
        let a = t.act(&obs, &BodyVelocity::default());
        assert!(a.dvy_mps > 0.2 && a.dvx_mps.abs() < 1e-3, "{a:?}");
    }

    /// Hazard rays of a vehicle at `(x, y)`, heading `yaw`, in an axis-aligned `w` x `h` room
    /// with no door, clipped to `clip`.
    fn room_rays(x: f64, y: f64, yaw: f64, w: f64, h: f64, clip: f64) -> Vec<f32> {
        (0..HAZARD_RAYS)
            .map(|i| {
                let a = yaw + (i as f64 * 10.0).to_radians();
                let (s, c) = a.sin_cos();
                let tx = if c > 1e-12 {
                    (w - x) / c
                } else if c < -1e-12 {
                    -x / c
                } else {
                    f64::INFINITY
                };
                let ty = if s > 1e-12 {
                    (h - y) / s
                } else if s < -1e-12 {
                    -y / s
                } else {
                    f64::INFINITY
                };
                tx.min(ty).min(clip) as f32
            })
            .collect()
    }

    fn search_obs(hazards: &[f32], sectors: [f32; 8], vel: [f32; 3]) -> Vec<f32> {
        let mut o = hazards.to_vec();
        o.extend_from_slice(&sectors);
        o.extend_from_slice(&vel);
        o
    }

    #[test]
    fn room_axes_are_read_from_the_walls_at_any_heading() {
        for yaw in [0.0, 0.3, -0.7, 1.2, 2.5, -3.0] {
            for (x, y, clip) in [
                (3.0, 4.0, 6.0),
                (8.5, 1.5, 6.0),
                (1.5, 2.0, 2.5),
                (1.0, 9.0, 2.5),
            ] {
                let rays = room_rays(x, y, yaw, 10.0, 10.0, clip);
                let got = room_axes_in_body(&rays).unwrap();
                // A world direction at angle t lies at t - yaw in the body.
                let err = wrap_quarter(got + yaw);
                assert!(err.abs() < 1e-3, "yaw {yaw} at ({x}, {y}): {got} ({err})");
            }
        }
    }

    #[test]
    fn room_axes_need_a_wall_in_sight() {
        assert_eq!(room_axes_in_body(&[2.5; HAZARD_RAYS]), None);
        assert_eq!(room_axes_in_body(&[f32::NAN; HAZARD_RAYS]), None);
        assert_eq!(room_axes_in_body(&[]), None);
        // One wall far off to the side, seen by two rays only: not enough.
        let mut rays = vec![6.0f32; HAZARD_RAYS];
        rays[9] = 5.9;
        rays[10] = 5.95;
        assert_eq!(room_axes_in_body(&rays), None);
    }

    /// Turns a body in a 10 m room under [`AxisYawHold`] alone (the yaw rate follows the command
    /// within one step); returns the final room axes in the body frame.
    fn hold_from(yaw0: f64, steps: usize) -> f64 {
        let mut hold = AxisYawHold::new();
        let (mut yaw, mut rate) = (yaw0, 0.0);
        for _ in 0..steps {
            hold.update(&room_rays(4.0, 6.0, yaw, 10.0, 10.0, 6.0), rate);
            rate = hold.yaw_rate(rate, 0.5);
            assert!(rate.abs() <= 0.5);
            yaw += rate * STEP_S;
        }
        wrap_quarter(-yaw)
    }

    #[test]
    fn yaw_hold_turns_the_body_to_45_degrees_to_the_walls() {
        for yaw0 in [0.0, 0.1, -0.2, 0.6, 1.5, -2.9] {
            let axes = hold_from(yaw0, 60);
            // Axes at +-45 degrees in the body: the ends of the [-pi/4, pi/4) range.
            let off = FRAC_PI_4 - axes.abs();
            assert!(off.abs() < 0.01, "from yaw {yaw0}: axes at {axes}");
        }
    }

    #[test]
    fn yaw_hold_without_walls_holds_still() {
        let mut hold = AxisYawHold::new();
        hold.update(&[6.0; HAZARD_RAYS], 0.0);
        assert_eq!(hold.axes_rad(), None);
        assert_eq!(hold.yaw_rate(0.0, 0.5), 0.0);
        // Once seen, the estimate is carried through a blind stretch by the yaw rate.
        hold.update(&room_rays(4.0, 6.0, 0.2, 10.0, 10.0, 6.0), 0.0);
        let a = hold.axes_rad().unwrap();
        hold.update(&[6.0; HAZARD_RAYS], 0.3);
        let b = hold.axes_rad().unwrap();
        assert!((wrap_quarter(a - b) - 0.03).abs() < 1e-9, "{a} -> {b}");
        hold.reset();
        assert_eq!(hold.axes_rad(), None);
    }

    #[test]
    fn search_turns_the_body_diagonal_to_the_room() {
        let mut s = ScriptedSearch::new(Limits::default());
        let d = 14.142f32;
        // Body along the walls: a yaw rate is asked for.
        let rays = room_rays(3.0, 4.0, 0.0, 10.0, 10.0, 6.0);
        let a = s.act(
            &search_obs(&rays, [2.0, d, d, d, d, d, d, d], [0.0; 3]),
            &BodyVelocity::default(),
        );
        assert!(a.dyaw_rate_radps.abs() > 0.2, "{a:?}");
        // Body already at 45 degrees to the walls: none.
        s.reset();
        let rays = room_rays(3.0, 4.0, FRAC_PI_4, 10.0, 10.0, 6.0);
        let a = s.act(
            &search_obs(&rays, [2.0, d, d, d, d, d, d, d], [0.0; 3]),
            &BodyVelocity::default(),
        );
        assert!(a.dyaw_rate_radps.abs() < 1e-3, "{a:?}");
    }

    #[test]
    fn avoidance_between_two_surfaces_keeps_clear_of_both() {
        // Squeezed between an obstacle ahead (inside the safe distance) and a wall behind-left
        // at the safe distance: a single pass let the second cut push back toward the first.
        let p = AvoidanceParams::default();
        let mut h = vec![6.0f32; HAZARD_RAYS];
        h[0] = 0.45;
        h[15] = 0.6;
        let v = avoid([0.3, 0.1], &h, &p);
        let along = |i: usize| v[0] * ray_dir(i)[0] + v[1] * ray_dir(i)[1];
        // (One pass left -0.01 m/s off the obstacle; the repeated passes converge toward the
        // -0.225 m/s of repulsion.)
        assert!(along(0) < -0.1, "pushed off the obstacle: {v:?}");
        assert!(along(15) < 0.02, "not into the wall: {v:?}");
    }

    #[test]
    fn search_slides_round_an_obstacle_on_the_side_it_came_from() {
        let mut s = ScriptedSearch::new(Limits::default());
        let d = 14.142f32;
        let open = vec![6.0f32; HAZARD_RAYS];
        // Flying toward sector 1 (front-left)...
        s.act(
            &search_obs(&open, [d, 2.0, d, d, d, d, d, d], [0.3, 0.3, 0.0]),
            &BodyVelocity::default(),
        );
        assert_eq!(s.current_sector(), Some(1));
        // ...the cell crosses into sector 2 (left), where a face stands at the safe distance.
        let face: Vec<f32> = (0..HAZARD_RAYS)
            .map(|i| {
                let sin = (i as f64 * 10.0).to_radians().sin();
                if sin > 0.1 {
                    (0.6 / sin).min(6.0) as f32
                } else {
                    6.0
                }
            })
            .collect();
        let sp = BodyVelocity::new(0.3, 0.0, 0.0);
        let a = s.act(
            &search_obs(&face, [d, d, 2.0, d, d, d, d, d], [0.3, 0.0, 0.0]),
            &sp,
        );
        assert_eq!(s.current_sector(), Some(2));
        // It keeps going forward along the face (toward sector 1), not back, and not into it.
        assert!(a.dvx_mps > 0.1, "{a:?}");
        assert!(sp.vy_mps + f64::from(a.dvy_mps) < 0.05, "{a:?}");
    }

    #[test]
    fn search_gives_up_a_sector_it_cannot_reach() {
        let mut s = ScriptedSearch::new(Limits::default());
        let d = 14.142f32;
        let open = vec![6.0f32; HAZARD_RAYS];
        // The nearest cells lie in sector 2, yet the vehicle does not move (measured 0 m/s).
        let obs = search_obs(&open, [d, d, 0.6, d, d, d, 3.0, d], [0.0; 3]);
        for _ in 0..STUCK_STEPS - 1 {
            s.act(&obs, &BodyVelocity::default());
            assert_eq!(s.current_sector(), Some(2));
        }
        s.act(&obs, &BodyVelocity::default());
        s.act(&obs, &BodyVelocity::default());
        assert_eq!(s.current_sector(), Some(6), "the other cells are tried");
        // While it moves, nothing is given up.
        let mut s = ScriptedSearch::new(Limits::default());
        let moving = search_obs(&open, [d, d, 0.6, d, d, d, 3.0, d], [0.0, 0.4, 0.0]);
        for _ in 0..2 * STUCK_STEPS {
            s.act(&moving, &BodyVelocity::default());
        }
        assert_eq!(s.current_sector(), Some(2));
    }

    #[test]
    fn transit_judges_behind_against_the_motion_not_body_x() {
        // Regression (Case 3 transit at half speed): pi/2 as f32 exceeds f64 FRAC_PI_2, and a
        // westward leg with yaw 0 has its cells behind body x; neither is an overshot corner.
        let north = BodyVelocity::new(0.0, 0.5, 0.0);
        assert!(!behind_motion(
            f64::from(std::f32::consts::FRAC_PI_2),
            &north
        ));
        let west = BodyVelocity::new(-0.5, 0.0, 0.0);
        assert!(!behind_motion(std::f64::consts::PI, &west));
        assert!(!behind_motion(-3.1, &west));
        // A corner overshot: the next cell lies back over the shoulder.
        let east = BodyVelocity::new(0.5, 0.0, 0.0);
        assert!(behind_motion(2.0, &east));
        assert!(
            !behind_motion(1.5, &east),
            "a plain 90 degree turn is not behind"
        );
        // From (almost) standing still nothing is behind.
        assert!(!behind_motion(3.0, &BodyVelocity::new(0.05, 0.0, 0.0)));
    }

    #[test]
    fn transit_keeps_full_speed_on_a_straight_leg_to_the_side() {
        let mut t = ScriptedTransit::new(Limits::default());
        let mut obs = obs_with(2.5, [14.0; 8]);
        obs.insert(BEARING, std::f32::consts::FRAC_PI_2);
        // Already flying left at the limit: no change (the old test slowed it to half).
        let a = t.act(&obs, &BodyVelocity::new(0.0, 0.5, 0.0));
        assert!(a.dvy_mps.abs() < 1e-6 && a.dvx_mps.abs() < 1e-6, "{a:?}");
    }

    /// Hazard rays (body frame, heading +x) of a vehicle `d_m` before the near face of a wall
    /// `thick_m` thick across its way, with a gap `gap_m` wide between the wall ends centred
    /// `offset_m` to its left, clipped to `clip`.
    fn door_rays(d_m: f64, gap_m: f64, thick_m: f64, offset_m: f64, clip: f64) -> Vec<f32> {
        (0..HAZARD_RAYS)
            .map(|i| {
                let u = ray_dir(i);
                let mut best = clip;
                // The wall's two faces and the two ends facing into the gap.
                let mut hit = |t: f64| {
                    if t > 0.0 && t < best {
                        best = t;
                    }
                };
                for x in [d_m, d_m + thick_m] {
                    if u[0].abs() > 1e-12 {
                        let t = x / u[0];
                        let y = t * u[1] - offset_m;
                        if y.abs() >= 0.5 * gap_m {
                            hit(t);
                        }
                    }
                }
                for y_end in [offset_m - 0.5 * gap_m, offset_m + 0.5 * gap_m] {
                    if u[1].abs() > 1e-12 {
                        let t = y_end / u[1];
                        let x = t * u[0];
                        if x >= d_m && x <= d_m + thick_m {
                            hit(t);
                        }
                    }
                }
                best as f32
            })
            .collect()
    }

    /// Issue 18: at the old 0.55 m the transit stalled before a 1.0 m door (0.9 m between the
    /// wall ends): the rays to both jambs' corners lie within the safe distance, and their cuts
    /// leave no speed toward the door. At 0.42 m, with the reaction time, it flies on.
    #[test]
    fn transit_avoidance_lets_the_vehicle_into_a_one_metre_door() {
        let old = AvoidanceParams {
            d_safe_m: TRANSIT_D_SAFE_M_BEFORE_ISSUE_18,
            ..AvoidanceParams::default()
        };
        let new = AvoidanceParams {
            d_safe_m: TRANSIT_D_SAFE_M,
            reaction_s: TRANSIT_REACTION_S,
            ..AvoidanceParams::default()
        };
        for d in [0.5, 0.3, 0.15, 0.1, 0.05] {
            let rays = door_rays(d, 0.9, 0.1, 0.0, 2.5);
            let wish = [0.7, 0.0];
            let v_old = avoid(wish, &rays, &old);
            let v_new = avoid(wish, &rays, &new);
            assert!(v_new[0] > 0.2, "{d} m before the wall: {v_new:?}");
            assert!(
                v_new[1].abs() < 0.05,
                "centred: next to no push sideways: {v_new:?}"
            );
            if (0.1..=0.15).contains(&d) {
                assert!(
                    v_old[0] < 0.0,
                    "the old transit is pushed back {d} m before the wall: {v_old:?}"
                );
            }
        }
        // Inside the gap, 0.45 m from both ends: through at speed, no push to either side.
        let rays = door_rays(-0.05, 0.9, 0.1, 0.0, 2.5);
        let v = avoid([0.7, 0.0], &rays, &new);
        assert!(v[0] > 0.3 && v[1].abs() < 0.05, "{v:?}");
        // Off centre by 0.05 m (0.40 m from one end, inside 0.42): pushed back toward the middle.
        let rays = door_rays(-0.05, 0.9, 0.1, 0.05, 2.5);
        let v = avoid([0.7, 0.0], &rays, &new);
        assert!(v[1] > 0.0, "{v:?}");
    }

    /// The braking curve with a reaction time starts braking earlier: it allows `v` with
    /// `v t + v^2 / 2a = h - d`, and never more than the curve without it.
    #[test]
    fn the_reaction_time_braking_curve_stops_in_time() {
        let p = AvoidanceParams {
            d_safe_m: TRANSIT_D_SAFE_M,
            reaction_s: TRANSIT_REACTION_S,
            ..AvoidanceParams::default()
        };
        let plain = AvoidanceParams {
            reaction_s: 0.0,
            ..p
        };
        for h in [0.5, 0.7, 1.0, 2.0] {
            let v = allowed_closing(h, &p);
            let stop = v * p.reaction_s + v * v / (2.0 * p.brake_mps2);
            assert!(
                (stop - (h - p.d_safe_m)).abs() < 1e-9,
                "h {h}: stops in {stop}"
            );
            assert!(v < allowed_closing(h, &plain));
        }
        assert!(
            allowed_closing(0.3, &p) < 0.0,
            "inside the safe distance: pushed off"
        );
    }

    /// Braking on the measured motion (issue 17, item 8: a lagging vehicle closed on a jamb
    /// end faster than the curve allowed and never slowed enough): where the vehicle closes
    /// faster than the curve, the setpoint along that ray goes below the curve by the excess.
    #[test]
    fn braking_on_motion_brakes_below_the_curve_when_the_vehicle_lags() {
        let p = AvoidanceParams {
            d_safe_m: TRANSIT_D_SAFE_M,
            reaction_s: TRANSIT_REACTION_S,
            ..AvoidanceParams::default()
        };
        let mut rays = vec![2.5f32; HAZARD_RAYS];
        rays[0] = 0.9;
        let curve = allowed_closing(0.9, &p);
        let wish = avoid([0.5, 0.0], &rays, &p);
        assert!(
            (wish[0] - curve.min(0.5)).abs() < 1e-6,
            "{wish:?} vs {curve}"
        );
        // Moving at 0.6 m/s toward it, faster than the curve: the setpoint goes below it.
        let v = brake_on_motion(wish, [0.6, 0.0], &rays, &p, TRANSIT_BRAKE_GAIN);
        assert!((v[0] - (curve - (0.6 - curve))).abs() < 1e-6, "{v:?}");
        // Within the curve: left alone.
        let v = brake_on_motion(wish, [0.3, 0.0], &rays, &p, TRANSIT_BRAKE_GAIN);
        assert_eq!(v, wish);
    }

    /// The hazard filter: a still scan under pose noise is steadied (the wall does not jump),
    /// and a scan moving with the vehicle is followed without lag.
    #[test]
    fn the_hazard_filter_steadies_noise_and_follows_motion() {
        // Still, 0.5 m from a wall ahead in a 10 m room; the estimate jumps 0.15 m either way.
        let mut f = HazardFilter::new();
        let mut worst: f64 = 0.0;
        for k in 0..40 {
            let e = if k % 2 == 0 { 0.15 } else { -0.15 };
            let rays = room_rays(9.5 - e, 5.0, 0.0, 10.0, 10.0, 2.5);
            let out = f.update(&rays, [0.0, 0.0], 0.0);
            if k > 5 {
                worst = worst.max((f64::from(out[0]) - 0.5).abs());
            }
        }
        assert!(worst < 0.1, "the filtered wall moves {worst} m (raw: 0.15)");
        // Flying along a wall at 0.5 m/s, 0.6 m from it: the filter keeps up with every ray.
        let mut f = HazardFilter::new();
        for k in 0..30 {
            let x = 2.0 + 0.05 * k as f64;
            let rays = room_rays(x, 0.6, 0.0, 10.0, 10.0, 2.5);
            let out = f.update(&rays, [0.5, 0.0], 0.0);
            for (i, (a, b)) in out.iter().zip(&rays).enumerate() {
                assert!((a - b).abs() < 0.02, "step {k} ray {i}: {a} vs {b}");
            }
        }
        // A surface that comes into view much nearer is taken at once.
        let mut f = HazardFilter::new();
        let open = vec![2.5f32; HAZARD_RAYS];
        f.update(&open, [0.0, 0.0], 0.0);
        let mut near = open.clone();
        near[3] = 0.7;
        assert_eq!(f.update(&near, [0.0, 0.0], 0.0)[3], 0.7);
    }
}
