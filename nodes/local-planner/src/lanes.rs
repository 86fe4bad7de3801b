//! Lane search: a boustrophedon ("lawnmower") over the room whose lanes are spaced for the
//! camera's view radius, for cameras too small for the nearest-sector search of [`scripted`]
//! (at a 0.5 m view radius its rings, which its sector distances space about 1.5 m apart,
//! leave strips unseen: docs/eval/view-radius-0.5/).
//!
//! Like [`scripted::ScriptedSearch`] it reads only the observation vector and the setpoint in
//! force, so it is a fair baseline and an expert a learned policy can imitate. It differs in
//! keeping state: which lane it flies and how far it is from the wall the lanes started at.
//!
//! - **Axes.** The body is held at 45 degrees to the room axes ([`AxisYawHold`]), so lanes,
//!   which run along an axis, are body-diagonal and flown at `v_diag` (SPEC.md).
//! - **Start.** It flies to the nearest wall (the *origin*), then runs lanes parallel to it,
//!   each turned back at the far wall or an obstacle, stepping away from the origin between
//!   lanes.
//! - **Lane offsets.** Cells are explored when their centre comes within the view radius `r`,
//!   so lane `k` sits `r + 2 r k` from the origin wall (no closer than `wall_m`): each lane then
//!   sees the two (r = 0.5 m) or four (r = 1 m) rows of 0.5 m cells on its own strip, with
//!   a quarter cell to spare on each side. The last lane keeps `wall_m` from the far wall.
//! - **Where it is.** The distance from the origin wall is dead-reckoned from the measured
//!   velocity and, while that wall is within reach of the hazard rays, pulled toward the ray
//!   that looks back at it (a measurement far off the estimate, such as an obstacle in the way,
//!   is ignored). The lateral error steers the lane.
//! - **Mop-up.** Once no lane is left (or the vehicle gets stuck), the nearest-sector search
//!   takes over, for the cells behind an obstacle.
//!
//! [`scripted`]: crate::scripted

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use scoutflow_msg::{BodyVelocity, HAZARD_RAYS, LocalAction, SECTORS};
use scoutflow_vehicle::Limits;

use crate::scripted::{AvoidanceParams, AxisYawHold, ScriptedSearch, avoid, full_speed};
use crate::{LocalPolicy, toward};

/// The local planner's step, seconds (SPEC.md: 10 Hz).
const STEP_S: f64 = 0.1;

/// Tuning of [`LaneSearch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneParams {
    /// The camera's view radius, metres: spaces the lanes `2 r` apart.
    pub view_radius_m: f64,
    /// The least distance from a lane to a wall, metres (body radius plus margin).
    pub wall_m: f64,
    /// A lane ends where the hazard ahead is this near, metres.
    pub end_m: f64,
    /// Steering toward the lane: direction change per metre of lateral error (as the tangent
    /// of the angle), saturating at [`MAX_STEER`].
    pub lateral_gain_per_m: f64,
    /// Lanes always along the body's 135 / 315 degree diagonal (the origin wall is the nearer
    /// of the walls at body 45 and 225 degrees), not along whichever axis the nearest wall
    /// gives: the lanes' axis is then a function of the body frame alone, which a policy
    /// without memory can imitate (docs/imitation.md, "a fixed lane axis").
    pub fixed_axis: bool,
}

impl LaneParams {
    /// Defaults for a camera of `view_radius_m`.
    pub fn for_view_radius(view_radius_m: f64) -> Self {
        Self {
            view_radius_m,
            wall_m: 0.6,
            end_m: 0.66,
            lateral_gain_per_m: 2.0,
            fixed_axis: false,
        }
    }

    /// Distance of lane `k` from the origin wall, metres.
    pub fn lane_offset_m(&self, k: usize) -> f64 {
        let r = self.view_radius_m;
        (r + 2.0 * r * k as f64).max(self.wall_m)
    }
}

