//! Case 1: the search policies in a 10 m x 10 m room, empty or with one central obstacle,
//! clean and noisy pose; each trial ends at 180 s, at a collision, or when every cell is explored.

use std::path::Path;

use scoutflow_map::{RoomKind, load_map};
use scoutflow_runner::{MissionConfig, mission_bound, run_mission_with};
use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use serde::Serialize;

use crate::common::{Contender, EvalError, Trial, draw_start, fmt_opt, mean};
use crate::stats::{MeanCi, RateCi};

/// The lane search (`scoutflow_local_planner::lanes`), its lanes spaced for `view_radius_m`, as a
/// contender in both case 1 rooms (named `lanes`): case 1's second classical baseline.
pub fn lanes_contender(limits: scoutflow_vehicle::Limits, view_radius_m: f64) -> Contender {
    Contender {
        name: "lanes".to_string(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle],
        make: Box::new(move || {
            Ok(scoutflow_local_planner::LocalPlanner::new(
                limits,
                Box::new(scoutflow_local_planner::lanes::LaneSearch::new(
                    limits,
                    view_radius_m,
                )),
                Box::new(scoutflow_local_planner::scripted::ScriptedTransit::new(
                    limits,
                )),
            ))
        }),
    }
}
use crate::paper::PaperReference;

/// How to run case 1.
#[derive(Debug, Clone)]
pub struct Case1Options {
    /// Trials per cell (SPEC.md: at least 20; the reports use 50).
    pub trials: usize,
    /// Seed of the first trial; trial i uses `seed + i` (default: the first seed of the
    /// evaluation block, SPEC.md "Seeds and held-out sets").
    pub seed: u64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Vehicle model (SPEC.md: iris).
    pub model: ModelKind,
    /// Trial limit, seconds (180).
    pub time_limit_s: f64,
    /// Folder holding `case1-empty.yaml` and `case1-one-obstacle.yaml`.
    pub maps_dir: std::path::PathBuf,
    /// Worker threads for the trials of a cell (the result does not depend on it).
    pub threads: usize,
}

impl Default for Case1Options {
    fn default() -> Self {
        Self {
            trials: 50,
            seed: scoutflow_runner::seeds::EVAL_SEED,
            view_radius_m: 1.0,
            model: ModelKind::Iris,
            time_limit_s: 180.0,
            maps_dir: "maps".into(),
            threads: crate::common::default_threads(),
        }
    }
}

/// One row of the case 1 table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case1Row {
    /// Contender.
    pub policy: String,
    /// `empty` or `one-obstacle`.
    pub environment: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// Trials run.
    pub trials: usize,
    /// Seeds used: first and last.
    pub seeds: [u64; 2],
    /// Mean trial time, seconds.
    pub mean_time_s: f64,
    /// Mean true area searched, percent.
    pub mean_area_pct: f64,
    /// Least true area of any trial, percent.
    pub min_area_pct: f64,
    /// Trials that collided.
    pub collisions: usize,
    /// Mean time to 90 % true area over the trials that reached it; null if none did.
    pub time_to_90_s: Option<f64>,
    /// Trials that reached 90 %.
    pub reached_90: usize,
    /// Kinematic lower bound of reaching 90 % of the room's true area (SPEC.md), seconds: what
    /// `time_to_90_s` is measured against.
    pub bound_90_s: f64,
    /// Mean time to 90 % over its bound (trials that reached it).
    pub ratio_90: Option<f64>,
    /// Kinematic lower bound of the whole room, seconds.
    pub bound_s: f64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Mean true area with its 95 % interval (a failed trial counts 0 %).
    pub area_ci: MeanCi,
    /// Mean trial time with its 95 % interval.
    pub time_ci: MeanCi,
    /// Time to 90 % with its 95 % interval (trials that reached it).
    pub time_to_90_ci: MeanCi,
    /// Collided trials with the 95 % interval of the rate.
    pub collision_rate: RateCi,
    /// Trials that failed for an inference error (counted as 0 % area).
    pub failed: usize,
    /// The whole stack as flown.
    pub stack: String,
}

/// The case 1 result: rows and every trial.
#[derive(Debug, Clone, Serialize)]
pub struct Case1Report {
    /// `case1`.
    pub case: &'static str,
    /// Vehicle model.
    pub model: String,
    /// Rows, one per contender x environment x pose.
    pub rows: Vec<Case1Row>,
    /// Every trial.
    #[serde(skip)]
    pub trials: Vec<Trial>,
}

