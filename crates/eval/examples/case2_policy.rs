//! Case 2 with one ONNX transit policy (20 seeded trials, half clean, half noisy, iris model;
//! the scripted planner searches): prints the table, the reached count, collisions and the mean
//! and worst time / (path / 0.5 m/s) ratio over the trials that reached the target.
//!
//! `cargo run -p scoutflow-eval --example case2_policy -- POLICY.onnx [--trials N] [--seed FIRST]
//! [--json FILE]` (`--json`: the figures as JSON, for the policy's sidecar).

use std::path::Path;

use scoutflow_eval::{Case2Options, Contender, eval_case2};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::scripted::ScriptedSearch;
use scoutflow_map::{RoomKind, load_map};
use scoutflow_policy::{OnnxLocalPolicy, Policy, PolicyKind};
use scoutflow_vehicle::Limits;
use scoutflow_world::{World, WorldConfig};

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: case2_policy POLICY.onnx [--trials N] [--seed S]")?;
    let policy = Policy::load(path)?;
    if policy.kind() != PolicyKind::Transit {
        return Err(format!("{path}: not a transit policy").into());
    }
    let defaults = Case2Options::default();
    let opts = Case2Options {
        maps_dir: Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps"),
        trials: arg(&args, "--trials")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(defaults.trials),
        // A selection tool: tuning seeds only (SPEC.md "Seeds and held-out sets"); noisy
        // trials fly seeds 10,000 above the clean ones.
        seed: arg(&args, "--seed")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(2000),
        ..defaults
    };
    scoutflow_runner::seeds::tuning_seeds("case2_policy", opts.seed, 10_000 + opts.trials as u64)?;
    let limits = Limits::default();
    let contender = Contender {
        name: policy.name().to_string(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle],
        make: Box::new(move || {
            let onnx = OnnxLocalPolicy::new(policy.clone()).map_err(|e| e.to_string())?;
            Ok(LocalPlanner::new(
                limits,
                Box::new(ScriptedSearch::new(limits)),
                Box::new(onnx),
            ))
        }),
    };
    let report = eval_case2(&[contender], &opts, &mut |_| {})?;
    println!("{}", report.markdown(None));
    let map = load_map(&opts.maps_dir.join("case2-transit.yaml"))?;
    let world = World::new(map.clone(), WorldConfig::default());
    let to = map.room_index("sub-map-2").ok_or("no room sub-map-2")?;
    let mut ratios = Vec::new();
    for t in report.trials.iter().filter(|t| t.completed) {
        let path_m = world
            .transit_route([t.start[0], t.start[1]], to)
            .map_or(f64::NAN, |r| r.length_m);
        ratios.push(t.time_s / (path_m / 0.5));
    }
    let reached: usize = report.rows.iter().map(|r| r.reached).sum();
    let trials: usize = report.rows.iter().map(|r| r.trials).sum();
    let collisions: usize = report.rows.iter().map(|r| r.collisions).sum();
    println!("reached {reached} of {trials}, collisions {collisions}");
    let mean = ratios.iter().sum::<f64>() / ratios.len().max(1) as f64;
    let worst = ratios.iter().copied().fold(f64::NAN, f64::max);
    if !ratios.is_empty() {
        println!("time / (path / 0.5 m/s): mean {mean:.2}, worst {worst:.2}");
    }
    if let Some(file) = arg(&args, "--json") {
        let doc = serde_json::json!({
            "case": "case2",
            "protocol": "SPEC.md case 2: maps/case2-transit.yaml, sub-map-1 to sub-map-2, iris, half clean, half noisy",
            "command": format!("cargo run -p scoutflow-eval --example case2_policy -- {}", args.join(" ")),
            "seed": opts.seed,
            "trials": trials,
            "reached": reached,
            "collisions": collisions,
            "mean_ratio": (!ratios.is_empty()).then_some((mean * 1000.0).round() / 1000.0),
            "worst_ratio": (!ratios.is_empty()).then_some((worst * 1000.0).round() / 1000.0),
            "rows": report.rows,
        });
        std::fs::write(&file, serde_json::to_string_pretty(&doc)? + "\n")?;
    }
    Ok(())
}
