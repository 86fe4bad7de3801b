//! A *privileged* coverage expert for imitation: a boustrophedon that reads a pose and a set of
//! unexplored cells of the room, not the observation vector. [`CoverSource`] says which: the
//! estimate and the map manager's belief, the truth, or (the DAgger teacher of the shipped
//! small-camera policy) the true pose and the belief, the cells the learner's sector distances
//! show.
//!
//! The lane search (`scoutflow_local_planner::lanes`) flies from the observation alone, so it
//! must remember which lane it is on and how far it is from the wall it began at. Imitating it
//! without that memory levels off near 70 % at a 0.5 m view radius, and DAgger does not help:
//! asked about a vehicle that the learner took somewhere else, it still answers for its own
//! lane (docs/imitation.md, "2026-12-21"). This expert keeps **no state at all**. Each step it
//! decides from the pose and the cells it reads, so it answers "what would you do from here"
//! for any state a learner reaches, which is what DAgger labels need (the teacher-student setup
//! of privileged imitation: Chen et al., "Learning by Cheating", CoRL 2019).
//!
//! - **Lanes.** The lanes run along the room axis nearest the body's 135 / 315 degree
//!   diagonal (the body is held at 45 degrees to the walls, so this is one room axis for the
//!   whole search and a function of the body frame). They lie `r + 2 r k` from each wall
//!   ([`lane_positions`]), meeting in the middle, so that each sees whole columns of cells and
//!   they are the same seen from either wall; the outer ones keep `wall_m` from the walls, and
//!   a lane ends `end_wall_m` from the wall ahead. A cell belongs to the nearest lane.
//! - **Which cell next.** Of the unexplored cells, the one of least cost: `|dt|`, plus
//!   `lateral_weight |dn|`, plus `edge_weight` per lane between a cell's lane (if not the lane
//!   in hand) and the nearer edge of the unexplored band, plus `reverse_cost_m` if it lies
//!   behind the velocity along the lane. The edge term sweeps the band from one side; the
//!   reverse term keeps the direction of travel (the measured velocity, which the observation
//!   carries, is the only "memory").
//! - **How.** Off the target's lane it steps across (braking into the lane); on it, it flies
//!   toward the end of the contiguous run of unexplored cells at up to `v_diag` and brakes
//!   into the run's end. Where the straight line to the target crosses an obstacle (within
//!   0.4 m of it), it flies instead toward the farthest point in sight on a grid path around
//!   it ([`CoverView::obstacles`]; without this the avoidance held it at the obstacle's face).
//!   The command then passes the hazard avoidance of the scripted search
//!   (on rays cast from the pose it reads), and the yaw is held at 45 degrees to the walls.
//!
//! The view it reads is filled by [`watch`], given to [`scoutflow_runner::run_mission_watched`].

use std::f64::consts::FRAC_PI_4;
use std::sync::{Arc, Mutex};

use scoutflow_local_planner::scripted::{AvoidanceParams, avoid, wrap_quarter};
use scoutflow_local_planner::{LocalPolicy, toward};
use scoutflow_map_manager::Task;
use scoutflow_msg::{BodyVelocity, HAZARD_RAYS, LocalAction, Pose2, SEARCH_OBS_LEN};
use scoutflow_vehicle::Limits;

use scoutflow_runner::Watched;

/// A room cell is 0.5 m.
const CELL_M: f64 = 0.5;
/// How much nearer than the view radius a cell's target point must be, metres.
const REACH_SLACK_M: f64 = 0.02;
/// A straight line to the next cell that comes nearer an obstacle than this (centre to
/// surface, metres) is blocked: the expert goes around instead.
const LINE_CLEAR_M: f64 = 0.4;
/// The detour's grid: its step, and the least distance of its free points from an obstacle and
/// from the walls, metres.
const DETOUR_STEP_M: f64 = 0.25;
const DETOUR_CLEAR_M: f64 = 0.6;
const DETOUR_WALL_M: f64 = 0.45;

