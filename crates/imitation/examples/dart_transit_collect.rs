//! Collects a DART imitation data set from the scripted transit expert on the iris model.
//!
//! ```text
//! cargo run -p scoutflow-imitation --example dart_transit_collect -- \
//!     OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [MAP] [LABEL]
//! ```
//!
//! Writes `OUT_PREFIX.bin` (rows of 48 + 3 little-endian f32) and `OUT_PREFIX.json` (header).
//! Episodes: in `MAP` (default `maps/case2-transit.yaml`), a random start room, a different
//! target room, a start pose 0.6 m clear; 120 s each, pose noise on every second one. The rows
//! are in episode order whatever the thread count, so one seed gives one file.

use std::path::PathBuf;

use scoutflow_imitation::dataset::{
    Label, START_CLEARANCE_M, collect_labelled, collect_parallel, draw_transit_episodes,
    write_and_report,
};
use scoutflow_map::load_map;
use scoutflow_runner::Goal;

const TIME_LIMIT_S: f64 = 120.0;

fn arg<T: std::str::FromStr>(args: &[String], i: usize, default: T) -> Result<T, String> {
    match args.get(i) {
        None => Ok(default),
        Some(s) => s
            .parse()
            .map_err(|_| format!("argument {i} ({s:?}) is not valid")),
    }
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let prefix = PathBuf::from(args.get(1).ok_or(
        "usage: dart_transit_collect OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [MAP] [LABEL]",
    )?);
    let episodes: usize = arg(&args, 2, 400)?;
    let seed: u64 = arg(&args, 3, 0)?;
    scoutflow_runner::seeds::tuning_seeds("dart_transit_collect", seed, 1)
        .map_err(|e| e.to_string())?;
    let sigma: f32 = arg(&args, 4, 0.08)?;
    let threads: usize = arg(&args, 5, 2)?;
    let label = match args.get(7).map(String::as_str) {
        None | Some("action") => Label::Action,
        Some("target") => Label::Target,
        Some(other) => return Err(format!("label {other:?}: action or target")),
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let map_path = args
        .get(6)
        .map_or_else(|| root.join("maps/case2-transit.yaml"), PathBuf::from);
    let map = load_map(&map_path).map_err(|e| e.to_string())?;
    let eps = draw_transit_episodes(&map, seed, episodes, START_CLEARANCE_M);
    if eps.is_empty() {
        return Err(format!(
            "{}: no transit episode could be drawn",
            map_path.display()
        ));
    }
    let sigmas = [sigma; 3];
    let collected = collect_parallel(eps.len(), threads, true, |i| {
        let ep = &eps[i];
        let (summary, buf) = collect_labelled(
            &ep.map,
            ep.start,
            Goal::TransitTo(ep.to),
            ep.noisy_pose,
            ep.seed,
            sigmas,
            TIME_LIMIT_S,
            label,
        )
        .map_err(|e| e.to_string())?;
        // "Area" here: 100 when the target room was reached, else 0.
        let reached = if summary.completed { 100.0 } else { 0.0 };
        Ok((reached, summary.collisions, buf))
    })?;
    let header = collected.header(
        label.dataset_format(),
        seed,
        sigmas,
        "scripted-transit".into(),
        format!(
            "cargo run -p scoutflow-imitation --example dart_transit_collect -- {}",
            args[1..].join(" ")
        ),
    );
    write_and_report(&prefix, &collected, &header, "reached")?;
    Ok(())
}
