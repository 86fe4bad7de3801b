//! Collects a DART imitation data set from the scripted search expert on the iris model.
//!
//! ```text
//! cargo run --release -p scoutflow-imitation --example dart_collect -- \
//!     OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS]
//! ```
//!
//! Writes `OUT_PREFIX.bin` (rows of 47 + 3 little-endian f32) and `OUT_PREFIX.json` (header).
//! Episodes: random single rooms plus, every fifth episode, the shipped `maps/case1-*.yaml`
//! rooms; 180 s each, search threshold 1.0, pose noise on every second one. The rows are in
//! episode order whatever the thread count, so one seed gives one file.

use std::path::PathBuf;

use scoutflow_imitation::dataset::{
    Label, collect_episode, collect_parallel, draw_episodes, write_and_report,
};
use scoutflow_map::load_map;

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
            .ok_or("usage: dart_collect OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS]")?,
    );
    let episodes: usize = arg(&args, 2, 400)?;
    let seed: u64 = arg(&args, 3, 0)?;
    scoutflow_runner::seeds::tuning_seeds("dart_collect", seed, 1).map_err(|e| e.to_string())?;
    let sigma: f32 = arg(&args, 4, 0.08)?;
    let threads: usize = arg(&args, 5, 2)?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut shipped = Vec::new();
    for name in ["case1-empty.yaml", "case1-one-obstacle.yaml"] {
        shipped.push(load_map(&root.join("maps").join(name)).map_err(|e| e.to_string())?);
    }
    let eps = draw_episodes(seed, episodes, &shipped, 5);
    let sigmas = [sigma; 3];
    let collected = collect_parallel(eps.len(), threads, true, |i| {
        let (summary, buf) =
            collect_episode(&eps[i], sigmas, TIME_LIMIT_S).map_err(|e| e.to_string())?;
        let area = summary.rooms.first().map_or(0.0, |r| r.area_pct);
        Ok((area, summary.collisions, buf))
    })?;
    let header = collected.header(
        Label::Action.dataset_format(),
        seed,
        sigmas,
        "scripted-search".into(),
        format!(
            "cargo run --release -p scoutflow-imitation --example dart_collect -- {}",
            args[1..].join(" ")
        ),
    );
    write_and_report(&prefix, &collected, &header, "mean area")?;
    Ok(())
}