/// Tangent of the largest steering angle toward the lane (about 31 degrees).
const MAX_STEER: f64 = 0.6;
/// The wall a ray looks at is measured only below this distance, metres (rays clip at 6 m).
const RAY_TRUST_M: f64 = 5.5;
/// A wall measurement further than this from the estimate is ignored (something else was hit).
const GATE_M: f64 = 0.4;
/// Weight of one wall measurement in the distance estimate.
const WALL_GAIN: f64 = 0.1;
/// Weight of one ray in the filtered hazard distance ahead (noisy-pose rays scatter by 0.1 m).
const AHEAD_GAIN: f64 = 0.25;
/// A step to the next lane shorter than this means no lane is left, metres.
const MIN_STEP_M: f64 = 0.25;
/// Below this speed, m/s, for [`STUCK_STEPS`] steps, the lanes are given up for the mop-up.
const STUCK_MPS: f64 = 0.05;
/// Steps (0.1 s) without moving before the lanes are given up.
const STUCK_STEPS: u32 = 30;
/// Steps (0.1 s) the axes estimate settles before the lanes' directions are taken.
const SETTLE_STEPS: u32 = 10;
/// Steps (0.1 s) hovering without an estimate of the room axes (no straight surface in sight,
/// or a rotated obstacle outvoting the walls) before the nearest-sector search flies on until
/// one is seen.
const BLIND_STEPS: u32 = 20;
/// Braking assumed for steps and by the hazard avoidance at lane ends, m/s^2. The setpoint
/// may change by 2.5 m/s^2, but the vehicle lags it: at 0.8, noisy-pose runs overshot into
/// the wall.
const LANE_BRAKE_MPS2: f64 = 0.5;
/// Braking assumed flying head-on at the origin wall, m/s^2 (the scripted search's value).
const WALL_BRAKE_MPS2: f64 = 0.35;
/// The least sector value taken for the "nothing in this sector" value (the room's diagonal),
/// metres: below it, two sectors may hold cells at the same distance.
const NONE_MIN_M: f32 = 2.0;
/// The distance from the edge of the room, or of what is seen of it, where the lanes begin
/// when that edge is a door or an opening rather than a wall, metres.
const OPEN_EDGE_M: f64 = 0.25;
/// A wall the hazard rays see is flat (a wall or an obstacle's face, not the end of a door's
/// jamb) when its three rays spread by less than this plus [`FLAT_SPREAD`] of their least.
const FLAT_SLACK_M: f64 = 0.1;
/// See [`FLAT_SLACK_M`]: rays 10 degrees apart on a wall up to 20 degrees off square differ by
/// about 6 % of its distance.
const FLAT_SPREAD: f64 = 0.1;
/// Half the angle, radians, within which [`side_extent`] looks for the wall beside a door (60
/// degrees: a wall beside the vehicle, half a metre off, projects to 0.29 m or more).
const SIDE_HALF_ANGLE_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// Half the width, metres, of the band [`free_along`] looks along: the body radius (a hit
/// farther off the line misses the body; the hazard avoidance keeps those at a distance).
const BAND_HALF_M: f64 = 0.3;
/// [`free_along`] takes hits within this angle of its direction only, radians (60 degrees):
/// a wall beside the path, the band's width off it and seen from a noisy pose, then counts
/// no nearer than 0.17 m.
const BAND_HALF_ANGLE_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// How near, metres, the mop-up's guard lets the body come to a surface on its way: 0.15 m
/// clear of the body.
const GUARD_STOP_M: f64 = 0.45;
/// Half the width, metres, of the band a step over to the next lane keeps clear: the body
/// radius, a margin for pose noise and the rays' spacing (10 degrees: 0.17 m a metre off),
/// so that the step does not clip the corner of an obstacle beside its way. The wall the lane
/// ended at, which the step runs along, is left out ([`LaneSearch::step_free`]).
const STEP_BAND_HALF_M: f64 = 0.5;
/// Moving faster than this, m/s, a real sector distance changes from step to step.
const MOVING_MPS: f64 = 0.1;
/// The mop-up is getting nowhere when it stays within this distance, metres, of where it was
/// [`MOP_STUCK_STEPS`] ago (heading for cells it cannot reach, it can dither back and forth
/// faster than the nearest-sector search's own stuck speed).
const MOP_STUCK_M: f64 = 0.5;
/// Steps (0.1 s) the mop-up may stay within [`MOP_STUCK_M`] before its sector is left out.
const MOP_STUCK_STEPS: u32 = 50;
/// Steps (0.1 s) a sector the mop-up could not reach stays left out of its choice.
const MOP_BAN_STEPS: u32 = 150;

/// What the lane search is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LanePhase {
    /// Waiting for the room axes' estimate to settle (hovering while the body turns).
    Align,
    /// Flying to the origin wall.
    ToWall,
    /// Flying lane `k`.
    Lane(usize),
    /// Stepping over to lane `k`.
    Step(usize),
    /// An obstacle blocks the step over to lane `k` here: flying back along the lane just
    /// flown (the next lane's direction) until the step is clear.
    Slide(usize),
    /// No lane left: the nearest-sector search finishes the room.
    MopUp,
}

/// The lane search planner.
#[derive(Debug, Clone)]
pub struct LaneSearch {
    limits: Limits,
    params: LaneParams,
    avoidance: AvoidanceParams,
    yaw: AxisYawHold,
    phase: LanePhase,
    /// Body angle of the lane direction, radians.
    lane_dir: f64,
    /// Body angle pointing away from the origin wall, radians.
    step_dir: f64,
    /// Estimated distance from the origin wall, metres.
    offset_m: f64,
    /// Distance from the origin wall the current lane (or step) aims at, metres.
    target_m: f64,
    /// Filtered hazard distance ahead along the lane, metres.
    ahead_m: Option<f64>,
    stuck_steps: u32,
    /// Steps since the room axes were first seen.
    seen_steps: u32,
    /// Steps spent in [`LanePhase::Align`] without an estimate of the room axes.
    blind_steps: u32,
    /// The setpoint the last step steered toward.
    goal: Option<BodyVelocity>,
    /// The value a sector takes when it holds no unexplored cell of the room (the room's
    /// diagonal, SPEC.md), once seen: two sectors at once, or one sector on two steps while
    /// moving, at the same largest value.
    none_m: Option<f32>,
    /// The sector distances of the last step.
    last_sectors: [f32; SECTORS],
    /// Dead-reckoned position, metres, in a frame fixed at the room's first step.
    pos_m: [f64; 2],
    /// Dead-reckoned heading of the body in that frame, radians.
    heading_rad: f64,
    /// Where the mop-up was last seen to get somewhere, and the steps since.
    mop_anchor: ([f64; 2], u32),
    /// The sector the mop-up headed for when `mop_anchor` was set.
    mop_heading: Option<usize>,
    /// Steps each sector stays left out of the mop-up's choice.
    mop_banned: [u32; SECTORS],
    mop: ScriptedSearch,
}