/// What the expert may read: the pose estimate and, while a room is searched, its rectangle
/// and its unexplored explorable cells (world frame).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoverView {
    /// The pose estimate of this tick (`None` before the first).
    pub pose: Option<Pose2>,
    /// Lower-left and upper-right corners of the room being searched (`None`: no search).
    pub room: Option<([f64; 2], [f64; 2])>,
    /// Centres of that room's explorable cells the belief has not explored.
    pub unexplored: Vec<[f64; 2]>,
    /// The 36 hazard rays from that pose (SPEC.md order and clip): what the avoidance reads.
    /// Empty: the observation's rays.
    pub hazards: Vec<f32>,
    /// The obstacles of that room (convex polygons, counter-clockwise, world frame): what a
    /// detour goes around when the straight line to the next cell crosses one.
    pub obstacles: Vec<Vec<[f64; 2]>>,
}

/// Which state the expert reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoverSource {
    /// The pose estimate and the map manager's belief: what the vehicle knows.
    Belief,
    /// The true pose and the true coverage: what a teacher in simulation can know. With pose
    /// noise (white, 0.1 m a tick) the belief marks cells explored that were never within the
    /// view radius, and lanes steered by the estimate wander; the truth has neither.
    Truth,
    /// The true pose and the map manager's belief: the cells the vehicle believes unexplored
    /// (what its observation's sector distances show), flown to without the pose noise. The
    /// DAgger teacher of a learner that sees only the belief: its targets agree with the
    /// observation, its steering does not carry the noise.
    BeliefMap,
}

impl CoverSource {
    /// `belief` or `truth`.
    pub fn as_str(self) -> &'static str {
        match self {
            CoverSource::Belief => "belief",
            CoverSource::Truth => "truth",
            CoverSource::BeliefMap => "belief-map",
        }
    }
}

/// Fills `view` from one tick of the mission (the watcher of [`scoutflow_runner::run_mission_watched`]),
/// reading the state `source` names. The room is the map manager's search task in hand.
pub fn watch(view: &Mutex<CoverView>, source: CoverSource, w: &Watched<'_>) {
    let mut v = match view.lock() {
        Ok(v) => v,
        Err(p) => p.into_inner(),
    };
    let pose = match source {
        CoverSource::Belief => *w.estimate,
        CoverSource::Truth | CoverSource::BeliefMap => w.truth,
    };
    v.pose = Some(pose);
    v.unexplored.clear();
    v.room = None;
    v.obstacles.clear();
    let mm = w.map;
    let world = mm.world();
    v.hazards.resize(HAZARD_RAYS, 0.0);
    world.hazard_rays(&pose, &[], world.config().search_ray_max_m, &mut v.hazards);
    if let Task::Search { room } = *mm.task() {
        let world = mm.world();
        if let Some(r) = world.map().rooms.get(room) {
            v.room = Some((r.min, r.max));
            v.obstacles.extend(
                world
                    .map()
                    .obstacles
                    .iter()
                    .filter(|o| {
                        o.polygon.iter().any(|q| {
                            (r.min[0]..=r.max[0]).contains(&q[0])
                                && (r.min[1]..=r.max[1]).contains(&q[1])
                        })
                    })
                    .map(|o| o.polygon.clone()),
            );
            let explored = match source {
                CoverSource::Belief | CoverSource::BeliefMap => mm.belief(),
                CoverSource::Truth => w.truth_explored,
            };
            v.unexplored.extend(
                world
                    .cells(room)
                    .iter()
                    .enumerate()
                    .filter(|(i, c)| c.explorable && !explored.is_explored(room, *i))
                    .map(|(_, c)| c.center),
            );
        }
    }
}

