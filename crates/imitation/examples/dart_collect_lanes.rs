//! Collects a DART imitation data set from the lane search expert
//! (`scoutflow_local_planner::lanes`) on the iris model, camera and lanes at one view radius
//! (the sibling of `dart_collect_obstacle`, for small cameras).
//!
//! ```text
//! cargo run -p scoutflow-imitation --example dart_collect_lanes -- \
//!     OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [LABEL] [VIEW_RADIUS] [AXIS]
//! ```
//!
//! Writes `OUT_PREFIX.bin` (rows of 47 + 3 little-endian f32) and `OUT_PREFIX.json` (header).
//! Episodes: random single rooms that hold a box with probability `P_OBSTACLE` (default 0.5)
//! plus, every `SHIPPED_EVERY`-th episode (default 2), `maps/case1-empty.yaml` and
//! `maps/case1-one-obstacle.yaml` in turn; 180 s each, search threshold 1.0, pose noise on
//! every second one, view radius `VIEW_RADIUS` (default 0.5 m). The rows are in episode order
//! whatever the thread count, so one seed gives one file. `AXIS`: `nearest` (default: the lanes
//! run along the nearest wall) or `fixed` (`LaneParams::fixed_axis`: always along the body's
//! 135 / 315 degree diagonal).

use std::path::PathBuf;

use scoutflow_imitation::dataset::{
    Label, SearchExpert, collect_labelled_with, collect_parallel, draw_episodes_with,
    write_and_report,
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
            .ok_or("usage: dart_collect_lanes OUT_PREFIX [EPISODES] [SEED] [SIGMA] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [LABEL] [VIEW_RADIUS] [AXIS]")?,
    );
    let episodes: usize = arg(&args, 2, 400)?;
    let seed: u64 = arg(&args, 3, 0)?;
    scoutflow_runner::seeds::tuning_seeds("dart_collect_lanes", seed, 1)
        .map_err(|e| e.to_string())?;
    let sigma: f32 = arg(&args, 4, 0.08)?;
    let threads: usize = arg(&args, 5, 2)?;
    let label = match args.get(8).map(String::as_str) {
        None | Some("action") => Label::Action,
        Some("target") => Label::Target,
        Some("goal") => Label::Goal,
        Some(other) => return Err(format!("label {other:?}: action, target or goal")),
    };
    let p_obstacle: f64 = arg(&args, 6, 0.5)?;
    let shipped_every: usize = arg(&args, 7, 2)?;
    let view_radius_m: f64 = arg(&args, 9, 0.5)?;
    if !(view_radius_m.is_finite() && view_radius_m > 0.0) {
        return Err(format!("view radius {view_radius_m}: must be positive"));
    }
    let fixed_axis = match args.get(10).map(String::as_str) {
        None | Some("nearest") => false,
        Some("fixed") => true,
        Some(other) => {
            return Err(format!(
                "AXIS must be `nearest` (the nearest wall's) or `fixed` (body 135/315 degrees), got {other:?}"
            ));
        }
    };
    let expert = SearchExpert::Lanes {
        view_radius_m,
        fixed_axis,
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut shipped = Vec::new();
    for name in ["case1-empty.yaml", "case1-one-obstacle.yaml"] {
        shipped.push(load_map(&root.join("maps").join(name)).map_err(|e| e.to_string())?);
    }
    let eps = draw_episodes_with(seed, episodes, &shipped, shipped_every, p_obstacle);
    let sigmas = [sigma; 3];
    let collected = collect_parallel(eps.len(), threads, true, |i| {
        let ep = &eps[i];
        let (summary, buf) = collect_labelled_with(
            &ep.map,
            ep.start,
            Goal::SearchAll,
            ep.noisy_pose,
            ep.seed,
            sigmas,
            TIME_LIMIT_S,
            label,
            expert,
        )
        .map_err(|e| e.to_string())?;
        let area = summary.rooms.first().map_or(0.0, |r| r.area_pct);
        Ok((area, summary.collisions, buf))
    })?;
    let header = collected.header(
        label.dataset_format(),
        seed,
        sigmas,
        format!("{}, {} labels", expert.name(), label.as_str()),
        format!(
            "cargo run -p scoutflow-imitation --example dart_collect_lanes -- {}",
            args[1..].join(" ")
        ),
    );
    write_and_report(&prefix, &collected, &header, "mean area")?;
    Ok(())
}
