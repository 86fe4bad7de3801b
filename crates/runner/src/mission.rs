//! One mission, run in process and in lockstep.

use std::io::Write;
use std::sync::Arc;
use std::time::Instant;

use scoutflow_global_planner::{GlobalPlanner, GlobalPlannerError, GlobalPlannerKind, best_order};
use scoutflow_local_planner::{LocalInput, LocalPlanner, LocalPlannerError};
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::{CELL_SIZE_M, Map, Vec2};
use scoutflow_map_manager::{Completed, LocalObservation, MapManager, MapManagerConfig, Task};
use scoutflow_msg::Pose2;
use scoutflow_simulator::{SimConfig, Simulator};
use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use scoutflow_world::{World, WorldConfig, bounds};
use serde::Serialize;

use crate::trace::{TraceHeader, TraceRecord, TraceSample};

/// Everything that defines one mission. Same config and seed, same mission.
#[derive(Debug, Clone)]
pub struct MissionConfig {
    /// The validated map.
    pub map: Map,
    /// Index into the map's start poses.
    pub start: usize,
    /// Vehicle model.
    pub model: ModelKind,
    /// Pose noise of the pose estimates; [`PoseNoise::none`] for clean-pose runs.
    pub noise: PoseNoise,
    /// Seed of every random draw.
    pub seed: u64,
    /// World model settings (view radius, body radius, ray ranges).
    pub world: WorldConfig,
    /// Velocity limits.
    pub limits: Limits,
    /// Map manager settings (search threshold).
    pub map_manager: MapManagerConfig,
    /// Global planner.
    pub global_planner: GlobalPlannerKind,
    /// Mission time limit, simulated seconds.
    pub time_limit_s: f64,
    /// Clock tick, seconds (the map manager's 20 Hz); the local planner runs every second tick.
    pub dt_s: f64,
    /// What the mission is for.
    pub goal: Goal,
    /// Start here instead of at start pose `start` of the map (evaluation trials draw their
    /// start poses from their seeds).
    pub start_pose: Option<Pose2>,
}

/// What a mission is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Goal {
    /// Search every room to the threshold (the paper's Case 3).
    SearchAll,
    /// Fly to this room and stop there (the paper's Case 2).
    TransitTo(usize),
}

impl MissionConfig {
    /// The SPEC.md defaults for `map`: iris model, clean pose, seed 0, first start pose,
    /// threshold 0.5, exact global planner, 1800 s limit.
    pub fn new(map: Map) -> Self {
        Self {
            map,
            start: 0,
            model: ModelKind::Iris,
            noise: PoseNoise::none(),
            seed: 0,
            world: WorldConfig::default(),
            limits: Limits::default(),
            map_manager: MapManagerConfig::default(),
            global_planner: GlobalPlannerKind::Exact,
            time_limit_s: 1800.0,
            dt_s: 0.05,
            goal: Goal::SearchAll,
            start_pose: None,
        }
    }

    fn noisy(&self) -> bool {
        self.noise.sigma_xy_m > 0.0 || self.noise.sigma_yaw_rad > 0.0
    }
}

/// Per-room result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoomSummary {
    /// Room id from the map.
    pub id: String,
    /// Room index.
    pub index: usize,
    /// Room kind.
    pub kind: String,
    /// True area searched, percent of explorable cells (from the true trajectory).
    pub area_pct: f64,
    /// Area the vehicle believed searched, percent.
    pub belief_area_pct: f64,
    /// When the room reached the threshold, simulated seconds.
    pub searched_at_s: Option<f64>,
    /// When the true area first reached 90 %, simulated seconds.
    pub time_to_90_s: Option<f64>,
}