/// Tuning of [`CoverSearch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverParams {
    /// The camera's view radius, metres: lanes `2 r` apart.
    pub view_radius_m: f64,
    /// The least distance from a lane to a wall, metres.
    pub wall_m: f64,
    /// The least distance from a lane's end to the wall ahead, metres: below `wall_m`, the
    /// vehicle flies on into the corners (with a 0.5 m camera a corner cell is seen from
    /// 0.5 m of the end wall and 0.6 m of the side wall, not from 0.6 m of both).
    pub end_wall_m: f64,
    /// Cost of a metre across the lanes, in metres along them.
    pub lateral_weight: f64,
    /// Cost per lane between a cell's lane and the nearer edge of the unexplored band, metres.
    pub edge_weight: f64,
    /// Cost of a cell behind the direction of travel along the lane, metres.
    pub reverse_cost_m: f64,
    /// Braking assumed into a lane or a run's end, m/s^2.
    pub brake_mps2: f64,
    /// Lateral error beyond which the vehicle steps across before flying on, metres.
    pub step_band_m: f64,
    /// How far the vehicle's velocity lags its setpoint, seconds: braking and the avoidance
    /// count the distance flown meanwhile.
    pub lag_s: f64,
    /// The hazard avoidance's safe distance, metres: below `wall_m`, so that the lanes along
    /// the walls are not pushed off by it.
    pub d_safe_m: f64,
    /// The least clearance from every obstacle of a point the teacher flies to, metres; 0: no
    /// check (the teacher of the policies before issue 20). With it, a lane point inside or
    /// against an obstacle (furniture along a wall, a cluster) moves across the lane, up to
    /// where the cell is still in view, to a clear point; a cell with none is left alone,
    /// where the teacher without the check flew at it and hovered beside the obstacle for good.
    pub aim_clear_m: f64,
    /// How far from every obstacle the straight line to the target must keep before the
    /// teacher flies it instead of a detour, metres (the detour's grid keeps 0.2 m more); 0:
    /// the teacher before issue 20 (0.4 m, 0.1 m more than the body radius).
    pub pass_clear_m: f64,
}

impl CoverParams {
    /// The command-line options that tune the expert: `--wall`, `--end-wall`, `--d-safe`,
    /// `--brake`, `--aim-clear`, `--lag` and `--pass-clear`, each taking a positive number
    /// (metres; m/s^2 for `--brake`, seconds for `--lag`).
    pub const OPTIONS: [&'static str; 7] = [
        "--wall",
        "--end-wall",
        "--d-safe",
        "--brake",
        "--aim-clear",
        "--lag",
        "--pass-clear",
    ];

    /// Sets the field that option `name` ([`Self::OPTIONS`]) names from `value`; an error names
    /// the option and the value when the option is unknown or the value not a positive number.
    pub fn set_option(&mut self, name: &str, value: &str) -> Result<(), String> {
        let field = match name {
            "--wall" => &mut self.wall_m,
            "--end-wall" => &mut self.end_wall_m,
            "--d-safe" => &mut self.d_safe_m,
            "--brake" => &mut self.brake_mps2,
            "--aim-clear" => &mut self.aim_clear_m,
            "--lag" => &mut self.lag_s,
            "--pass-clear" => &mut self.pass_clear_m,
            _ => {
                return Err(format!(
                    "{name}: not an option of the expert (those are {})",
                    Self::OPTIONS.join(", ")
                ));
            }
        };
        *field = value
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x > 0.0)
            .ok_or(format!("{name} {value:?}: must be a positive number"))?;
        Ok(())
    }

    /// Defaults for a camera of `view_radius_m`.
    pub fn for_view_radius(view_radius_m: f64) -> Self {
        Self {
            view_radius_m,
            wall_m: 0.6,
            end_wall_m: 0.6,
            lateral_weight: 1.0,
            edge_weight: 0.5,
            reverse_cost_m: 2.0,
            brake_mps2: 0.5,
            step_band_m: 0.3,
            d_safe_m: 0.5,
            lag_s: 0.4,
            aim_clear_m: 0.0,
            pass_clear_m: 0.0,
        }
    }
}

/// The privileged coverage expert (module docs).
#[derive(Debug, Clone)]
pub struct CoverSearch {
    limits: Limits,
    params: CoverParams,
    avoidance: AvoidanceParams,
    view: Arc<Mutex<CoverView>>,
    goal: Option<BodyVelocity>,
}