/// Body-frame unit vector at `angle_rad`.
fn unit(angle_rad: f64) -> [f64; 2] {
    [angle_rad.cos(), angle_rad.sin()]
}

/// `a` wrapped into (-pi, pi].
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// The hazard distance toward body angle `angle_rad`: the least of the nearest ray and its
/// `spread` neighbours on each side (the perpendicular to a wall is the shortest ray to it).
fn ray_at(hazards: &[f32], angle_rad: f64, spread: usize) -> f64 {
    let n = hazards.len();
    if n == 0 {
        return f64::INFINITY;
    }
    let step = TAU / n as f64;
    let i = (angle_rad.rem_euclid(TAU) / step).round() as usize % n;
    (0..=2 * spread)
        .map(|j| hazards[(i + n + j - spread) % n])
        .filter(|h| h.is_finite())
        .map(f64::from)
        .fold(f64::INFINITY, f64::min)
}

/// The surface toward body angle `angle_rad` as the nearest ray and its two neighbours see it:
/// the least and the largest of the three, and whether they agree on a flat surface (a wall or
/// an obstacle's face square to the direction), not on the end of a door's jamb that one ray
/// grazes while its neighbour looks past it.
fn surface_at(hazards: &[f32], angle_rad: f64) -> (f64, f64, bool) {
    let n = hazards.len();
    if n == 0 {
        return (f64::INFINITY, f64::INFINITY, false);
    }
    let step = TAU / n as f64;
    let i = (angle_rad.rem_euclid(TAU) / step).round() as usize % n;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..3 {
        let h = f64::from(hazards[(i + n + j - 1) % n]);
        if !h.is_finite() {
            return (f64::INFINITY, f64::INFINITY, false);
        }
        lo = lo.min(h);
        hi = hi.max(h);
    }
    (lo, hi, hi - lo <= FLAT_SLACK_M + FLAT_SPREAD * lo)
}

/// The clip distance of the rays: the longest finite one (a ray at it hit nothing).
fn clip_distance(hazards: &[f32]) -> f32 {
    hazards
        .iter()
        .copied()
        .filter(|h| h.is_finite())
        .fold(0.0f32, f32::max)
}

/// How far toward body angle `angle_rad` the nearest surface the rays hit lies: the least
/// projection onto that direction of a hit within [`SIDE_HALF_ANGLE_RAD`] of it (rays at the
/// clip distance hit nothing). A ray straight through a door misses the wall the door is in;
/// the slanting ones beside it do not.
fn side_extent(hazards: &[f32], angle_rad: f64) -> f64 {
    let n = hazards.len();
    let clip = clip_distance(hazards);
    (0..n)
        .filter_map(|i| {
            let h = hazards[i];
            let off = wrap(TAU * i as f64 / n as f64 - angle_rad);
            (h.is_finite() && h < clip - 1e-3 && off.abs() <= SIDE_HALF_ANGLE_RAD)
                .then(|| f64::from(h) * off.cos())
        })
        .fold(f64::INFINITY, f64::min)
}

/// How far the body can fly toward body angle `angle_rad` before it reaches a surface: the
/// least distance along that direction of a hit within [`BAND_HALF_ANGLE_RAD`] of it and
/// [`BAND_HALF_M`] of the line (the rays at and beside the direction alone miss an obstacle's
/// corner the body would clip).
fn free_along(hazards: &[f32], angle_rad: f64) -> f64 {
    free_along_past(hazards, angle_rad, BAND_HALF_M, None)
}

/// [`free_along`] in a band `half_m` either side of the line, leaving out the hits that lie
/// `from_m` or more toward body angle `skip.0` where `skip` is `Some((angle, from_m))` (the
/// wall a lane ended at, which the step over to the next lane runs along).
fn free_along_past(hazards: &[f32], angle_rad: f64, half_m: f64, skip: Option<(f64, f64)>) -> f64 {
    let n = hazards.len();
    let clip = clip_distance(hazards);
    (0..n)
        .filter_map(|i| {
            let h = hazards[i];
            let off = wrap(TAU * i as f64 / n as f64 - angle_rad);
            if !(h.is_finite() && h < clip - 1e-3) || off.abs() > BAND_HALF_ANGLE_RAD {
                return None;
            }
            let h = f64::from(h);
            let a = TAU * i as f64 / n as f64;
            let beyond = skip.is_some_and(|(dir, from_m)| h * wrap(a - dir).cos() >= from_m);
            (h * off.sin().abs() < half_m && !beyond).then(|| h * off.cos())
        })
        .fold(f64::INFINITY, f64::min)
}

