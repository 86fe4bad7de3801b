//! One mission, run in process and in lockstep.

use std::io::Write;
use std::time::Instant;

use scoutflow_global_planner::{GlobalPlanner, GlobalPlannerError, GlobalPlannerKind};
use scoutflow_local_planner::{LocalInput, LocalPlanner, LocalPlannerError};
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::Map;
use scoutflow_map_manager::{LocalObservation, MapManager, MapManagerConfig};
use scoutflow_msg::{BodyVelocity, GlobalObservation, Pose2};
use scoutflow_simulator::{SimConfig, Simulator};
use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use scoutflow_world::{Exploration, World, WorldConfig};
use serde::Serialize;

use crate::parts::{MapSide, MapSideError, MissionSetup, Recorder};
use crate::stuck::{RoomLeft, describe_left};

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
    /// The global planner's name in the trace and summary when it is not `global_planner` (a
    /// learned policy flying in a launched graph); `None`: the name of `global_planner`.
    pub global_planner_name: Option<String>,
}

impl MissionConfig {
    /// The map manager's configuration for this mission: `map_manager` with the belief rule of
    /// this mission's pose noise ([`scoutflow_map_manager::BeliefConfig`]), unless
    /// `map_manager.belief` already names a pose sigma.
    pub fn map_manager_config(&self) -> MapManagerConfig {
        if self.map_manager.belief.pose_sigma_m > 0.0 || self.map_manager.belief.optimistic {
            self.map_manager
        } else {
            self.map_manager
                .for_pose_noise(self.noise.sigma_xy_m, self.noise.sigma_yaw_rad)
        }
    }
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
            global_planner_name: None,
        }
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
    /// When the vehicle declared the room searched (its belief reached the threshold),
    /// simulated seconds.
    pub searched_at_s: Option<f64>,
    /// The room's true area at that declaration, percent.
    pub true_area_at_declared_pct: Option<f64>,
    /// Whether the room counts as searched: declared, with its true area at the declaration at
    /// or above the threshold (SPEC.md: true coverage decides).
    pub searched: bool,
    /// When the true area first reached 90 %, simulated seconds.
    pub time_to_90_s: Option<f64>,
}

/// How a mission ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The goal was met by the truth.
    Completed,
    /// The vehicle declared every room searched, but at least one room's true area was below
    /// the threshold when it was declared: the belief ran ahead of the truth.
    DeclaredShort,
    /// A collision ended it.
    Collided,
    /// The time limit ended it.
    TimeLimit,
    /// Partial: nothing the vehicle could still do was left while rooms were unsearched; each
    /// of them is in the summary's `left`, with why (module [`crate::stuck`]).
    Partial,
    /// A policy's inference failed on some steps (the planner held its setpoint there): the
    /// mission counts as failed whatever else happened.
    InferenceErrors,
    /// It is still running (a summary taken before the end).
    Running,
}

impl Outcome {
    /// The outcome's name as the summary prints it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::DeclaredShort => "declared-short",
            Outcome::Collided => "collided",
            Outcome::TimeLimit => "time-limit",
            Outcome::Partial => "partial",
            Outcome::InferenceErrors => "inference-errors",
            Outcome::Running => "running",
        }
    }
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
    /// The whole stack as flown: every local policy by room kind, the transit policy, the
    /// guard, and the global planner (`LocalPlanner::stack_name` plus `global=...`).
    pub stack: String,
    /// Local-planner steps on which a policy could not act (inference errors); a mission with
    /// any counts as failed.
    pub inference_errors: u64,
    /// Whether the mission met its goal by the truth: every room declared searched with its
    /// true area at or above the threshold at the declaration (a transit: the target reached).
    pub completed: bool,
    /// How the mission ended, and why.
    pub outcome: Outcome,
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
    /// The rooms given up, when and why (module [`crate::stuck`]); empty when none was.
    pub left: Vec<RoomLeft>,
    /// True area of the whole map, percent, once per simulated second: `[t_s, pct]`.
    #[serde(skip)]
    pub area_timeline: Vec<[f64; 2]>,
    /// True positions, once per tick.
    #[serde(skip)]
    pub path: Vec<[f64; 2]>,
}