/// Where the lanes run across a room spanning `[n0, n1]`, ascending: `r + 2 r k` from each wall
/// (so each lane sees whole columns of cells, `2 r` wide, and the lanes are the same seen from
/// either wall, which the body frame cannot tell apart), meeting in the middle, and never nearer
/// a wall than `wall_m`.
pub fn lane_positions(n0: f64, n1: f64, r: f64, wall_m: f64) -> Vec<f64> {
    let (lo, hi) = (n0 + wall_m, (n1 - wall_m).max(n0 + wall_m));
    let mid = 0.5 * (n0 + n1);
    let mut out = Vec::new();
    let mut k = 0.0;
    while n0 + r + 2.0 * r * k <= mid + 1e-9 {
        out.push(n0 + r + 2.0 * r * k);
        out.push(n1 - r - 2.0 * r * k);
        k += 1.0;
    }
    if out.is_empty() {
        out.push(mid);
    }
    let mut out: Vec<f64> = out.into_iter().map(|n| n.clamp(lo, hi)).collect();
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    // The middle may be left with two lanes that see the same cells, or with a gap wider than
    // 2 r (a room whose width is not a multiple of 2 r): close the gap with a lane between.
    let mut filled = Vec::with_capacity(out.len() + 1);
    for w in out.windows(2) {
        filled.push(w[0]);
        if w[1] - w[0] > 2.0 * r + 1e-9 {
            filled.push(0.5 * (w[0] + w[1]));
        }
    }
    if let Some(last) = out.last() {
        filled.push(*last);
    }
    filled
}

/// Distance from `p` to a convex polygon with counter-clockwise vertices, metres (0 inside).
fn polygon_distance(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let n = poly.len();
    let mut inside = n >= 3;
    let mut best = f64::INFINITY;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let (px, py) = (p[0] - a[0], p[1] - a[1]);
        if ex * py - ey * px < 0.0 {
            inside = false;
        }
        let l2 = ex * ex + ey * ey;
        let t = if l2 > 0.0 {
            ((px * ex + py * ey) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((px - t * ex).hypot(py - t * ey));
    }
    if inside { 0.0 } else { best }
}

/// Distance from `p` to the nearest of `obstacles`, metres (infinite with none).
fn obstacle_clearance(obstacles: &[Vec<[f64; 2]>], p: [f64; 2]) -> f64 {
    obstacles
        .iter()
        .map(|o| polygon_distance(o, p))
        .fold(f64::INFINITY, f64::min)
}

/// Whether the segment from `a` to `b` keeps `clear` metres from every obstacle (sampled every
/// 0.1 m, `a` itself left out, so that a vehicle already near one can still leave).
fn segment_clear(obstacles: &[Vec<[f64; 2]>], a: [f64; 2], b: [f64; 2], clear: f64) -> bool {
    if obstacles.is_empty() {
        return true;
    }
    let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.1).ceil().max(1.0) as usize;
    (1..=n).all(|i| {
        let t = i as f64 / n as f64;
        let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        obstacle_clearance(obstacles, p) >= clear
    })
}

/// A waypoint from `from` toward `goal` around `obstacles`, inside the room `(min, max)`: a
/// breadth-first search over a 0.25 m grid of points clear of the obstacles and the walls, to
/// the reachable point nearest `goal`; of that path, the farthest point in straight sight of
/// `from`. `None` where the room has no grid or nothing is reachable.
fn detour(
    (min, max): ([f64; 2], [f64; 2]),
    obstacles: &[Vec<[f64; 2]>],
    from: [f64; 2],
    goal: [f64; 2],
    (line_clear_m, grid_clear_m): (f64, f64),
) -> Option<[f64; 2]> {
    let g = DETOUR_STEP_M;
    let nx = ((max[0] - min[0]) / g).floor() as usize;
    let ny = ((max[1] - min[1]) / g).floor() as usize;
    if nx == 0 || ny == 0 {
        return None;
    }
    let centre = |c: usize| {
        [
            min[0] + ((c % nx) as f64 + 0.5) * g,
            min[1] + ((c / nx) as f64 + 0.5) * g,
        ]
    };
    let free: Vec<bool> = (0..nx * ny)
        .map(|c| {
            let q = centre(c);
            let wall = (q[0] - min[0])
                .min(max[0] - q[0])
                .min(q[1] - min[1])
                .min(max[1] - q[1]);
            wall >= DETOUR_WALL_M && obstacle_clearance(obstacles, q) >= grid_clear_m
        })
        .collect();
    let cell = |p: [f64; 2]| {
        let i = ((p[0] - min[0]) / g).floor().clamp(0.0, (nx - 1) as f64) as usize;
        let j = ((p[1] - min[1]) / g).floor().clamp(0.0, (ny - 1) as f64) as usize;
        j * nx + i
    };
    let start = cell(from);
    let mut prev = vec![usize::MAX; nx * ny];
    prev[start] = start;
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(c) = queue.pop_front() {
        let (i, j) = (c % nx, c / nx);
        let next = [
            (i > 0).then(|| c - 1),
            (i + 1 < nx).then(|| c + 1),
            (j > 0).then(|| c - nx),
            (j + 1 < ny).then(|| c + nx),
        ];
        for n in next.into_iter().flatten() {
            if free[n] && prev[n] == usize::MAX {
                prev[n] = c;
                queue.push_back(n);
            }
        }
    }
    let d2 = |q: [f64; 2]| (q[0] - goal[0]).powi(2) + (q[1] - goal[1]).powi(2);
    let end = (0..nx * ny)
        .filter(|&c| prev[c] != usize::MAX)
        .min_by(|&a, &b| d2(centre(a)).total_cmp(&d2(centre(b))))?;
    let mut path = vec![end];
    while let Some(&c) = path.last() {
        if c == start {
            break;
        }
        path.push(prev[c]);
    }
    // `path` runs from the end back to the start: the first point in sight is the farthest.
    path.iter()
        .map(|&c| centre(c))
        .find(|&q| segment_clear(obstacles, from, q, line_clear_m))
        .or_else(|| path.iter().rev().nth(1).map(|&c| centre(c)))
}