/// The sector distance toward body angle `angle_rad` (the sector whose centre is nearest).
fn sector_at(sectors: &[f32], angle_rad: f64) -> f64 {
    let n = sectors.len();
    if n == 0 {
        return f64::INFINITY;
    }
    let i = (angle_rad.rem_euclid(TAU) / (TAU / n as f64)).round() as usize % n;
    let d = f64::from(sectors[i]);
    if d.is_finite() { d } else { f64::INFINITY }
}

/// `angle_rad` moved to the nearest of the four room-axis directions `axes_rad + k pi/2`.
fn snap(angle_rad: f64, axes_rad: f64) -> f64 {
    let k = ((angle_rad - axes_rad) / FRAC_PI_2).round();
    wrap(axes_rad + k * FRAC_PI_2)
}

impl LaneSearch {
    /// A lane search for a camera of `view_radius_m`, default tuning.
    pub fn new(limits: Limits, view_radius_m: f64) -> Self {
        Self::with_params(limits, LaneParams::for_view_radius(view_radius_m))
    }

    /// A lane search with its own tuning.
    pub fn with_params(limits: Limits, params: LaneParams) -> Self {
        Self {
            limits,
            params,
            avoidance: AvoidanceParams {
                brake_mps2: LANE_BRAKE_MPS2,
                ..AvoidanceParams::default()
            },
            yaw: AxisYawHold::new(),
            phase: LanePhase::Align,
            lane_dir: 0.0,
            step_dir: 0.0,
            offset_m: 0.0,
            target_m: 0.0,
            ahead_m: None,
            stuck_steps: 0,
            seen_steps: 0,
            blind_steps: 0,
            goal: None,
            none_m: None,
            last_sectors: [f32::NAN; SECTORS],
            pos_m: [0.0; 2],
            heading_rad: 0.0,
            mop_anchor: ([0.0; 2], 0),
            mop_heading: None,
            mop_banned: [0; SECTORS],
            mop: ScriptedSearch::new(limits),
        }
    }

    /// What it is doing now.
    pub fn phase(&self) -> LanePhase {
        self.phase
    }

    /// Its tuning.
    pub fn params(&self) -> LaneParams {
        self.params
    }

    /// Estimated distance from the origin wall, metres (meaningful once the lanes began).
    pub fn offset_m(&self) -> f64 {
        self.offset_m
    }

    /// Whether sector distance `d` says the sector holds nothing of the room left to see.
    fn is_none(&self, d: f64) -> bool {
        self.none_m.is_some_and(|none| d >= f64::from(none) - 1e-3)
    }

    /// Learns the value of an empty sector (the room's diagonal): the largest of the sector
    /// distances when two sectors hold it at once, or one sector on two steps while moving (a
    /// real distance changes as the vehicle moves).
    fn learn_none(&mut self, sectors: &[f32], moving: bool) {
        let Ok(s) = <[f32; SECTORS]>::try_from(sectors) else {
            return;
        };
        let max = s.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        if max.is_finite() && max >= NONE_MIN_M && self.none_m.is_none_or(|none| max > none) {
            let twice = s.iter().filter(|&&v| v == max).count() >= 2;
            let held = moving
                && s.iter()
                    .zip(&self.last_sectors)
                    .any(|(v, last)| *v == max && *last == max);
            if twice || held {
                self.none_m = Some(max);
            }
        }
        self.last_sectors = s;
    }

    /// How far the room reaches toward body angle `angle_rad`, for picking the origin: a flat
    /// wall the rays trust; where the sector that way holds nothing left to see (a door, an
    /// opening into the next sub-map, or what is already seen), the edge of that, taken as the
    /// nearest surface the rays see on that side (the wall beside a door), no nearer than
    /// [`OPEN_EDGE_M`] and no farther than the first lane (so that lane runs here at the
    /// farthest, never beyond a wall the rays missed); else the farthest of the rays (the end
    /// of a jamb is no wall to start from).
    fn reach(&self, hazards: &[f32], sectors: &[f32], angle_rad: f64) -> f64 {
        let (near, far, flat) = surface_at(hazards, angle_rad);
        let open = self.is_none(sector_at(sectors, angle_rad));
        let first = self.params.lane_offset_m(0);
        if flat && near < RAY_TRUST_M && (!open || near <= first + GATE_M) {
            near
        } else if open {
            side_extent(hazards, angle_rad).clamp(OPEN_EDGE_M, first)
        } else {
            far.min(RAY_TRUST_M)
        }
    }