const ENVIRONMENTS: [(RoomKind, &str); 2] = [
    (RoomKind::Empty, "case1-empty.yaml"),
    (RoomKind::OneObstacle, "case1-one-obstacle.yaml"),
];

/// The mission of one case 1 trial: `map` from the start pose drawn from `seed` (1 m clear,
/// any heading), clean or noisy pose, the options' model, view radius and time limit, running
/// until every cell is seen.
pub fn trial_config(
    map: &scoutflow_map::Map,
    seed: u64,
    noisy: bool,
    opts: &Case1Options,
) -> Result<MissionConfig, EvalError> {
    let start = draw_start(map, 0, seed, 1.0)?;
    let mut cfg = MissionConfig::new(map.clone());
    cfg.model = opts.model;
    cfg.noise = PoseNoise::when(noisy);
    cfg.seed = seed;
    cfg.world.view_radius_m = opts.view_radius_m;
    cfg.map_manager.search_threshold = 1.0;
    cfg.time_limit_s = opts.time_limit_s;
    cfg.start_pose = Some(start);
    Ok(cfg)
}

/// Runs case 1 for every contender in the environments it is meant for; `progress` is called
/// after each row.
pub fn eval_case1(
    contenders: &[Contender],
    opts: &Case1Options,
    progress: &mut dyn FnMut(&Case1Row),
) -> Result<Case1Report, EvalError> {
    let mut rows = Vec::new();
    let mut trials = Vec::new();
    for (kind, file) in ENVIRONMENTS {
        let map = load_map(&opts.maps_dir.join(file))?;
        let Bounds {
            all_s: bound_s,
            to_90_s: bound_90_s,
        } = Bounds::of(&map, opts);
        for c in contenders.iter().filter(|c| c.room_kinds.contains(&kind)) {
            for noisy in [false, true] {
                let one = |i: usize| {
                    let seed = opts.seed + i as u64;
                    let bounds = Bounds {
                        all_s: bound_s,
                        to_90_s: bound_90_s,
                    };
                    fly_search_trial(&map, kind.as_str(), c, seed, noisy, opts, bounds)
                };
                let mut cell = Vec::with_capacity(opts.trials);
                let mut stack = String::new();
                for r in crate::common::par_map(opts.trials, opts.threads, &one) {
                    let (t, st) = r?;
                    if stack.is_empty() {
                        stack = st;
                    }
                    cell.push(t);
                }
                let failed = cell.iter().filter(|t| t.failed).count();
                let reached: Vec<f64> = cell.iter().filter_map(|t| t.time_to_90_s).collect();
                let row = Case1Row {
                    policy: c.name.clone(),
                    environment: kind.as_str().to_string(),
                    pose: pose_name(noisy).to_string(),
                    trials: cell.len(),
                    seeds: [opts.seed, opts.seed + opts.trials.saturating_sub(1) as u64],
                    mean_time_s: mean(cell.iter().map(|t| t.time_s)),
                    mean_area_pct: mean(cell.iter().map(|t| t.area_pct)),
                    min_area_pct: cell
                        .iter()
                        .map(|t| t.area_pct)
                        .fold(f64::INFINITY, f64::min),
                    collisions: cell.iter().filter(|t| t.collided).count(),
                    time_to_90_s: if reached.is_empty() {
                        None
                    } else {
                        Some(mean(reached.iter().copied()))
                    },
                    reached_90: reached.len(),
                    bound_90_s,
                    ratio_90: (!reached.is_empty() && bound_90_s > 0.0)
                        .then(|| mean(reached.iter().copied()) / bound_90_s),
                    bound_s,
                    view_radius_m: opts.view_radius_m,
                    area_ci: MeanCi::of(cell.iter().map(|t| t.area_pct)),
                    time_ci: MeanCi::of(cell.iter().map(|t| t.time_s)),
                    time_to_90_ci: MeanCi::of(reached.iter().copied()),
                    collision_rate: RateCi::of(
                        cell.iter().filter(|t| t.collided).count(),
                        cell.len(),
                    ),
                    failed,
                    stack,
                };
                progress(&row);
                rows.push(row);
                trials.extend(cell);
            }
        }
    }
    Ok(Case1Report {
        case: "case1",
        model: opts.model.to_string(),
        rows,
        trials,
    })
}

