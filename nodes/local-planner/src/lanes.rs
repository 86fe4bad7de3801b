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
/// Braking assumed for steps and by the hazard avoidance at lane ends, m/s^2. The setpoint
/// may change by 2.5 m/s^2, but the vehicle lags it: at 0.8, noisy-pose runs overshot into
/// the wall.
const LANE_BRAKE_MPS2: f64 = 0.5;
/// Braking assumed flying head-on at the origin wall, m/s^2 (the scripted search's value).
const WALL_BRAKE_MPS2: f64 = 0.35;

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
    /// The setpoint the last step steered toward.
    goal: Option<BodyVelocity>,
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
            goal: None,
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

    /// Picks the origin wall (the nearest along an axis; with [`LaneParams::fixed_axis`], the
    /// nearer of the two near body 45 and 225 degrees) and the first lane's direction (the
    /// longer way along it).
    fn begin(&mut self, hazards: &[f32], axes_rad: f64) {
        let dirs: Vec<f64> = (0..4)
            .map(|k| wrap(axes_rad + k as f64 * FRAC_PI_2))
            .filter(|&d| {
                !self.params.fixed_axis
                    || wrap(d - FRAC_PI_4).abs() < FRAC_PI_4
                    || wrap(d + 3.0 * FRAC_PI_4).abs() < FRAC_PI_4
            })
            .collect();
        let dist = |a: f64| ray_at(hazards, a, 1);
        let origin = dirs
            .iter()
            .copied()
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .unwrap_or(axes_rad);
        self.step_dir = wrap(origin + PI);
        let (left, right) = (wrap(origin + FRAC_PI_2), wrap(origin - FRAC_PI_2));
        self.lane_dir = if dist(left) >= dist(right) {
            left
        } else {
            right
        };
        self.offset_m = dist(origin).min(RAY_TRUST_M);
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

    /// Ends the lane being flown: the next lane's offset, or the mop-up when none is left.
    fn next_lane(&mut self, k: usize, hazards: &[f32]) {
        let mut target = self.params.lane_offset_m(k + 1);
        let ahead = ray_at(hazards, self.step_dir, 1);
        if ahead < RAY_TRUST_M {
            target = target.min(self.offset_m + ahead - self.params.wall_m);
        }
        if target - self.target_m < MIN_STEP_M {
            self.phase = LanePhase::MopUp;
            self.mop.reset();
        } else {
            self.target_m = target;
            self.lane_dir = wrap(self.lane_dir + PI);
            self.ahead_m = None;
            self.phase = LanePhase::Step(k + 1);
        }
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
        if self.phase == LanePhase::MopUp {
            let a = self.mop.act(obs, setpoint);
            self.goal = self.mop.goal();
            return a;
        }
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
        self.yaw.update(hazards, measured[2]);
        let yaw_rate = self
            .yaw
            .yaw_rate(setpoint.yaw_rate_radps, self.limits.max_yaw_rate_radps);
        if self.phase == LanePhase::Align {
            // A first estimate from one (noisy) scan can be far off; the lanes' directions are
            // taken once it has settled and the body is near its 45 degrees.
            if let Some(a) = self.yaw.axes_rad() {
                self.seen_steps += 1;
                if self.seen_steps >= SETTLE_STEPS
                    && (yaw_rate.abs() < 0.1 || self.seen_steps >= 5 * SETTLE_STEPS)
                {
                    self.begin(hazards, a);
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
                self.arrive(
                    self.step_dir + PI,
                    self.offset_m - self.params.wall_m,
                    WALL_BRAKE_MPS2,
                    hazards,
                )
            }
            LanePhase::Step(k) => {
                let err = self.target_m - self.offset_m;
                let blocked = ray_at(hazards, self.step_dir, 1) < self.params.wall_m + 0.05;
                if err < 0.1 || blocked {
                    if blocked {
                        self.target_m = self.offset_m;
                    }
                    self.phase = LanePhase::Lane(k);
                }
                self.arrive(self.step_dir, err, LANE_BRAKE_MPS2, hazards)
            }
            LanePhase::Lane(_) => {
                let err = self.target_m - self.offset_m;
                let steer = (self.params.lateral_gain_per_m * err).clamp(-MAX_STEER, MAX_STEER);
                let (l, s) = (unit(self.lane_dir), unit(self.step_dir));
                let d = [l[0] + steer * s[0], l[1] + steer * s[1]];
                self.fly(d[1].atan2(d[0]), hazards)
            }
            LanePhase::Align | LanePhase::MopUp => avoid([0.0, 0.0], hazards, &self.avoidance),
        };
        if let LanePhase::Lane(k) = self.phase {
            let raw = ray_at(hazards, self.lane_dir, 2);
            let ahead = match self.ahead_m {
                Some(a) => a + AHEAD_GAIN * (raw - a),
                None => raw,
            };
            self.ahead_m = Some(ahead);
            // Nothing left to see ahead in the lane's own sector, and a hazard near.
            let seen_ahead = sector_at(sectors, self.lane_dir) > 1.0 && ahead < 1.2;
            if ahead < self.params.end_m || seen_ahead {
                self.next_lane(k, hazards);
            }
        }
        if vel[0].hypot(vel[1]) < STUCK_MPS && matches!(self.phase, LanePhase::Lane(_)) {
            self.stuck_steps += 1;
        } else {
            self.stuck_steps = 0;
        }
        if self.stuck_steps >= STUCK_STEPS {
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
        nearest.begin(&h, FRAC_PI_4);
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
        fixed.begin(&h, FRAC_PI_4);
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
        fixed.begin(&h, FRAC_PI_4);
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