    /// Picks the origin (the nearest edge of the room along an axis, see [`Self::reach`]; with
    /// [`LaneParams::fixed_axis`], the nearer of the two near body 45 and 225 degrees) and the
    /// first lane's direction (the longer way along it, unless only the other way holds
    /// something left to see).
    fn begin(&mut self, hazards: &[f32], sectors: &[f32], axes_rad: f64) {
        let dirs: Vec<f64> = (0..4)
            .map(|k| wrap(axes_rad + k as f64 * FRAC_PI_2))
            .filter(|&d| {
                !self.params.fixed_axis
                    || wrap(d - FRAC_PI_4).abs() < FRAC_PI_4
                    || wrap(d + 3.0 * FRAC_PI_4).abs() < FRAC_PI_4
            })
            .collect();
        let reach = |a: f64| self.reach(hazards, sectors, a);
        let origin = dirs
            .iter()
            .copied()
            .min_by(|&a, &b| reach(a).total_cmp(&reach(b)))
            .unwrap_or(axes_rad);
        let offset = reach(origin);
        let (left, right) = (wrap(origin + FRAC_PI_2), wrap(origin - FRAC_PI_2));
        let room = |a: f64| !self.is_none(sector_at(sectors, a));
        let longer = if reach(left) >= reach(right) {
            left
        } else {
            right
        };
        self.lane_dir = match (room(left), room(right)) {
            (true, false) => left,
            (false, true) => right,
            _ => longer,
        };
        self.step_dir = wrap(origin + PI);
        self.offset_m = offset;
        self.phase = LanePhase::ToWall;
    }

    /// The velocity toward body angle `angle_rad` at full speed, hazard-limited.
    fn fly(&self, angle_rad: f64, hazards: &[f32]) -> [f64; 2] {
        avoid(
            full_speed(angle_rad, self.limits.max_vel_xy_mps),
            hazards,
            &self.avoidance,
        )
    }

    /// The velocity toward body angle `angle_rad` that can still stop within `left_m`, braking
    /// at `brake_mps2`, hazard-limited.
    fn arrive(&self, angle_rad: f64, left_m: f64, brake_mps2: f64, hazards: &[f32]) -> [f64; 2] {
        let speed = (2.0 * brake_mps2 * left_m.max(0.0)).sqrt();
        let full = full_speed(angle_rad, self.limits.max_vel_xy_mps);
        let scale = (speed / full[0].hypot(full[1])).min(1.0);
        avoid([full[0] * scale, full[1] * scale], hazards, &self.avoidance)
    }

    /// Ends the lane being flown: the next lane's offset, or the mop-up when none is left (the
    /// far wall is near, or nothing is left to see that way: the room ends in a door or an
    /// opening the rays look through).
    fn next_lane(&mut self, k: usize, hazards: &[f32], sectors: &[f32]) {
        let mut target = self.params.lane_offset_m(k + 1);
        let ahead = self.step_free(hazards, self.lane_dir);
        if ahead < RAY_TRUST_M {
            target = target.min(self.offset_m + ahead - self.params.wall_m);
        }
        let beyond = sector_at(sectors, self.step_dir);
        let full = self.params.lane_offset_m(k + 1);
        if self.is_none(beyond) {
            self.phase = LanePhase::MopUp;
            self.mop.reset();
        } else if target - self.target_m < MIN_STEP_M {
            // Cut short by something with cells left to see beyond it (an obstacle, not the
            // far wall): slide along the lane until the way over is clear.
            if ahead < full - self.offset_m + self.params.wall_m && beyond > ahead + 0.25 {
                self.lane_dir = wrap(self.lane_dir + PI);
                self.ahead_m = None;
                self.phase = LanePhase::Slide(k + 1);
            } else {
                self.phase = LanePhase::MopUp;
                self.mop.reset();
            }
        } else {
            self.target_m = target;
            self.lane_dir = wrap(self.lane_dir + PI);
            self.ahead_m = None;
            self.phase = LanePhase::Step(k + 1);
        }
    }

    /// How far the step over to the next lane is free ([`free_along_past`] toward the step
    /// direction in a band [`STEP_BAND_HALF_M`] wide each side), leaving out the wall the lane
    /// ended at, toward body angle `end_rad`, and whatever is flush with it.
    fn step_free(&self, hazards: &[f32], end_rad: f64) -> f64 {
        let end = ray_at(hazards, end_rad, 1);
        let skip = (end < RAY_TRUST_M).then_some((end_rad, end - 0.25));
        free_along_past(hazards, self.step_dir, STEP_BAND_HALF_M, skip)
    }

    /// The velocity over to the next lane: one that stops at the lane, and short of whatever
    /// the body would meet on the way, braking at [`WALL_BRAKE_MPS2`] (the vehicle lags a
    /// harder braking setpoint by a few tenths of a metre).
    fn step_velocity(&self, hazards: &[f32]) -> [f64; 2] {
        let left = (self.target_m - self.offset_m)
            .min(self.step_free(hazards, self.lane_dir + PI) - self.params.wall_m);
        self.arrive(self.step_dir, left, WALL_BRAKE_MPS2, hazards)
    }

    /// The velocity along the lane, steered toward its offset.
    ///
    /// Along the lane it keeps to the speed that stops by the lane's end, braking at
    /// [`WALL_BRAKE_MPS2`], for the nearer of the filtered and the raw hazard ahead: the
    /// hazard avoidance alone brakes later than the vehicle follows, and under pose noise a ray
    /// can read a wall a quarter metre farther than it is.
    fn lane_velocity(&self, hazards: &[f32]) -> [f64; 2] {
        let err = self.target_m - self.offset_m;
        let steer = (self.params.lateral_gain_per_m * err).clamp(-MAX_STEER, MAX_STEER);
        let (l, s) = (unit(self.lane_dir), unit(self.step_dir));
        let d = [l[0] + steer * s[0], l[1] + steer * s[1]];
        let mut v = self.fly(d[1].atan2(d[0]), hazards);
        let raw = ray_at(hazards, self.lane_dir, 2);
        let ahead = self.ahead_m.map_or(raw, |a| a.min(raw));
        let allowed = (2.0 * WALL_BRAKE_MPS2 * (ahead - self.params.end_m).max(0.0)).sqrt();
        crate::cap_along(&mut v, l, allowed);
        v
    }

