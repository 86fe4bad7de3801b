//! Imitation data from the privileged coverage expert (`scoutflow_imitation::cover`), on the iris
//! model with a small camera: DART (the expert flies, with noise on its actions) or DAgger (a
//! learned policy flies, the expert labels every step).
//!
//! ```text
//! cargo run -p scoutflow-imitation --example dart_collect_cover -- \
//!     [--wall M] [--end-wall M] [--d-safe M] [--brake MPS2] OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [VIEW_RADIUS] [SOURCE] [LEARNER.onnx] [BETA]
//! ```
//!
//! - Episodes as `dart_collect_lanes` draws them (random single rooms, a box with probability
//!   `P_OBSTACLE`, default 0; every `SHIPPED_EVERY`-th, default 2, one of the case 1 rooms the
//!   box rule allows: only `case1-empty` when `P_OBSTACLE` is 0), 180 s, threshold 1.0, pose
//!   noise on every second one, camera at `VIEW_RADIUS` (default 0.5 m).
//! - `SOURCE`: what the expert reads, `truth` (default: true pose, true coverage), `belief`
//!   (pose estimate, the map manager's belief) or `belief-map` (true pose, the belief).
//! - `--wall`, `--end-wall`, `--d-safe`, `--brake`: the expert's least distance from a lane to
//!   a side wall and from a lane's end to the wall ahead, its avoidance's safe distance and the
//!   braking it assumes (`CoverParams`; defaults 0.6, 0.6, 0.5 m and 0.5 m/s^2).
//! - Rows are (observation, the expert's goal setpoint: `Label::Goal`), format
//!   `scoutflow-dart-target/1`, with `episode_rows`; one seed, one file, whatever the threads.
//! - Without `LEARNER.onnx` the expert flies with N(0, `SIGMA`) on each action component
//!   (DART). With it, the learner flies and, with probability `BETA` per step (default 0), the
//!   expert's clean action instead (DAgger); `SIGMA` is then unused.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use scoutflow_imitation::cover::{CoverParams, CoverSearch, CoverSource, CoverView, watch};
use scoutflow_imitation::dataset::{
    DaggerRecorder, Label, TargetRecorder, collect_parallel, draw_episodes_with, episode_config,
    write_and_report,
};
use scoutflow_local_planner::recording::{ActionNoise, RecordBuffer};
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::load_map;
use scoutflow_policy::OnnxLocalPolicy;
use scoutflow_runner::{Goal, run_mission_watched};

const TIME_LIMIT_S: f64 = 180.0;

fn arg<T: std::str::FromStr>(args: &[String], i: usize, default: T) -> Result<T, String> {
    match args.get(i) {
        None => Ok(default),
        Some(s) => s
            .parse()
            .map_err(|_| format!("argument {i} ({s:?}) is not valid")),
    }
}

/// Takes the expert's options ([`CoverParams::OPTIONS`], defaults
/// [`CoverParams::for_view_radius`]) out of the command line.
fn split_params(all: &[String]) -> Result<(Vec<String>, CoverParams), String> {
    let mut params = CoverParams::for_view_radius(0.5);
    let mut rest = Vec::new();
    let mut it = all.iter();
    while let Some(a) = it.next() {
        if CoverParams::OPTIONS.contains(&a.as_str()) {
            let v = it.next().ok_or(format!("{a} needs a value"))?;
            params.set_option(a, v)?;
        } else if a.starts_with("--") {
            return Err(format!(
                "{a}: unknown option (the options are {})",
                CoverParams::OPTIONS.join(", ")
            ));
        } else {
            rest.push(a.clone());
        }
    }
    Ok((rest, params))
}