/// A room's kinematic lower bounds (SPEC.md): every cell, and 90 % of its true area.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    /// Every cell, seconds.
    pub all_s: f64,
    /// 90 % true area, seconds.
    pub to_90_s: f64,
}

impl Bounds {
    /// The bounds of searching room 0 of `map` with the options' model and view radius.
    pub(crate) fn of(map: &scoutflow_map::Map, opts: &Case1Options) -> Self {
        let world = scoutflow_world::World::new(
            map.clone(),
            scoutflow_world::WorldConfig {
                view_radius_m: opts.view_radius_m,
                ..Default::default()
            },
        );
        let limits = Limits::default();
        Self {
            all_s: mission_bound(&world, 1.0, opts.model, &limits, 1).bound_s,
            to_90_s: mission_bound(&world, 0.9, opts.model, &limits, 1).bound_s,
        }
    }
}

/// One case 1 trial of contender `c` in room 0 of `map` (named `environment` in the trial):
/// the outcome and the stack as flown. A trial whose policy failed to infer counts 0 %.
pub(crate) fn fly_search_trial(
    map: &scoutflow_map::Map,
    environment: &str,
    c: &Contender,
    seed: u64,
    noisy: bool,
    opts: &Case1Options,
    bounds: Bounds,
) -> Result<(Trial, String), EvalError> {
    let cfg = trial_config(map, seed, noisy, opts)?;
    let start = cfg.start_pose.unwrap_or_default();
    let planner = (c.make)().map_err(|reason| EvalError::Planner {
        name: c.name.clone(),
        reason,
    })?;
    let s = run_mission_with(&cfg, planner, &c.name, None).map_err(|error| EvalError::Trial {
        name: c.name.clone(),
        seed,
        error,
    })?;
    let room = &s.rooms[0];
    let inference_failed = s.inference_errors > 0;
    Ok((
        Trial {
            policy: c.name.clone(),
            environment: environment.to_string(),
            pose: pose_name(noisy).to_string(),
            seed,
            start: [start.x_m, start.y_m, start.yaw_rad],
            view_radius_m: opts.view_radius_m,
            time_s: s.sim_time_s,
            area_pct: if inference_failed { 0.0 } else { room.area_pct },
            collided: s.collisions > 0,
            completed: s.completed,
            time_to_90_s: room.time_to_90_s,
            bound_s: bounds.all_s,
            bound_90_s: Some(bounds.to_90_s),
            timeline: s.area_timeline,
            path: s.path,
            failed: inference_failed,
        },
        s.stack,
    ))
}

pub(crate) fn pose_name(noisy: bool) -> &'static str {
    if noisy { "noisy" } else { "clean" }
}

impl Case1Report {
    /// The markdown table, with the paper's figures for the same policy, environment and pose.
    pub fn markdown(&self, paper: Option<&PaperReference>) -> String {
        let mut s = String::from(
            "| policy | environment | pose | trials | true area (%), mean ± 95 % | min area (%) | collided (95 % interval) | time to 90 % (s) | reached 90 % | bound to 90 % (s) | time to 90 % / bound | failed | paper: time / area / collisions |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            let p = paper.and_then(|p| p.case1_row(&r.policy, &r.environment, &r.pose));
            let paper_cell = p.map_or("-".to_string(), |p| {
                format!(
                    "{:.1} / {:.1} / {} of {}",
                    p.mean_time_s, p.mean_area_pct, p.collisions, p.trials
                )
            });
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {:.1} | {} | {} | {}/{} | {:.1} | {} | {} | {} |\n",
                r.policy,
                r.environment,
                r.pose,
                r.trials,
                r.area_ci.show(1),
                r.min_area_pct,
                r.collision_rate.show(),
                r.time_to_90_ci.show(1),
                r.reached_90,
                r.trials,
                r.bound_90_s,
                fmt_opt(r.ratio_90, 2),
                r.failed,
                paper_cell
            ));
        }
        s
    }

    /// Writes the pictures of the report into `dir`: coverage over time per environment and
    /// pose, and the first trial's trajectory of each row.
    pub fn write_pictures(
        &self,
        dir: &Path,
        maps_dir: &Path,
    ) -> Result<Vec<std::path::PathBuf>, String> {
        crate::pictures::write_case_pictures(&self.trials, dir, maps_dir, |env| match env {
            "empty" => Some("case1-empty.yaml"),
            "one-obstacle" => Some("case1-one-obstacle.yaml"),
            _ => None,
        })
    }
}