/// Index of the value of `xs` (not empty) nearest `x`.
fn nearest(xs: &[f64], x: f64) -> usize {
    let mut best = 0;
    for (i, v) in xs.iter().enumerate() {
        if (v - x).abs() < (xs[best] - x).abs() {
            best = i;
        }
    }
    best
}

impl CoverSearch {
    /// An expert reading `view` (which [`watch`] fills), default tuning for `view_radius_m`.
    pub fn new(limits: Limits, view_radius_m: f64, view: Arc<Mutex<CoverView>>) -> Self {
        Self::with_params(limits, CoverParams::for_view_radius(view_radius_m), view)
    }

    /// An expert with its own tuning.
    pub fn with_params(limits: Limits, params: CoverParams, view: Arc<Mutex<CoverView>>) -> Self {
        Self {
            limits,
            params,
            avoidance: AvoidanceParams {
                d_safe_m: params.d_safe_m,
                brake_mps2: params.brake_mps2,
                ..AvoidanceParams::default()
            },
            view,
            goal: None,
        }
    }

    /// The velocity goal (body frame, before avoidance) and yaw rate for this view and measured
    /// body velocity: zero speed when nothing is left that it can see; `None` before there is
    /// a pose and a room to search.
    fn plan(&self, view: &CoverView, vel_body: [f64; 2]) -> Option<([f64; 2], f64)> {
        let pose = view.pose?;
        let yaw_rate = (-1.2 * wrap_quarter(pose.yaw_rad - FRAC_PI_4)).clamp(
            -self.limits.max_yaw_rate_radps,
            self.limits.max_yaw_rate_radps,
        );
        let (min, max) = view.room?;
        if view.unexplored.is_empty() {
            return Some(([0.0, 0.0], yaw_rate));
        }
        let p = &self.params;
        let r = p.view_radius_m;
        // Lanes along the room axis nearest the body's 135-degree direction.
        let a = pose.yaw_rad + 3.0 * FRAC_PI_4;
        let along_x = a.cos().abs() >= a.sin().abs();
        // (t, n): along and across the lanes.
        let split = |v: [f64; 2]| if along_x { (v[0], v[1]) } else { (v[1], v[0]) };
        let join = |t: f64, n: f64| if along_x { [t, n] } else { [n, t] };
        let (t0, n0) = split(min);
        let (t1, n1) = split(max);
        let (tv, nv) = split(pose.position());
        let (vt, vn) = split(pose.rotate_to_world(vel_body));
        let slots = (((t1 - t0) / CELL_M) - 1e-9).ceil().max(1.0) as usize;
        let (n_lo, n_hi) = (n0 + p.wall_m, (n1 - p.wall_m).max(n0 + p.wall_m));
        let (t_lo, t_hi) = (
            t0 + p.end_wall_m,
            (t1 - p.end_wall_m).max(t0 + p.end_wall_m),
        );
        let lane_set = lane_positions(n0, n1, r, p.wall_m);
        let lanes = lane_set.len();
        let lane_n = |k: usize| lane_set[k];
        let slot_t = |j: usize| (t0 + (j as f64 + 0.5) * CELL_M).clamp(t_lo, t_hi);
        let mut grid = vec![false; lanes * slots];
        let mut aim: Vec<f64> = (0..lanes * slots).map(|i| lane_n(i / slots)).collect();
        for c in &view.unexplored {
            let (tc, nc) = split(*c);
            // A cell that no point `wall_m` clear of the side walls and `end_wall_m` of the end
            // walls sees (a corner cell, for a small camera and 0.6 m margins) is left alone:
            // flying at it would not explore it.
            if (tc - tc.clamp(t_lo, t_hi)).hypot(nc - nc.clamp(n_lo, n_hi)) > r - REACH_SLACK_M {
                continue;
            }
            let k = nearest(&lane_set, nc);
            let j = (((tc - t0) / CELL_M).floor().max(0.0) as usize).min(slots - 1);
            // Where across the lanes to be to see it: on its lane, unless the lane's point
            // beside it is too far (a cell between lanes at a lane's end), then nearer it.
            let lane = lane_n(k);
            let far = (tc - slot_t(j)).hypot(nc - lane) > r - REACH_SLACK_M;
            let idx = k * slots + j;
            if p.aim_clear_m > 0.0 {
                let want = if far { nc.clamp(n_lo, n_hi) } else { aim[idx] };
                let in_view = |n: f64| (tc - slot_t(j)).hypot(nc - n) <= r - REACH_SLACK_M;
                let clear = |n: f64| {
                    obstacle_clearance(&view.obstacles, join(slot_t(j), n)) >= p.aim_clear_m
                };
                // The clear point across the lane nearest the wanted one, the cell in view.
                let found = std::iter::once(0.0)
                    .chain((1..=8).flat_map(|i| [-0.25 * i as f64, 0.25 * i as f64]))
                    .map(|d| (want + d).clamp(n_lo, n_hi))
                    .find(|&n| in_view(n) && clear(n));
                let Some(n) = found else { continue };
                grid[idx] = true;
                aim[idx] = n;
                continue;
            }
            grid[idx] = true;
            if far {
                aim[idx] = nc.clamp(n_lo, n_hi);
            }
        }
        let occupied = |k: usize| (0..slots).any(|j| grid[k * slots + j]);
        // Nothing left that a point clear of the walls sees: hold still (the avoidance still
        // keeps the vehicle off the walls).
        let hold = Some(([0.0, 0.0], yaw_rate));
        let Some(kmin) = (0..lanes).find(|&k| occupied(k)) else {
            return hold;
        };
        let kmax = (0..lanes).rev().find(|&k| occupied(k)).unwrap_or(kmin);
        let mut best: Option<(f64, usize, usize)> = None;
        for k in kmin..=kmax {
            let edge = (k - kmin).min(kmax - k) as f64;
            for j in (0..slots).filter(|&j| grid[k * slots + j]) {
                let dn = (aim[k * slots + j] - nv).abs();
                // The edge term only ranks lanes to move to, never the lane in hand.
                let edge = if dn < r { 0.0 } else { edge };
                let dt = slot_t(j) - tv;
                let reverse = dn < r && vt.abs() > 0.15 && dt * vt < 0.0;
                let cost = dt.abs()
                    + p.lateral_weight * dn
                    + p.edge_weight * edge
                    + if reverse { p.reverse_cost_m } else { 0.0 };
                if best.is_none_or(|(c, _, _)| cost < c - 1e-9) {
                    best = Some((cost, k, j));
                }
            }
        }
        let Some((_, k, j)) = best else {
            return hold;
        };
        let vmax = self.limits.max_vel_xy_mps * std::f64::consts::SQRT_2;
        // Around an obstacle that the straight line to the target crosses (without this the
        // avoidance stops the vehicle at the obstacle's face, for good).
        let target = join(slot_t(j), aim[k * slots + j]);
        let here = pose.position();
        let clear = if p.pass_clear_m > 0.0 {
            (
                p.pass_clear_m,
                p.pass_clear_m + DETOUR_CLEAR_M - LINE_CLEAR_M,
            )
        } else {
            (LINE_CLEAR_M, DETOUR_CLEAR_M)
        };
        let around = (!segment_clear(&view.obstacles, here, target, clear.0))
            .then(|| detour((min, max), &view.obstacles, here, target, clear))
            .flatten();
        if let Some(w) = around {
            let d = [w[0] - here[0], w[1] - here[1]];
            let n = d[0].hypot(d[1]);
            if n > 1e-6 {
                let speed = (0.3 + 0.8 * n).min(vmax);
                return Some((
                    self.body_command(&pose, [d[0] / n * speed, d[1] / n * speed]),
                    yaw_rate,
                ));
            }
        }
        // The speed toward a point `d` ahead that still stops there, given that the vehicle
        // lags the setpoint by `lag_s` at its speed `w` along the same axis.
        let brake = |d: f64, w: f64| {
            let left = (d.abs() - (w * d.signum()).max(0.0) * p.lag_s).max(0.0);
            (2.0 * p.brake_mps2 * left).sqrt().min(vmax) * d.signum()
        };
        let e_n = aim[k * slots + j] - nv;
        let (v_t, v_n) = if e_n.abs() > p.step_band_m {
            // Step across to the target's lane, drifting toward its slot.
            ((1.0 * (slot_t(j) - tv)).clamp(-0.3, 0.3), brake(e_n, vn))
        } else {
            // Fly the lane to the end of the run of unexplored cells the target begins.
            let dir: isize = if slot_t(j) >= tv { 1 } else { -1 };
            let mut end = j as isize;
            while (0..slots as isize).contains(&(end + dir))
                && grid[k * slots + (end + dir) as usize]
            {
                end += dir;
            }
            (
                brake(slot_t(end as usize) - tv, vt),
                (2.0 * e_n).clamp(-0.35, 0.35),
            )
        };
        Some((self.body_command(&pose, join(v_t, v_n)), yaw_rate))
    }