fn main() -> Result<(), String> {
    let all: Vec<String> = std::env::args().collect();
    // The teacher's tuning, as named options anywhere on the line; the rest is positional.
    let (args, params) = split_params(&all)?;
    let usage = "usage: dart_collect_cover [--wall M] [--end-wall M] [--d-safe M] [--brake MPS2] OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [VIEW_RADIUS] [SOURCE] [LEARNER.onnx] [BETA]";
    let prefix = PathBuf::from(args.get(1).ok_or(usage)?);
    let episodes: usize = arg(&args, 2, 400)?;
    let seed: u64 = arg(&args, 3, 0)?;
    scoutflow_runner::seeds::tuning_seeds("dart_collect_cover", seed, 1)
        .map_err(|e| e.to_string())?;
    let sigma: f32 = arg(&args, 4, 0.06)?;
    let threads: usize = arg(&args, 5, 2)?;
    let p_obstacle: f64 = arg(&args, 6, 0.0)?;
    let shipped_every: usize = arg(&args, 7, 2)?;
    let view_radius_m: f64 = arg(&args, 8, 0.5)?;
    if !(view_radius_m.is_finite() && view_radius_m > 0.0) {
        return Err(format!(
            "VIEW_RADIUS {view_radius_m}: must be a positive number of metres"
        ));
    }
    if !(0.0..=1.0).contains(&p_obstacle) {
        return Err(format!("P_OBSTACLE {p_obstacle}: must be in [0, 1]"));
    }
    let source = match args.get(9).map(String::as_str) {
        None | Some("truth") => CoverSource::Truth,
        Some("belief") => CoverSource::Belief,
        Some("belief-map") => CoverSource::BeliefMap,
        Some(other) => {
            return Err(format!(
                "SOURCE must be `truth`, `belief` or `belief-map`, got {other:?}"
            ));
        }
    };
    // Loaded once (its sidecar and shapes checked here), then cloned per episode.
    let learner = match args.get(10).filter(|s| s.as_str() != "-") {
        None => None,
        Some(path) => Some(OnnxLocalPolicy::load(path).map_err(|e| e.to_string())?),
    };
    let beta: f64 = arg(&args, 11, 0.0)?;
    if !(0.0..=1.0).contains(&beta) {
        return Err(format!("BETA {beta}: must be in [0, 1]"));
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let names: &[&str] = if p_obstacle > 0.0 {
        &["case1-empty.yaml", "case1-one-obstacle.yaml"]
    } else {
        &["case1-empty.yaml"]
    };
    let mut shipped = Vec::new();
    for name in names {
        shipped.push(load_map(&root.join("maps").join(name)).map_err(|e| e.to_string())?);
    }
    let eps = draw_episodes_with(seed, episodes, &shipped, shipped_every, p_obstacle);
    let sigmas = [sigma; 3];
    let collected = collect_parallel(eps.len(), threads, true, |i| {
        let ep = &eps[i];
        let mut cfg = episode_config(
            &ep.map,
            ep.start,
            Goal::SearchAll,
            ep.noisy_pose,
            ep.seed,
            TIME_LIMIT_S,
        );
        cfg.world.view_radius_m = view_radius_m;
        let view = Arc::new(Mutex::new(CoverView::default()));
        let expert = CoverSearch::with_params(
            cfg.limits,
            CoverParams {
                view_radius_m,
                ..params
            },
            view.clone(),
        );
        let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
        let search: Box<dyn LocalPolicy> = match &learner {
            None => Box::new(
                TargetRecorder::new(
                    expert,
                    cfg.limits,
                    buffer.clone(),
                    ActionNoise {
                        sigma: sigmas,
                        seed: ep.seed ^ 0xDA27_0000_0000_0001,
                    },
                )
                .with_goal(),
            ),
            Some(l) => Box::new(
                DaggerRecorder::new(
                    Box::new(l.clone()),
                    Box::new(expert),
                    cfg.limits,
                    buffer.clone(),
                    beta,
                    ep.seed ^ 0xDA66_0000_0000_0003,
                )
                .with_goal(),
            ),
        };
        let lp = LocalPlanner::new(
            cfg.limits,
            search,
            Box::new(ScriptedTransit::new(cfg.limits)),
        );
        let s = run_mission_watched(&cfg, lp, "dart-cover", None, &mut |w| {
            watch(&view, source, w)
        })
        .map_err(|e| e.to_string())?;
        let buf = match buffer.lock() {
            Ok(mut b) => std::mem::take(&mut *b),
            Err(p) => std::mem::take(&mut *p.into_inner()),
        };
        let area = s.rooms.first().map_or(0.0, |r| r.area_pct);
        Ok((area, s.collisions, buf))
    })?;
    let expert = format!(
        "cover-search(r={view_radius_m}, {}, wall {} m, d_safe {} m), goal labels{}",
        source.as_str(),
        params.wall_m,
        params.d_safe_m,
        match (&learner, beta) {
            (None, _) => String::new(),
            (Some(_), b) => format!(" (dagger: learner flies, beta {b})"),
        }
    );
    let header = collected.header(
        Label::Goal.dataset_format(),
        seed,
        if learner.is_some() { [0.0; 3] } else { sigmas },
        expert,
        format!(
            "cargo run -p scoutflow-imitation --example dart_collect_cover -- {}",
            all[1..].join(" ")
        ),
    );
    write_and_report(&prefix, &collected, &header, "mean area")?;
    Ok(())
}