impl MissionSummary {
    /// One line for a person: map, pose, completed or not, times, bound, true area per room,
    /// collisions (what `scoutflow run` and the launched simulator print).
    pub fn line(&self) -> String {
        let s = self;
        let rooms: Vec<String> = s
            .rooms
            .iter()
            .map(|r| format!("{} {:.1}%", r.id, r.area_pct))
            .collect();
        let short: Vec<String> = s
            .rooms
            .iter()
            .filter(|r| r.searched_at_s.is_some() && !r.searched)
            .map(|r| {
                format!(
                    "{} declared at {:.1}% true",
                    r.id,
                    r.true_area_at_declared_pct.unwrap_or(0.0)
                )
            })
            .collect();
        let verdict = match s.outcome {
            Outcome::Completed => "completed".to_string(),
            Outcome::DeclaredShort => {
                format!("NOT completed (declared short: {})", short.join(", "))
            }
            Outcome::Partial => format!("PARTIAL, left {}", describe_left(&s.left)),
            other if !s.left.is_empty() => format!(
                "NOT completed ({}; left {})",
                other.as_str(),
                describe_left(&s.left)
            ),
            other => format!("NOT completed ({})", other.as_str()),
        };
        format!(
            "{} {}: {} in {:.1} s sim ({:.3} s wall, {:.0}x real time; bound {:.1} s), true area {}, {} collision{}",
            s.map,
            if s.noisy { "noisy" } else { "clean" },
            verdict,
            s.sim_time_s,
            s.wall_time_s,
            s.realtime_factor,
            s.bound_s,
            rooms.join(", "),
            s.collisions,
            if s.collisions == 1 { "" } else { "s" },
        )
    }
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

/// Runs one mission with the scripted local planner; writes the trace to `trace` if given.
pub fn run_mission(
    cfg: &MissionConfig,
    trace: Option<&mut dyn Write>,
) -> Result<MissionSummary, RunnerError> {
    run_mission_with(cfg, LocalPlanner::scripted(cfg.limits), "scripted", trace)
}

/// Runs one mission to completion, collision or the time limit with the given local planner
/// (named `planner_name` in the summary and trace); writes the trace to `trace` if given.
pub fn run_mission_with(
    cfg: &MissionConfig,
    lp: LocalPlanner,
    planner_name: &str,
    trace: Option<&mut dyn Write>,
) -> Result<MissionSummary, RunnerError> {
    run_mission_watched(cfg, lp, planner_name, trace, &mut |_| {})
}

/// What [`run_mission_watched`] shows its watcher before each local planner step.
#[derive(Debug, Clone, Copy)]
pub struct Watched<'a> {
    /// The pose estimate of this tick (what the observation was made from).
    pub estimate: &'a Pose2,
    /// The vehicle's true pose.
    pub truth: Pose2,
    /// The map manager: its belief, its task in hand, its world.
    pub map: &'a MapManager,
    /// What the vehicle has truly seen (true coverage).
    pub truth_explored: &'a Exploration,
}