    /// A world-frame velocity in the body frame, scaled (direction kept) into the per-axis limit.
    fn body_command(&self, pose: &Pose2, world: [f64; 2]) -> [f64; 2] {
        let mut body = pose.rotate_to_body(world);
        let m = body[0].abs().max(body[1].abs());
        if m > self.limits.max_vel_xy_mps {
            let s = self.limits.max_vel_xy_mps / m;
            body = [body[0] * s, body[1] * s];
        }
        body
    }
}

impl LocalPolicy for CoverSearch {
    fn name(&self) -> String {
        format!("cover-search(r={})", self.params.view_radius_m)
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let vel = if obs.len() == SEARCH_OBS_LEN {
            [f64::from(obs[44]), f64::from(obs[45])]
        } else {
            [setpoint.vx_mps, setpoint.vy_mps]
        };
        let (planned, hazards) = {
            let view = match self.view.lock() {
                Ok(v) => v,
                Err(p) => p.into_inner(),
            };
            let hazards = if view.hazards.len() == HAZARD_RAYS {
                view.hazards.clone()
            } else {
                obs.get(..HAZARD_RAYS)
                    .map(<[f32]>::to_vec)
                    .unwrap_or_default()
            };
            (self.plan(&view, vel), hazards)
        };
        let goal = match planned {
            Some((v, yaw_rate)) => {
                let v = if hazards.is_empty() {
                    v
                } else {
                    // The rays as they will read once the lag is flown out.
                    let ahead: Vec<f32> = hazards
                        .iter()
                        .enumerate()
                        .map(|(i, h)| {
                            let a = i as f64 * std::f64::consts::TAU / hazards.len() as f64;
                            let closing = (vel[0] * a.cos() + vel[1] * a.sin()).max(0.0);
                            h - (closing * self.params.lag_s) as f32
                        })
                        .collect();
                    avoid(v, &ahead, &self.avoidance)
                };
                self.limits.clamp(BodyVelocity::new(v[0], v[1], yaw_rate))
            }
            None => BodyVelocity::default(),
        };
        self.goal = Some(goal);
        toward(setpoint, &goal)
    }

