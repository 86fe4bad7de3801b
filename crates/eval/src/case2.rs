//! Case 2: transit across the four-room world of the paper's Figure 7, from the upper-left room
//! (`sub-map-1`) to the lower-right room (`sub-map-2`); half the trials clean, half noisy.

use std::path::Path;

use scoutflow_map::load_map;
use scoutflow_runner::{Goal, MissionConfig, run_mission_with};
use scoutflow_vehicle::{ModelKind, PoseNoise};
use scoutflow_world::{World, WorldConfig};
use serde::Serialize;

use crate::case1::pose_name;
use crate::common::{Contender, EvalError, Trial, draw_start, mean};
use crate::paper::PaperReference;
use crate::stats::{MeanCi, RateCi};

/// How to run case 2.
#[derive(Debug, Clone)]
pub struct Case2Options {
    /// Trials in all (half clean, half noisy; SPEC.md: at least 20; the reports fly 100, 50 a
    /// cell).
    pub trials: usize,
    /// Seed of the first trial.
    pub seed: u64,
    /// Vehicle model.
    pub model: ModelKind,
    /// Trial limit, seconds.
    pub time_limit_s: f64,
    /// Folder holding `case2-transit.yaml`.
    pub maps_dir: std::path::PathBuf,
}

impl Default for Case2Options {
    fn default() -> Self {
        Self {
            trials: 100,
            seed: scoutflow_runner::seeds::EVAL_SEED + 20_000,
            model: ModelKind::Iris,
            time_limit_s: 180.0,
            maps_dir: "maps".into(),
        }
    }
}

/// One row of the case 2 table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case2Row {
    /// Contender (the transit planner).
    pub policy: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// Trials run.
    pub trials: usize,
    /// Trials that reached the target room.
    pub reached: usize,
    /// Collisions.
    pub collisions: usize,
    /// Mean time of the trials that reached the target, seconds (null if none did).
    pub mean_time_s: Option<f64>,
    /// Longest time of a trial that reached the target, seconds.
    pub max_time_s: Option<f64>,
    /// Mean length of the transit path laid at the start, metres.
    pub mean_path_m: f64,
    /// Mean of each trial's kinematic lower bound (SPEC.md: the shortest way through the doors
    /// into the target room, less the view radius, at the model's top speed), seconds.
    pub mean_bound_s: f64,
    /// Mean of (time / the trial's bound) over the trials that reached the target.
    pub mean_ratio: Option<f64>,
    /// Time of the trials that reached the target, with its 95 % interval.
    pub time_ci: MeanCi,
    /// Trials that reached the target, with the 95 % interval of the rate.
    pub reached_rate: RateCi,
    /// Trials that failed for an inference error.
    pub failed: usize,
    /// The whole stack as flown.
    pub stack: String,
}

/// The case 2 result.
#[derive(Debug, Clone, Serialize)]
pub struct Case2Report {
    /// `case2`.
    pub case: &'static str,
    /// Vehicle model.
    pub model: String,
    /// Rows, one per contender x pose.
    pub rows: Vec<Case2Row>,
    /// Every trial.
    #[serde(skip)]
    pub trials: Vec<Trial>,
}