/// [`run_mission_with`] that shows `watch` the pose (estimated and true), the map manager and
/// the true coverage on every local planner tick, before the planner steps: how a *privileged*
/// expert, one that reads the explored map and the pose rather than the observation vector
/// ([`crate::cover`]), learns what it needs. Nothing the watcher does changes the mission.
pub fn run_mission_watched(
    cfg: &MissionConfig,
    lp: LocalPlanner,
    planner_name: &str,
    trace: Option<&mut dyn Write>,
    watch: &mut dyn FnMut(&Watched<'_>),
) -> Result<MissionSummary, RunnerError> {
    run_mission_tapped(cfg, lp, planner_name, trace, watch, &mut NoTap)
}

/// What passes along each edge between the operators of one in-process mission, tick `k` at
/// simulated time `t` (a recording: `scoutflow run --record`). Every method does nothing unless
/// overridden; an error ends the mission with [`RunnerError::Trace`].
pub trait MissionTap {
    /// Simulator -> map manager: the pose estimate and measured velocity (and, for the
    /// record, the true pose, which no operator sees).
    fn pose(
        &mut self,
        _k: u64,
        _t: f64,
        _estimate: &Pose2,
        _vel: &BodyVelocity,
        _truth: &Pose2,
    ) -> std::io::Result<()> {
        Ok(())
    }
    /// Map manager -> global planner and back: the question and the answer (`None`: finish).
    fn plan(
        &mut self,
        _k: u64,
        _t: f64,
        _obs: &GlobalObservation,
        _decision: Option<usize>,
    ) -> std::io::Result<()> {
        Ok(())
    }
    /// Map manager -> local planner: the observation of this tick.
    fn observation(&mut self, _k: u64, _t: f64, _local: &LocalObservation) -> std::io::Result<()> {
        Ok(())
    }
    /// Local planner -> low-level control: a new setpoint (every second tick).
    fn setpoint(&mut self, _k: u64, _t: f64, _sp: &BodyVelocity) -> std::io::Result<()> {
        Ok(())
    }
    /// Low-level control -> simulator: the command the vehicle flies this tick, with the
    /// map manager's room and mode.
    fn command(
        &mut self,
        _k: u64,
        _t: f64,
        _cmd: &BodyVelocity,
        _room: usize,
        _mode: u8,
    ) -> std::io::Result<()> {
        Ok(())
    }
    /// Once a simulated second: the map manager's belief and the true coverage.
    fn progress(
        &mut self,
        _k: u64,
        _t: f64,
        _world: &World,
        _belief: &Exploration,
        _truth: &Exploration,
    ) -> std::io::Result<()> {
        Ok(())
    }
}

/// A tap that records nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTap;

impl MissionTap for NoTap {}

/// [`run_mission_watched`] that also shows `tap` every edge's message ([`MissionTap`]).
/// Nothing the tap does changes the mission.
pub fn run_mission_tapped(
    cfg: &MissionConfig,
    mut lp: LocalPlanner,
    planner_name: &str,
    trace: Option<&mut dyn Write>,
    watch: &mut dyn FnMut(&Watched<'_>),
    tap: &mut dyn MissionTap,
) -> Result<MissionSummary, RunnerError> {
    let wall = Instant::now();
    let setup = MissionSetup::new(cfg)?;
    let sim_cfg = SimConfig {
        model: cfg.model,
        dt_s: cfg.dt_s,
        noise: cfg.noise,
    };
    let mut sim = Simulator::new(setup.world.clone(), sim_cfg, &[setup.start_pose], cfg.seed);
    let mut map = MapSide::new(
        setup.world.clone(),
        cfg.map_manager_config(),
        setup.start_room,
        cfg.goal,
    );
    let gp = GlobalPlanner::new(cfg.global_planner, setup.dist_m.clone())?;
    let mut llc = LowLevelControl::new(LowLevelConfig {
        limits: cfg.limits,
        ..LowLevelConfig::default()
    });
    let mut rec = Recorder::new(cfg, &setup, planner_name, trace)?;
    loop {
        if !rec.begin_tick(&sim) {
            break;
        }
        let Some(m) = sim.measure(0) else { break };
        let t = sim.time_s();
        let k = rec.tick();
        if let Some(v) = sim.vehicles().first() {
            tap.pose(k, t, &m.pose_estimate, &m.vel, &v.state().pose)?;
        }
        let mut tapped: std::io::Result<()> = Ok(());
        let tick = map
            .on_pose(&m.pose_estimate, &m.vel, &mut |obs| {
                let d = gp.decide(obs);
                if let Ok(d) = &d
                    && tapped.is_ok()
                {
                    tapped = tap.plan(k, t, obs, *d);
                }
                d
            })
            .map_err(|e| match e {
                MapSideError::Planner(e) => RunnerError::Global(e),
                MapSideError::Transit(e) => RunnerError::Transit(e),
            })?;
        tapped?;
        tap.observation(k, t, &tick.local)?;
        if rec.map_events(t, tick.completed, tick.action, map.left())? {
            break;
        }
        if rec.tick().is_multiple_of(2) {
            if let Some(v) = sim.vehicles().first() {
                watch(&Watched {
                    estimate: &m.pose_estimate,
                    truth: v.state().pose,
                    map: map.map_manager(),
                    truth_explored: sim.truth(),
                });
            }
            let sp = lp.step(&local_input(&tick.local))?;
            tap.setpoint(k, t, &sp)?;
            llc.on_setpoint(t, sp);
        }
        let cmd = llc.command(t);
        tap.command(k, t, &cmd.setpoint, tick.room, tick.mode)?;
        if k.is_multiple_of((1.0 / cfg.dt_s).round().max(1.0) as u64) {
            tap.progress(k, t, &setup.world, map.map_manager().belief(), sim.truth())?;
        }
        rec.sample(&sim, &m.pose_estimate, &cmd.setpoint, tick.room, tick.mode)?;
        let collided = sim.step(&[cmd.setpoint]);
        if rec.after_step(&sim, &collided)? {
            break;
        }
    }
    let belief: Vec<usize> = (0..cfg.map.rooms.len())
        .map(|r| map.map_manager().belief().explored_count(r))
        .collect();
    rec.set_stack(&lp.stack_name(), lp.inference_errors());
    let mut summary = rec.finish(&sim, &belief)?;
    summary.wall_time_s = wall.elapsed().as_secs_f64();
    summary.realtime_factor = summary.sim_time_s / summary.wall_time_s.max(1e-9);
    Ok(summary)
}

/// The local planner's view of a map manager's observation.
pub fn local_input(local: &LocalObservation) -> LocalInput<'_> {
    match local {
        LocalObservation::Search { kind, obs } => LocalInput::Search { kind: *kind, obs },
        LocalObservation::Transit { obs } => LocalInput::Transit { obs },
        LocalObservation::Hover => LocalInput::Hover,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parts::{mission_bound, room_distances};
    use scoutflow_world::World;

    fn load(name: &str) -> Map {
        let path = format!("{}/../../maps/{name}.yaml", env!("CARGO_MANIFEST_DIR"));
        scoutflow_map::load_map(std::path::Path::new(&path)).unwrap()
    }

    #[test]
    fn bound_of_one_empty_room_is_the_sweep_bound() {
        let world = World::new(load("case1-empty"), WorldConfig::default());
        let b = mission_bound(&world, 0.5, ModelKind::Basic, &Limits::default(), 1);
        // Half of the 400 cells (100 m2) at r = 1 m: swath 2 rho, rho = 1 + 0.25 sqrt 2,
        // less one end cap, at v_diag = 0.7071 m/s (the basic model does not overshoot).
        let rho = 1.0 + 0.25 * std::f64::consts::SQRT_2;
        let len = 50.0 / (2.0 * rho) - std::f64::consts::PI * rho / 2.0;
        assert!(
            (b.bound_s - len / (0.5 * std::f64::consts::SQRT_2)).abs() < 1e-9,
            "{b:?}"
        );
        assert_eq!(b.transit_s, 0.0);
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