/// The result of one mission.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionSummary {
    /// Map name.
    pub map: String,
    /// Vehicle model.
    pub model: String,
    /// Whether pose noise was on.
    pub noisy: bool,
    /// Seed.
    pub seed: u64,
    /// Local planner.
    pub planner: String,
    /// Global planner.
    pub global_planner: String,
    /// Whether every room reached the threshold.
    pub completed: bool,
    /// Simulated time at the end, seconds.
    pub sim_time_s: f64,
    /// Wall-clock time the run took, seconds.
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// Collisions (a collision ends the mission, so 0 or 1).
    pub collisions: u32,
    /// Kinematic lower bound of the mission (SPEC.md), seconds.
    pub bound_s: f64,
    /// Per-room results.
    pub rooms: Vec<RoomSummary>,
    /// True area of the whole map, percent, once per simulated second: `[t_s, pct]`.
    #[serde(skip)]
    pub area_timeline: Vec<[f64; 2]>,
    /// True positions, once per tick.
    #[serde(skip)]
    pub path: Vec<[f64; 2]>,
}

/// Why a mission could not run.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// The start index names no start pose of the map.
    #[error("map {map:?} has {count} start poses; start {index} does not exist")]
    NoSuchStart {
        /// Map name.
        map: String,
        /// Start poses in the map.
        count: usize,
        /// Index asked for.
        index: usize,
    },
    /// The start pose is in no room.
    #[error("start pose ({0:.2}, {1:.2}) is in no room")]
    StartOutside(f64, f64),
    /// The global planner refused.
    #[error("global planner: {0}")]
    Global(#[from] GlobalPlannerError),
    /// The local planner refused.
    #[error("local planner: {0}")]
    Local(#[from] LocalPlannerError),
    /// No transit path could be laid, again and again.
    #[error("map manager: {0}")]
    Transit(String),
    /// Writing the trace failed.
    #[error("writing the trace: {0}")]
    Trace(#[from] std::io::Error),
}

/// A point of each room to measure transit distances from: the free cell centre nearest the
/// room's centre (free: clearance of body radius plus transit margin).
fn anchors(world: &World) -> Vec<Vec2> {
    let cfg = world.config();
    let need = cfg.body_radius_m + cfg.transit_margin_m;
    (0..world.map().rooms.len())
        .map(|r| {
            let c = world.map().rooms[r].center();
            let d = |p: Vec2| (p[0] - c[0]).hypot(p[1] - c[1]);
            world
                .cells(r)
                .iter()
                .filter(|cell| cell.explorable && world.clearance_m(cell.center) >= need)
                .map(|cell| cell.center)
                .min_by(|a, b| d(*a).total_cmp(&d(*b)))
                .unwrap_or(c)
        })
        .collect()
}

/// Transit path lengths between rooms, metres: `d[i][j]` is the length of the L1 path the map
/// manager would lay from room i's anchor to room j (`INFINITY` where none exists).
pub fn room_distances(world: &World) -> Vec<Vec<f64>> {
    let a = anchors(world);
    let n = a.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| match (i == j, world.transit_path(a[i], j)) {
                    (true, _) => 0.0,
                    (false, Ok(path)) => path.len().saturating_sub(1) as f64 * CELL_SIZE_M,
                    (false, Err(_)) => f64::INFINITY,
                })
                .collect()
        })
        .collect()
}

/// The kinematic lower bound of SPEC.md: sweeping `threshold` of each room's explorable area,
/// plus the transit paths of the best room order from `start_room`, at v_diag.
pub fn mission_bound_s(
    world: &World,
    dist_m: &[Vec<f64>],
    start_room: usize,
    threshold: f64,
    limits: &Limits,
) -> f64 {
    let r = world.config().view_radius_m;
    let v = limits.max_vel_xy_mps;
    let cell_area = CELL_SIZE_M * CELL_SIZE_M;
    let sweep: f64 = (0..world.map().rooms.len())
        .map(|room| {
            bounds::sweep_bound_s(
                threshold * world.explorable_count(room) as f64 * cell_area,
                r,
                v,
            )
        })
        .sum();
    let others: Vec<usize> = (0..dist_m.len()).filter(|&x| x != start_room).collect();
    let transit = best_order(dist_m, start_room, &others).map_or(f64::INFINITY, |(len, _)| len);
    sweep + transit / bounds::v_diag_mps(v)
}

struct TraceWriter<'a> {
    out: Option<&'a mut dyn Write>,
}

