//! Case 1 with the scripted contender only (SPEC.md protocol: 20 seeded trials per cell, empty
//! and one-obstacle rooms, clean and noisy pose, iris model): prints the table and one summary
//! line per cell, so a planner change can be measured before and after.
//!
//! `cargo run -p scoutflow-eval --example case1_scripted -- [--view-radius M] [--trials N]
//! [--seed FIRST] [--out DIR] [--per-trial]` (`--out` writes the coverage charts and first trajectories there;
//! `--per-trial` prints every trial).

use std::path::Path;

use scoutflow_eval::{Case1Options, eval_case1, scripted_contender};
use scoutflow_vehicle::Limits;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let defaults = Case1Options::default();
    let opts = Case1Options {
        maps_dir: Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps"),
        view_radius_m: arg(&args, "--view-radius")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(defaults.view_radius_m),
        trials: arg(&args, "--trials")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(defaults.trials),
        // A selection tool: tuning seeds only (SPEC.md "Seeds and held-out sets").
        seed: arg(&args, "--seed")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(1000),
        ..defaults
    };
    scoutflow_runner::seeds::tuning_seeds("case1_scripted", opts.seed, opts.trials as u64)?;
    let report = eval_case1(&[scripted_contender(Limits::default())], &opts, &mut |r| {
        eprintln!(
            "  {} {}: area {:.1} % (min {:.1}), {} collisions, {:.1} s",
            r.environment, r.pose, r.mean_area_pct, r.min_area_pct, r.collisions, r.mean_time_s
        );
    })?;
    println!(
        "view radius {} m, {} trials a cell\n",
        opts.view_radius_m, opts.trials
    );
    println!("{}", report.markdown(None));
    for r in &report.rows {
        assert_eq!(r.trials, opts.trials, "every trial of the cell ran");
        assert!((0.0..=100.0).contains(&r.mean_area_pct), "{r:?}");
    }
    if let Some(dir) = arg(&args, "--out") {
        for f in report.write_pictures(Path::new(&dir), &opts.maps_dir)? {
            eprintln!("wrote {}", f.display());
        }
    }
    if args.iter().any(|a| a == "--per-trial") {
        for t in &report.trials {
            println!(
                "{} {} seed {}: {:.1} s, {:.1} %, start [{:.2}, {:.2}, {:.2}]{}",
                t.environment,
                t.pose,
                t.seed,
                t.time_s,
                t.area_pct,
                t.start[0],
                t.start[1],
                t.start[2],
                if t.collided { ", collided" } else { "" }
            );
        }
    }
    let collisions: usize = report.rows.iter().map(|r| r.collisions).sum();
    println!("collisions in all cells: {collisions}");
    Ok(())
}
