//! Case 2 with the scripted contender only (20 seeded trials, half clean, half noisy, iris
//! model): prints the table and the worst single-trial time ratio, so a transit change can be
//! measured before and after.
//!
//! `cargo run -p scoutflow-eval --example case2_scripted -- [--trials N]`

use std::path::Path;

use scoutflow_eval::{Case2Options, eval_case2, scripted_contender};
use scoutflow_map::load_map;
use scoutflow_vehicle::Limits;
use scoutflow_world::{World, WorldConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let defaults = Case2Options::default();
    let opts = Case2Options {
        maps_dir: Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps"),
        trials: args
            .iter()
            .position(|a| a == "--trials")
            .and_then(|i| args.get(i + 1))
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(defaults.trials),
        // A diagnostic of the tuning block (SPEC.md "Seeds and held-out sets").
        seed: 2000,
        ..defaults
    };
    let report = eval_case2(&[scripted_contender(Limits::default())], &opts, &mut |_| {})?;
    println!("{}", report.markdown(None));
    // The worst trial, against the same path-at-0.5-m/s measure as the table's ratio.
    let map = load_map(&opts.maps_dir.join("case2-transit.yaml"))?;
    let world = World::new(map.clone(), WorldConfig::default());
    let to = map.room_index("sub-map-2").ok_or("no room sub-map-2")?;
    let mut worst: Option<(f64, u64)> = None;
    for t in report.trials.iter().filter(|t| t.completed) {
        let path_m = world
            .transit_route([t.start[0], t.start[1]], to)
            .map_or(f64::NAN, |r| r.length_m);
        let ratio = t.time_s / (path_m / 0.5);
        if worst.is_none_or(|(w, _)| ratio > w) {
            worst = Some((ratio, t.seed));
        }
    }
    let reached: usize = report.rows.iter().map(|r| r.reached).sum();
    let trials: usize = report.rows.iter().map(|r| r.trials).sum();
    let collisions: usize = report.rows.iter().map(|r| r.collisions).sum();
    println!("reached {reached} of {trials}, collisions {collisions}");
    if let Some((w, seed)) = worst {
        println!("worst time / (path / 0.5 m/s): {w:.2} (seed {seed})");
    }
    Ok(())
}