    fn reset(&mut self) {
        self.goal = None;
    }

    fn goal(&self) -> Option<BodyVelocity> {
        self.goal
    }
}

#[cfg(test)]
mod tests {
    use super::{
        CoverParams, DETOUR_CLEAR_M, LINE_CLEAR_M, detour, lane_positions, obstacle_clearance,
        segment_clear,
    };

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn lanes_see_whole_columns_and_mirror() {
        // 10 m, r = 0.5: 0.5, 1.5, ..., 9.5, the outer two held 0.6 m off the walls.
        let l = lane_positions(0.0, 10.0, 0.5, 0.6);
        let mut want: Vec<f64> = (0..10).map(|k| 0.5 + k as f64).collect();
        want[0] = 0.6;
        want[9] = 9.4;
        assert!(close(&l, &want), "{l:?}");
        // 7.5 m: from each wall 0.5, 1.5, 2.5, 3.5; the middle pair is 0.5 m apart.
        let l = lane_positions(0.0, 7.5, 0.5, 0.6);
        assert!(
            close(&l, &[0.6, 1.5, 2.5, 3.5, 4.0, 5.0, 6.0, 6.9]),
            "{l:?}"
        );
        // Mirrored room, mirrored lanes; no gap wider than 2 r, for every width on the grid.
        for half in 4..=20 {
            for r in [0.5, 1.0] {
                let w = 0.5 * half as f64;
                let l = lane_positions(2.0, 2.0 + w, r, 0.6);
                let m: Vec<f64> = l.iter().rev().map(|n| 4.0 + w - n).collect();
                assert!(close(&l, &m), "{w} {r}: {l:?}");
                assert!(
                    l.windows(2).all(|p| p[1] - p[0] <= 2.0 * r + 1e-9),
                    "{w} {r}: {l:?}"
                );
                assert!(l[0] - 2.0 <= r + 0.1 + 1e-9, "{w} {r}: {l:?}");
            }
        }
    }

