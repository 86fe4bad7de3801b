//! The privileged coverage expert (`scoutflow_runner::cover`, the DAgger teacher of the
//! small-camera search policy) on the case 1 trials: the same seeded starts as `scoutflow eval
//! case1` (seeds FIRST.., 1 m clear, any heading), clean and noisy pose, true area. Not a
//! contender of the case 1 table: it reads the explored-cell belief and the pose estimate, not
//! the observation.
//!
//! `cargo run -p scoutflow-eval --example case1_cover -- [--rooms empty,one-obstacle]
//! [--trials N] [--seed FIRST] [--view-radius M] [--source truth|belief] [--policy X.onnx]`
//! (`--policy`: a learned policy flies instead, for the same table; `COVER_PATHS=DIR` writes
//! every true path as JSON, `COVER_VERBOSE=1` prints every trial).

use std::path::Path;
use std::sync::{Arc, Mutex};

use scoutflow_eval::{Case1Options, trial_config};
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::load_map;
use scoutflow_policy::OnnxLocalPolicy;
use scoutflow_runner::cover::{CoverSearch, CoverSource, CoverView, watch};
use scoutflow_runner::run_mission_watched;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rooms = arg(&args, "--rooms").unwrap_or_else(|| "empty".into());
    let trials: u64 = arg(&args, "--trials")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(20);
    let first: u64 = arg(&args, "--seed")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(1000);
    let r: f64 = arg(&args, "--view-radius")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(0.5);
    let source = match arg(&args, "--source").as_deref() {
        None | Some("truth") => CoverSource::Truth,
        Some("belief") => CoverSource::Belief,
        Some(other) => return Err(format!("--source {other:?}: truth or belief").into()),
    };
    let learner = match arg(&args, "--policy") {
        Some(path) => Some(OnnxLocalPolicy::load(&path)?),
        None => None,
    };
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps");
    // The trials of `scoutflow eval case1` (iris, 180 s, seeds from `--seed`).
    let opts = Case1Options {
        view_radius_m: r,
        ..Case1Options::default()
    };
    println!("| room | pose | trials | mean area % | min area % | collisions | mean time s |");
    println!("|---|---|---|---|---|---|---|");
    for room in rooms.split(',') {
        let map = load_map(&maps.join(format!("case1-{room}.yaml")))?;
        for noisy in [false, true] {
            let (mut sum, mut min, mut hits, mut time) = (0.0, f64::INFINITY, 0, 0.0);
            for seed in first..first + trials {
                let cfg = trial_config(&map, seed, noisy, &opts)?;
                let view = Arc::new(Mutex::new(CoverView::default()));
                let search: Box<dyn LocalPolicy> = match &learner {
                    Some(p) => Box::new(p.clone()),
                    None => Box::new(CoverSearch::new(cfg.limits, r, view.clone())),
                };
                let lp = LocalPlanner::new(
                    cfg.limits,
                    search,
                    Box::new(ScriptedTransit::new(cfg.limits)),
                );
                let s =
                    run_mission_watched(&cfg, lp, "cover", None, &mut |w| watch(&view, source, w))?;
                let a = s.rooms[0].area_pct;
                if let Some(dir) = std::env::var_os("COVER_PATHS") {
                    let f = Path::new(&dir).join(format!(
                        "{room}-{}-{seed}.json",
                        if noisy { "noisy" } else { "clean" }
                    ));
                    std::fs::write(f, serde_json::to_string(&s.path)?)?;
                }
                if std::env::var_os("COVER_VERBOSE").is_some() {
                    eprintln!(
                        "{room} noisy={noisy} seed {seed}: {a:.1} % in {:.1} s, {} collisions",
                        s.sim_time_s, s.collisions
                    );
                }
                sum += a;
                min = f64::min(min, a);
                hits += s.collisions;
                time += s.sim_time_s;
            }
            let n = trials as f64;
            println!(
                "| {room} | {} | {trials} | {:.1} | {:.1} | {hits} | {:.1} |",
                if noisy { "noisy" } else { "clean" },
                sum / n,
                min,
                time / n
            );
        }
    }
    Ok(())
}
