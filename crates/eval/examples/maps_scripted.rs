//! Every map in `maps/` with the scripted planner (iris model, exact global planner, the
//! map's start pose 0, threshold 50 %), clean pose; then the three Case 3 worlds with noisy pose,
//! seeds 1 to 3: time, bound, ratio, collisions and the least clearance of the true path from
//! any wall or obstacle (a collision is a clearance under the 0.3 m body radius), per mission.
//! `--noisy-seeds N` flies every map with noisy pose, seeds 1 to N, instead (a stress run).
//!
//! `cargo run -p scoutflow-eval --example maps_scripted -- [--noisy-seeds N]`

use std::path::Path;

use scoutflow_map::load_map;
use scoutflow_runner::{MissionConfig, run_mission};
use scoutflow_vehicle::PoseNoise;
use scoutflow_world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let maps_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps");
    let mut names: Vec<String> = std::fs::read_dir(&maps_dir)?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let stress: Option<u64> = args
        .iter()
        .position(|a| a == "--noisy-seeds")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.parse())
        .transpose()?;
    let mut runs: Vec<(String, Option<u64>)> = Vec::new();
    if let Some(n) = stress {
        for name in &names {
            runs.extend((1..=n).map(|s| (name.clone(), Some(s))));
        }
    } else {
        runs.extend(names.iter().map(|n| (n.clone(), None)));
        for world in [
            "case3-four-rooms",
            "case3-hall",
            "case3-four-rooms-obstacles",
        ] {
            runs.extend((1..=3).map(|s| (world.to_string(), Some(s))));
        }
    }
    println!(
        "| map | pose | completed | time (s) | bound (s) | time / bound | collisions | least clearance (m) |\n|---|---|---|---|---|---|---|---|"
    );
    let (mut failures, mut collisions, mut least) = (0, 0, f64::INFINITY);
    for (name, seed) in runs {
        let map = load_map(&maps_dir.join(format!("{name}.yaml")))?;
        let world = World::new(map.clone(), Default::default());
        let mut cfg = MissionConfig::new(map);
        if let Some(s) = seed {
            cfg.noise = PoseNoise::default();
            cfg.seed = s;
        }
        let s = run_mission(&cfg, None)?;
        failures += usize::from(!s.completed);
        collisions += s.collisions;
        let clear = s
            .path
            .iter()
            .map(|p| world.clearance_m(*p))
            .fold(f64::INFINITY, f64::min);
        least = least.min(clear);
        let pose = seed.map_or("clean".to_string(), |s| format!("noisy {s}"));
        println!(
            "| {name} | {pose} | {} | {:.1} | {:.1} | {:.2} | {} | {clear:.2} |",
            s.completed,
            s.sim_time_s,
            s.bound_s,
            s.sim_time_s / s.bound_s,
            s.collisions
        );
    }
    println!("\nnot completed: {failures}, collisions: {collisions}, least clearance {least:.2} m");
    Ok(())
}
