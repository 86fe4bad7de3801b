//! Collects a DART imitation data set from the scripted search expert on the iris model, with
//! one-obstacle rooms weighted up (the sibling of `dart_collect`).
//!
//! ```text
//! cargo run -p scoutflow-imitation --example dart_collect_obstacle -- \
//!     OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [LABEL]
//! ```
//!
//! Writes `OUT_PREFIX.bin` (rows of 47 + 3 little-endian f32) and `OUT_PREFIX.json` (header).
//! Episodes: random single rooms that hold a box with probability `P_OBSTACLE` (default 0.85)
//! plus, every `SHIPPED_EVERY`-th episode (default 3), `maps/case1-one-obstacle.yaml`; 180 s
//! each, search threshold 1.0, pose noise on every second one. The rows are in episode order
//! whatever the thread count, so one seed gives one file.

use std::path::PathBuf;

use scoutflow_imitation::dataset::{
    Label, collect_labelled, collect_parallel, draw_episodes_with, write_and_report,
};
use scoutflow_map::load_map;
use scoutflow_runner::Goal;

const TIME_LIMIT_S: f64 = 180.0;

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
    let prefix = PathBuf::from(
        args.get(1)
            .ok_or("usage: dart_collect_obstacle OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [LABEL]")?,
    );
    let episodes: usize = arg(&args, 2, 400)?;
    let seed: u64 = arg(&args, 3, 0)?;
    scoutflow_runner::seeds::tuning_seeds("dart_collect_obstacle", seed, 1)
        .map_err(|e| e.to_string())?;
    let sigma: f32 = arg(&args, 4, 0.08)?;
    let threads: usize = arg(&args, 5, 2)?;
    let label = match args.get(8).map(String::as_str) {
        None | Some("action") => Label::Action,
        Some("target") => Label::Target,
        Some(other) => return Err(format!("label {other:?}: action or target")),
    };
    let p_obstacle: f64 = arg(&args, 6, 0.85)?;
    let shipped_every: usize = arg(&args, 7, 3)?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let shipped =
        vec![load_map(&root.join("maps/case1-one-obstacle.yaml")).map_err(|e| e.to_string())?];
    let eps = draw_episodes_with(seed, episodes, &shipped, shipped_every, p_obstacle);
    let sigmas = [sigma; 3];
    let collected = collect_parallel(eps.len(), threads, true, |i| {
        let ep = &eps[i];
        let (summary, buf) = collect_labelled(
            &ep.map,
            ep.start,
            Goal::SearchAll,
            ep.noisy_pose,
            ep.seed,
            sigmas,
            TIME_LIMIT_S,
            label,
        )
        .map_err(|e| e.to_string())?;
        let area = summary.rooms.first().map_or(0.0, |r| r.area_pct);
        Ok((area, summary.collisions, buf))
    })?;
    let header = collected.header(
        label.dataset_format(),
        seed,
        sigmas,
        "scripted-search".into(),
        format!(
            "cargo run -p scoutflow-imitation --example dart_collect_obstacle -- {}",
            args[1..].join(" ")
        ),
    );
    write_and_report(&prefix, &collected, &header, "mean area")?;
    Ok(())
}