    /// The mop-up's step: the nearest-sector search, watched. Where it stays within
    /// [`MOP_STUCK_M`] for [`MOP_STUCK_STEPS`] (cells it cannot reach, such as those in a gap
    /// narrower than the body between an obstacle and the wall, draw it back and forth), the
    /// sector it heads for is left out of its choice for [`MOP_BAN_STEPS`]: it is shown that
    /// sector empty.
    fn mop_up(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let sectors = obs.get(HAZARD_RAYS..HAZARD_RAYS + SECTORS).unwrap_or(&[]);
        // What an empty sector holds (the nearest-sector search takes the largest value for it).
        let empty = sectors
            .iter()
            .copied()
            .chain(self.none_m)
            .fold(f32::MIN, f32::max);
        let heading = self.mop.current_sector();
        let (anchor, steps) = self.mop_anchor;
        let moved = (self.pos_m[0] - anchor[0]).hypot(self.pos_m[1] - anchor[1]);
        if heading != self.mop_heading || moved > MOP_STUCK_M {
            // Only time spent heading for one sector without getting anywhere counts.
            self.mop_heading = heading;
            self.mop_anchor = (self.pos_m, 0);
        } else if steps + 1 >= MOP_STUCK_STEPS {
            // Left out only while another sector holds cells to see: with nothing else to
            // go for, trying on beats hovering.
            if let Some(k) = heading
                && (0..sectors.len()).any(|j| {
                    j != k && sectors[j] < empty - 1e-4 && self.mop_banned.get(j) == Some(&0)
                })
                && let Some(b) = self.mop_banned.get_mut(k)
            {
                *b = MOP_BAN_STEPS;
            }
            self.mop_anchor = (self.pos_m, 0);
        } else {
            self.mop_anchor = (anchor, steps + 1);
        }
        for b in &mut self.mop_banned {
            *b = b.saturating_sub(1);
        }
        let a = if self.mop_banned.iter().any(|&b| b > 0) && sectors.len() == SECTORS {
            let mut shown = obs.to_vec();
            for (k, &b) in self.mop_banned.iter().enumerate() {
                if b > 0 {
                    shown[HAZARD_RAYS + k] = empty;
                }
            }
            self.mop.act(&shown, setpoint)
        } else {
            self.mop.act(obs, setpoint)
        };
        self.guarded_mop(a, obs, setpoint)
    }

    /// The nearest-sector search's step, its speed kept to what stops short of whatever the
    /// body would meet on its way ([`free_along`], braking at [`WALL_BRAKE_MPS2`] to stop
    /// [`GUARD_STOP_M`] from it): its own hazard avoidance looks
    /// along each ray alone, and flying at a corner under pose noise it can be late.
    fn guarded_mop(
        &mut self,
        action: LocalAction,
        obs: &[f32],
        setpoint: &BodyVelocity,
    ) -> LocalAction {
        let Some(goal) = self.mop.goal() else {
            self.goal = None;
            return action;
        };
        let hazards = &obs[..HAZARD_RAYS.min(obs.len())];
        let mut v = [goal.vx_mps, goal.vy_mps];
        let speed = v[0].hypot(v[1]);
        if speed > 1e-6 {
            let u = [v[0] / speed, v[1] / speed];
            let free = free_along(hazards, u[1].atan2(u[0]));
            let allowed = (2.0 * WALL_BRAKE_MPS2 * (free - GUARD_STOP_M).max(0.0)).sqrt();
            crate::cap_along(&mut v, u, allowed);
        }
        let target = self
            .limits
            .clamp(BodyVelocity::new(v[0], v[1], goal.yaw_rate_radps));
        self.goal = Some(target);
        toward(setpoint, &target)
    }

    /// Predicts the tracked directions and the offset over the last step, then corrects them
    /// with this step's axes estimate and the ray back to the origin wall.
    fn track(&mut self, hazards: &[f32], vel: [f64; 2], yaw_rate: f64) {
        // Turning the body counter-clockwise turns every world direction clockwise in the body.
        self.lane_dir = wrap(self.lane_dir - yaw_rate * STEP_S);
        self.step_dir = wrap(self.step_dir - yaw_rate * STEP_S);
        if let Some(a) = self.yaw.axes_rad() {
            self.lane_dir = snap(self.lane_dir, a);
            self.step_dir = snap(self.step_dir, a);
        }
        let u = unit(self.step_dir);
        self.offset_m += (vel[0] * u[0] + vel[1] * u[1]) * STEP_S;
        let back = ray_at(hazards, self.step_dir + PI, 1);
        if back < RAY_TRUST_M && (back - self.offset_m).abs() < GATE_M {
            self.offset_m += WALL_GAIN * (back - self.offset_m);
        }
    }
}