/// Runs case 2 for every contender.
pub fn eval_case2(
    contenders: &[Contender],
    opts: &Case2Options,
    progress: &mut dyn FnMut(&Case2Row),
) -> Result<Case2Report, EvalError> {
    let map = load_map(&opts.maps_dir.join("case2-transit.yaml"))?;
    let room = |id: &str| {
        map.room_index(id).ok_or_else(|| EvalError::NoRoom {
            map: map.name.clone(),
            room: id.to_string(),
        })
    };
    let (from, to) = (room("sub-map-1")?, room("sub-map-2")?);
    let world = World::new(map.clone(), WorldConfig::default());
    let mut rows = Vec::new();
    let mut trials = Vec::new();
    for c in contenders {
        for noisy in [false, true] {
            let n = if noisy {
                opts.trials / 2
            } else {
                opts.trials - opts.trials / 2
            };
            let mut cell = Vec::new();
            let mut paths = Vec::new();
            let mut bounds = Vec::new();
            let mut failed = 0usize;
            let mut stack = String::new();
            for i in 0..n {
                let seed = opts.seed + i as u64 + if noisy { 10_000 } else { 0 };
                let start = draw_start(&map, from, seed, 1.0)?;
                let path_m = world
                    .transit_route(start.position(), to)
                    .map_or(f64::NAN, |r| r.length_m);
                let mut cfg = MissionConfig::new(map.clone());
                cfg.model = opts.model;
                cfg.noise = PoseNoise::when(noisy);
                cfg.seed = seed;
                cfg.time_limit_s = opts.time_limit_s;
                cfg.start_pose = Some(start);
                cfg.goal = Goal::TransitTo(to);
                let planner = (c.make)().map_err(|reason| EvalError::Planner {
                    name: c.name.clone(),
                    reason,
                })?;
                let s = run_mission_with(&cfg, planner, &c.name, None).map_err(|error| {
                    EvalError::Trial {
                        name: c.name.clone(),
                        seed,
                        error,
                    }
                })?;
                paths.push(path_m);
                bounds.push(s.bound_s);
                failed += usize::from(s.inference_errors > 0);
                if stack.is_empty() {
                    stack = s.stack.clone();
                }
                cell.push(Trial {
                    policy: c.name.clone(),
                    environment: "case2-transit".to_string(),
                    pose: pose_name(noisy).to_string(),
                    seed,
                    start: [start.x_m, start.y_m, start.yaw_rad],
                    view_radius_m: cfg.world.view_radius_m,
                    time_s: s.sim_time_s,
                    area_pct: f64::NAN,
                    collided: s.collisions > 0,
                    completed: s.completed,
                    time_to_90_s: None,
                    bound_s: s.bound_s,
                    bound_90_s: None,
                    failed: s.inference_errors > 0,
                    timeline: s.area_timeline,
                    path: s.path,
                });
            }
            let ok: Vec<(f64, f64)> = cell
                .iter()
                .zip(&bounds)
                .filter(|(t, _)| t.completed)
                .map(|(t, b)| (t.time_s, *b))
                .collect();
            let row = Case2Row {
                policy: c.name.clone(),
                pose: pose_name(noisy).to_string(),
                trials: cell.len(),
                reached: ok.len(),
                collisions: cell.iter().filter(|t| t.collided).count(),
                mean_time_s: (!ok.is_empty()).then(|| mean(ok.iter().map(|(t, _)| *t))),
                max_time_s: ok.iter().map(|(t, _)| *t).reduce(f64::max),
                mean_path_m: mean(paths.iter().copied()),
                mean_bound_s: mean(bounds.iter().copied()),
                mean_ratio: (!ok.is_empty()).then(|| mean(ok.iter().map(|(t, b)| t / b))),
                time_ci: MeanCi::of(ok.iter().map(|(t, _)| *t)),
                reached_rate: RateCi::of(ok.len(), cell.len()),
                failed,
                stack,
            };
            progress(&row);
            rows.push(row);
            trials.extend(cell);
        }
    }
    Ok(Case2Report {
        case: "case2",
        model: opts.model.to_string(),
        rows,
        trials,
    })
}

impl Case2Report {
    /// The markdown table, with the paper's figures for the same pose.
    pub fn markdown(&self, paper: Option<&PaperReference>) -> String {
        let mut s = String::from(
            "| policy | pose | trials | reached (95 % interval) | collisions | time (s), mean ± 95 % | max time (s) | mean path (m) | bound (s) | time / bound | failed | paper: reached / mean time (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            let p = paper.and_then(|p| p.case2_row(&r.pose));
            let paper_cell = p.map_or("-".to_string(), |p| {
                format!("{} of {} / {:.1}", p.reached, p.trials, p.mean_time_s())
            });
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {} | {} | {} |\n",
                r.policy,
                r.pose,
                r.trials,
                r.reached_rate.show(),
                r.collisions,
                r.time_ci.show(1),
                crate::common::fmt_opt(r.max_time_s, 1),
                r.mean_path_m,
                r.mean_bound_s,
                crate::common::fmt_opt(r.mean_ratio, 2),
                r.failed,
                paper_cell
            ));
        }
        s
    }

    /// Writes the first trial's trajectory of each row into `dir`.
    pub fn write_pictures(
        &self,
        dir: &Path,
        maps_dir: &Path,
    ) -> Result<Vec<std::path::PathBuf>, String> {
        crate::pictures::write_case_pictures(&self.trials, dir, maps_dir, |_| {
            Some("case2-transit.yaml")
        })
    }
}