    #[test]
    fn a_detour_goes_around_the_box_in_sight() {
        let room = ([0.0, 0.0], [10.0, 10.0]);
        let boxed = vec![vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]];
        assert_eq!(obstacle_clearance(&boxed, [5.0, 5.0]), 0.0);
        assert!((obstacle_clearance(&boxed, [5.0, 2.5]) - 1.5).abs() < 1e-12);
        assert!((obstacle_clearance(&boxed, [7.0, 7.0]) - 2f64.sqrt()).abs() < 1e-12);
        let (from, goal) = ([5.0, 2.5], [5.0, 7.5]);
        assert!(!segment_clear(&boxed, from, goal, LINE_CLEAR_M));
        assert!(segment_clear(&[], from, goal, LINE_CLEAR_M));
        let clear = (LINE_CLEAR_M, DETOUR_CLEAR_M);
        let w = detour(room, &boxed, from, goal, clear).expect("a way round");
        // In sight, off the straight line, toward the goal's side of the box.
        assert!(segment_clear(&boxed, from, w, LINE_CLEAR_M), "{w:?}");
        assert!((w[0] - 5.0).abs() > 1.0, "{w:?}");
        assert!(w[1] > from[1], "{w:?}");
        // With the way in sight, the waypoint is the goal's own grid point.
        let w = detour(room, &boxed, [8.125, 2.5], [8.125, 7.625], clear).unwrap();
        assert!(
            (w[0] - 8.125).abs() < 1e-9 && (w[1] - 7.625).abs() < 1e-9,
            "{w:?}"
        );
    }

    #[test]
    fn options_set_their_field_and_refuse_the_rest_by_name() {
        let mut p = CoverParams::for_view_radius(0.5);
        for (name, v) in CoverParams::OPTIONS
            .iter()
            .zip(["0.55", "0.5", "0.45", "0.7", "0.6"])
        {
            p.set_option(name, v).unwrap();
        }
        assert_eq!(
            (
                p.wall_m,
                p.end_wall_m,
                p.d_safe_m,
                p.brake_mps2,
                p.aim_clear_m
            ),
            (0.55, 0.5, 0.45, 0.7, 0.6)
        );
        let e = p.set_option("--walls", "0.5").unwrap_err();
        assert!(e.contains("--walls") && e.contains("--end-wall"), "{e}");
        for bad in ["x", "-0.1", "0", "inf", "NaN"] {
            let e = p.set_option("--wall", bad).unwrap_err();
            assert!(e.contains("--wall") && e.contains(bad), "{e}");
        }
        assert_eq!(p.wall_m, 0.55, "a refused value changes nothing");
    }
}