impl LocalPolicy for LaneSearch {
    fn name(&self) -> String {
        "lane-search".to_string()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let hazards = &obs[..HAZARD_RAYS.min(obs.len())];
        let sectors = obs.get(HAZARD_RAYS..HAZARD_RAYS + SECTORS).unwrap_or(&[]);
        // The measured velocities (body x, y, yaw rate); zeros where they are missing or not
        // finite.
        let measured: [f64; 3] = obs
            .get(HAZARD_RAYS + SECTORS..HAZARD_RAYS + SECTORS + 3)
            .and_then(|v| <[f32; 3]>::try_from(v).ok())
            .map(|v| v.map(f64::from))
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .unwrap_or([0.0; 3]);
        let vel = [measured[0], measured[1]];
        let (sin, cos) = self.heading_rad.sin_cos();
        self.pos_m[0] += (cos * vel[0] - sin * vel[1]) * STEP_S;
        self.pos_m[1] += (sin * vel[0] + cos * vel[1]) * STEP_S;
        self.heading_rad = wrap(self.heading_rad + measured[2] * STEP_S);
        self.learn_none(sectors, vel[0].hypot(vel[1]) > MOVING_MPS);
        if self.phase == LanePhase::MopUp {
            return self.mop_up(obs, setpoint);
        }
        self.yaw.update(hazards, measured[2]);
        let yaw_rate = self
            .yaw
            .yaw_rate(setpoint.yaw_rate_radps, self.limits.max_yaw_rate_radps);
        if self.phase == LanePhase::Align {
            // A first estimate from one (noisy) scan can be far off; the lanes' directions are
            // taken once it has settled and the body is near its 45 degrees.
            if self.yaw.axes_rad().is_none() {
                self.blind_steps += 1;
                if self.blind_steps > BLIND_STEPS {
                    // Hovering would see the same scan for ever: search on until the walls
                    // show the axes.
                    let a = self.mop.act(obs, setpoint);
                    return self.guarded_mop(a, obs, setpoint);
                }
            }
            if let Some(a) = self.yaw.axes_rad() {
                self.seen_steps += 1;
                if self.seen_steps >= SETTLE_STEPS
                    && (yaw_rate.abs() < 0.1 || self.seen_steps >= 5 * SETTLE_STEPS)
                {
                    self.begin(hazards, sectors, a);
                }
            }
        } else {
            self.track(hazards, vel, measured[2]);
        }
        let v = match self.phase {
            LanePhase::ToWall => {
                if self.offset_m <= self.params.wall_m + 0.05 {
                    self.target_m = self.params.lane_offset_m(0);
                    self.phase = LanePhase::Lane(0);
                }
                // Braking for the nearer of the estimate and the ray that looks at the wall.
                let left =
                    self.offset_m.min(ray_at(hazards, self.step_dir + PI, 1)) - self.params.wall_m;
                self.arrive(self.step_dir + PI, left, WALL_BRAKE_MPS2, hazards)
            }
            LanePhase::Step(k) => {
                let err = self.target_m - self.offset_m;
                // Blocked: a surface square ahead, or something beside the way that the step
                // slowed to a stop for (its speed is kept short of whatever the body would
                // meet; a parallel wall seen from a noisy pose can stray into that band,
                // which must not end the step).
                let blocked = ray_at(hazards, self.step_dir, 1) < self.params.wall_m + 0.05
                    || self.stuck_steps >= STUCK_STEPS;
                if err < 0.1 || blocked {
                    if blocked {
                        self.target_m = self.offset_m;
                    }
                    self.stuck_steps = 0;
                    self.phase = LanePhase::Lane(k);
                }
                self.step_velocity(hazards)
            }
            LanePhase::Slide(k) => {
                let clear = self.params.lane_offset_m(k) - self.offset_m + self.params.wall_m;
                if self.step_free(hazards, self.lane_dir + PI) >= clear {
                    self.target_m = self.params.lane_offset_m(k);
                    self.phase = LanePhase::Step(k);
                    self.step_velocity(hazards)
                } else {
                    self.lane_velocity(hazards)
                }
            }
            LanePhase::Lane(_) => self.lane_velocity(hazards),
            LanePhase::Align | LanePhase::MopUp => avoid([0.0, 0.0], hazards, &self.avoidance),
        };
        if let LanePhase::Lane(k) | LanePhase::Slide(k) = self.phase {
            let raw = ray_at(hazards, self.lane_dir, 2);
            let ahead = match self.ahead_m {
                Some(a) => a + AHEAD_GAIN * (raw - a),
                None => raw,
            };
            self.ahead_m = Some(ahead);
            let left_ahead = sector_at(sectors, self.lane_dir);
            if matches!(self.phase, LanePhase::Slide(_)) {
                // The lane ends before the way over clears.
                if ahead < self.params.end_m {
                    self.phase = LanePhase::MopUp;
                    self.mop.reset();
                }
            } else {
                // Nothing left to see ahead in the lane's own sector, and a hazard near; or
                // nothing of the room ahead at all (a door or an opening the rays look
                // through).
                let seen_ahead = left_ahead > 1.0 && ahead < 1.2;
                if ahead < self.params.end_m || seen_ahead || self.is_none(left_ahead) {
                    self.next_lane(k, hazards, sectors);
                }
            }
        }
        if vel[0].hypot(vel[1]) < STUCK_MPS
            && matches!(
                self.phase,
                LanePhase::Lane(_) | LanePhase::Slide(_) | LanePhase::Step(_)
            )
        {
            self.stuck_steps += 1;
        } else {
            self.stuck_steps = 0;
        }
        if self.stuck_steps >= STUCK_STEPS
            && matches!(self.phase, LanePhase::Lane(_) | LanePhase::Slide(_))
        {
            self.phase = LanePhase::MopUp;
            self.mop.reset();
        }
        let target = self.limits.clamp(BodyVelocity::new(v[0], v[1], yaw_rate));
        self.goal = Some(target);
        toward(setpoint, &target)
    }