impl TraceWriter<'_> {
    fn write(&mut self, rec: &TraceRecord) -> std::io::Result<()> {
        if let Some(w) = self.out.as_mut() {
            serde_json::to_writer(&mut **w, rec)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    fn event(&mut self, t: f64, what: &str, room: Option<usize>) -> std::io::Result<()> {
        self.write(&TraceRecord::Event {
            t,
            what: what.to_string(),
            room,
        })
    }
}

fn pose_array(p: &Pose2) -> [f64; 3] {
    [p.x_m, p.y_m, p.yaw_rad]
}

/// Runs one mission with the scripted local planner; writes the trace to `trace` if given.
pub fn run_mission(
    cfg: &MissionConfig,
    trace: Option<&mut dyn Write>,
) -> Result<MissionSummary, RunnerError> {
    run_mission_with(cfg, LocalPlanner::scripted(cfg.limits), "scripted", trace)
}

/// Where the mission starts: the pose, and the room it lies in.
fn start_of(cfg: &MissionConfig) -> Result<(Pose2, usize), RunnerError> {
    let map = &cfg.map;
    let pose = match cfg.start_pose {
        Some(p) => p,
        None => {
            let s = *map
                .starts
                .get(cfg.start)
                .ok_or_else(|| RunnerError::NoSuchStart {
                    map: map.name.clone(),
                    count: map.starts.len(),
                    index: cfg.start,
                })?;
            Pose2::new(s.position[0], s.position[1], s.yaw_rad)
        }
    };
    let room = map
        .room_at(pose.position())
        .ok_or(RunnerError::StartOutside(pose.x_m, pose.y_m))?;
    Ok((pose, room))
}

/// Runs one mission to completion, collision or the time limit with the given local planner
/// (named `planner_name` in the summary and trace); writes the trace to `trace` if given.
pub fn run_mission_with(
    cfg: &MissionConfig,
    mut lp: LocalPlanner,
    planner_name: &str,
    trace: Option<&mut dyn Write>,
) -> Result<MissionSummary, RunnerError> {
    let wall = Instant::now();
    let map = &cfg.map;
    let (start_pose, start_room) = start_of(cfg)?;
    let world = Arc::new(World::new(map.clone(), cfg.world));
    let dist = room_distances(&world);
    let bound_s = match cfg.goal {
        Goal::SearchAll => mission_bound_s(
            &world,
            &dist,
            start_room,
            cfg.map_manager.search_threshold,
            &cfg.limits,
        ),
        Goal::TransitTo(room) => {
            let len = world
                .transit_path(start_pose.position(), room)
                .map_or(f64::INFINITY, |p| {
                    p.len().saturating_sub(1) as f64 * CELL_SIZE_M
                });
            len / bounds::v_diag_mps(cfg.limits.max_vel_xy_mps)
        }
    };

    let sim_cfg = SimConfig {
        model: cfg.model,
        dt_s: cfg.dt_s,
        noise: cfg.noise,
    };
    let mut sim = Simulator::new(world.clone(), sim_cfg, &[start_pose], cfg.seed);
    let mut mm = MapManager::new(world.clone(), cfg.map_manager, start_room);
    let gp = GlobalPlanner::new(cfg.global_planner, dist)?;
    let mut llc = LowLevelControl::new(LowLevelConfig {
        limits: cfg.limits,
        ..LowLevelConfig::default()
    });
    let global_name = match cfg.goal {
        Goal::SearchAll => format!("{:?}", cfg.global_planner).to_lowercase(),
        Goal::TransitTo(_) => "none".to_string(),
    };

    let mut tw = TraceWriter { out: trace };
    tw.write(&TraceRecord::Header(TraceHeader {
        version: 1,
        map: map.name.clone(),
        model: cfg.model.to_string(),
        noisy: cfg.noisy(),
        seed: cfg.seed,
        planner: planner_name.to_string(),
        global_planner: global_name.clone(),
        dt_s: cfg.dt_s,
        view_radius_m: cfg.world.view_radius_m,
        body_radius_m: cfg.world.body_radius_m,
        search_threshold: cfg.map_manager.search_threshold,
    }))?;

    let n_rooms = map.rooms.len();
    let explorable: Vec<usize> = (0..n_rooms).map(|r| world.explorable_count(r)).collect();
    let total_explorable = explorable.iter().sum::<usize>().max(1) as f64;
    let mut searched_at: Vec<Option<f64>> = vec![None; n_rooms];
    let mut time_to_90: Vec<Option<f64>> = vec![None; n_rooms];
    let mut area_timeline = Vec::new();
    let mut path = Vec::new();
    let ticks_per_s = (1.0 / cfg.dt_s).round().max(1.0) as u64;
    let max_ticks = (cfg.time_limit_s / cfg.dt_s).round() as u64;
    let (mut need_action, mut completed, mut collisions, mut transit_failures) =
        (true, false, 0u32, 0u32);
    let mut tick = 0u64;
    loop {
        let t = sim.time_s();
        let truth = sim.truth();
        for (r, reached) in time_to_90.iter_mut().enumerate() {
            if reached.is_none() && truth.area_fraction(r) >= 0.9 {
                *reached = Some(t);
            }
        }
        if tick.is_multiple_of(ticks_per_s) {
            let explored: usize = (0..n_rooms).map(|r| truth.explored_count(r)).sum();
            area_timeline.push([t, 100.0 * explored as f64 / total_explorable]);
        }
        path.push(sim.vehicles()[0].state().pose.position());
        if tick >= max_ticks {
            break;
        }
        let Some(m) = sim.measure(0) else { break };
        let out = mm.on_pose(&m.pose_estimate, &m.vel, &[]);
        match out.completed {
            Some(Completed::Searched(r)) => {
                searched_at[r] = Some(t);
                tw.event(t, "searched", Some(r))?;
                need_action = true;
            }
            Some(Completed::Arrived(r)) => {
                tw.event(t, "arrived", Some(r))?;
                need_action = true;
                if cfg.goal == Goal::TransitTo(r) {
                    completed = true;
                    tw.event(t, "done", None)?;
                    break;
                }
            }
            None => {}
        }
        if need_action {
            let decision = match cfg.goal {
                Goal::SearchAll => gp.decide(&mm.global_observation())?,
                Goal::TransitTo(r) => Some(r),
            };
            match decision {
                None => {
                    completed = mm.global_observation().searched.iter().all(|&s| s);
                    tw.event(t, if completed { "done" } else { "stuck" }, None)?;
                    break;
                }
                Some(r) => match mm.on_global_action(r, &m.pose_estimate) {
                    Ok(()) => {
                        let what = if r == mm.global_observation().location {
                            "search"
                        } else {
                            "move"
                        };
                        tw.event(t, what, Some(r))?;
                        need_action = false;
                    }
                    Err(e) => {
                        transit_failures += 1;
                        if transit_failures > 200 {
                            return Err(RunnerError::Transit(e.to_string()));
                        }
                    }
                },
            }
        }
        if tick.is_multiple_of(2) {
            let input = match &out.local {
                LocalObservation::Search { kind, obs } => LocalInput::Search { kind: *kind, obs },
                LocalObservation::Transit { obs } => LocalInput::Transit { obs },
                LocalObservation::Hover => LocalInput::Hover,
            };
            let sp = lp.step(&input)?;
            llc.on_setpoint(t, sp);
        }
        let cmd = llc.command(t);
        let (room, mode) = match mm.task() {
            Task::Idle => (mm.global_observation().location, 0),
            Task::Search { room } => (*room, 1),
            Task::Transit { cells } => (cells.target_room(), 2),
        };
        let truth = sim.vehicles()[0].state();
        tw.write(&TraceRecord::Sample(TraceSample {
            t,
            pose: pose_array(&truth.pose),
            est: pose_array(&m.pose_estimate),
            vel: truth.vel.to_array(),
            sp: cmd.setpoint.to_array(),
            room,
            mode,
        }))?;
        let collided = sim.step(&[cmd.setpoint]);
        tick += 1;
        if !collided.is_empty() {
            collisions += collided.len() as u32;
            let at = sim.vehicles()[0].state().pose.position();
            tw.event(sim.time_s(), "collision", map.room_at(at))?;
            path.push(at);
            break;
        }
    }

    let rooms = (0..n_rooms)
        .map(|r| RoomSummary {
            id: map.rooms[r].id.clone(),
            index: r,
            kind: map.rooms[r].kind.as_str().to_string(),
            area_pct: 100.0 * sim.truth().area_fraction(r),
            belief_area_pct: 100.0 * mm.belief().area_fraction(r),
            searched_at_s: searched_at[r],
            time_to_90_s: time_to_90[r],
        })
        .collect();
    let mut summary = MissionSummary {
        map: map.name.clone(),
        model: cfg.model.to_string(),
        noisy: cfg.noisy(),
        seed: cfg.seed,
        planner: planner_name.to_string(),
        global_planner: global_name,
        completed,
        sim_time_s: sim.time_s(),
        wall_time_s: 0.0,
        realtime_factor: 0.0,
        collisions,
        bound_s,
        rooms,
        area_timeline,
        path,
    };
    // The trace holds no wall-clock figure, so that it is the same on every run.
    let mut value = serde_json::to_value(&summary).map_err(std::io::Error::other)?;
    if let Some(obj) = value.as_object_mut() {
        obj.remove("wall_time_s");
        obj.remove("realtime_factor");
    }
    tw.write(&TraceRecord::Summary(value))?;
    summary.wall_time_s = wall.elapsed().as_secs_f64();
    summary.realtime_factor = summary.sim_time_s / summary.wall_time_s.max(1e-9);
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(name: &str) -> Map {
        let path = format!("{}/../../maps/{name}.yaml", env!("CARGO_MANIFEST_DIR"));
        scoutflow_map::load_map(std::path::Path::new(&path)).unwrap()
    }

    #[test]
    fn bound_of_one_empty_room_is_the_sweep_bound() {
        let world = World::new(load("case1-empty"), WorldConfig::default());
        let d = room_distances(&world);
        let b = mission_bound_s(&world, &d, 0, 0.5, &Limits::default());
        // Half of 100 m2 at r = 1 m and v_diag = 0.7071 m/s: 50 / 1.4142 = 35.36 s.
        assert!(
            (b - 50.0 / (2.0 * 0.5 * std::f64::consts::SQRT_2)).abs() < 1e-9,
            "{b}"
        );
    }

    #[test]
    fn room_distances_follow_the_ring_of_case3a() {
        let world = World::new(load("case3-four-rooms"), WorldConfig::default());
        let d = room_distances(&world);
        // r0 adjoins r1 and r2; r3 is across the ring, through one of them.
        assert!(d[0][1].is_finite() && d[0][2].is_finite());
        assert!(d[0][3] > d[0][1] && d[0][3] > d[0][2], "{d:?}");
        for i in 0..4 {
            assert_eq!(d[i][i], 0.0);
            for j in 0..4 {
                assert!((d[i][j] - d[j][i]).abs() <= 1.0, "{d:?}");
            }
        }
    }

    #[test]
    fn clean_runs_believe_the_truth_and_noisy_runs_are_reproducible() {
        let mut cfg = MissionConfig::new(load("case1-one-obstacle"));
        cfg.time_limit_s = 30.0;
        let s = run_mission(&cfg, None).unwrap();
        for r in &s.rooms {
            assert_eq!(r.area_pct, r.belief_area_pct);
        }
        cfg.noise = PoseNoise::default();
        cfg.seed = 5;
        let (a, b) = (
            run_mission(&cfg, None).unwrap(),
            run_mission(&cfg, None).unwrap(),
        );
        assert_eq!(a.rooms, b.rooms);
        assert_eq!(a.sim_time_s, b.sim_time_s);
        assert!(a.noisy);
    }

    #[test]
    fn a_start_that_does_not_exist_is_refused() {
        let mut cfg = MissionConfig::new(load("case1-empty"));
        cfg.start = 3;
        let err = run_mission(&cfg, None).unwrap_err();
        assert_eq!(
            err.to_string(),
            "map \"case1-empty\" has 1 start poses; start 3 does not exist"
        );
    }
}