    fn goal(&self) -> Option<BodyVelocity> {
        self.goal
    }

    fn reset(&mut self) {
        *self = Self::with_params(self.limits, self.params);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_spaced_for_the_view_radius_and_keep_off_the_wall() {
        let p = LaneParams::for_view_radius(0.5);
        let lanes: Vec<f64> = (0..4).map(|k| p.lane_offset_m(k)).collect();
        assert_eq!(lanes, vec![0.6, 1.5, 2.5, 3.5]);
        let p = LaneParams::for_view_radius(1.0);
        assert_eq!(p.lane_offset_m(0), 1.0);
        assert_eq!(p.lane_offset_m(2), 5.0);
    }

    #[test]
    fn directions_snap_to_the_room_axes() {
        let a = 0.1;
        assert!((snap(0.1 + FRAC_PI_2 + 0.2, a) - (0.1 + FRAC_PI_2)).abs() < 1e-12);
        assert!((snap(-PI + 0.05, a) - wrap(0.1 + PI)).abs() < 1e-12);
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-FRAC_PI_4) + FRAC_PI_4).abs() < 1e-12);
    }

    /// Hazard rays in a rectangular room whose walls lie `walls[k]` metres away at body angle
    /// `axes + k pi/2`.
    fn room_rays(axes: f64, walls: [f64; 4]) -> Vec<f32> {
        (0..HAZARD_RAYS)
            .map(|i| {
                let a = TAU * i as f64 / HAZARD_RAYS as f64;
                (0..4)
                    .filter_map(|k| {
                        let c = (a - axes - k as f64 * FRAC_PI_2).cos();
                        (c > 1e-6).then(|| walls[k] / c)
                    })
                    .fold(6.0f64, f64::min) as f32
            })
            .collect()
    }

    #[test]
    fn a_fixed_axis_takes_its_origin_from_the_two_walls_on_the_body_45_degree_diagonal() {
        let limits = Limits::default();
        // The nearest wall is at body 135 degrees; those at 45 and 225 are 3 and 4 m away.
        let h = room_rays(FRAC_PI_4, [3.0, 1.0, 4.0, 5.0]);
        let mut nearest = LaneSearch::new(limits, 0.5);
        nearest.begin(&h, &[], FRAC_PI_4);
        assert!(
            (wrap(nearest.step_dir - (-FRAC_PI_4))).abs() < 1e-9,
            "{}",
            nearest.step_dir
        );
        let mut fixed = LaneSearch::with_params(
            limits,
            LaneParams {
                fixed_axis: true,
                ..LaneParams::for_view_radius(0.5)
            },
        );
        fixed.begin(&h, &[], FRAC_PI_4);
        // Origin at 45 degrees (3 m), so the lanes step toward 225 and run along 135 / 315,
        // the longer way first (5 m at 315 against 1 m at 135).
        assert!(
            (wrap(fixed.step_dir - 5.0 * FRAC_PI_4)).abs() < 1e-9,
            "{}",
            fixed.step_dir
        );
        assert!(
            (wrap(fixed.lane_dir + FRAC_PI_4)).abs() < 1e-9,
            "{}",
            fixed.lane_dir
        );
        assert!((fixed.offset_m - 3.0).abs() < 0.05, "{}", fixed.offset_m);
        // Whatever the nearest wall, the lanes' axis is the same in the body frame.
        let h = room_rays(FRAC_PI_4, [2.0, 5.0, 1.0, 0.8]);
        fixed.reset();
        fixed.begin(&h, &[], FRAC_PI_4);
        assert!(
            (wrap(fixed.step_dir - FRAC_PI_4)).abs() < 1e-9,
            "{}",
            fixed.step_dir
        );
    }

    #[test]
    fn a_ray_looks_at_its_nearest_neighbours() {
        let mut h = vec![6.0f32; HAZARD_RAYS];
        h[9] = 2.0; // 90 degrees
        h[10] = 1.5;
        assert_eq!(ray_at(&h, FRAC_PI_2, 0), 2.0);
        assert_eq!(ray_at(&h, FRAC_PI_2, 1), 1.5);
        assert_eq!(ray_at(&h, 0.0, 1), 6.0);
        let s = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
        assert_eq!(sector_at(&s, -FRAC_PI_4), 8.0);
        assert_eq!(sector_at(&s, PI), 5.0);
    }
}
