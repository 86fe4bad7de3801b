//! Case 1 with one ONNX search policy (SPEC.md protocol: 20 seeded trials per cell, clean and
//! noisy pose, iris model), in the room kinds of its sidecar or the ones given: prints the table,
//! one summary line per cell and the total of collisions.
//!
//! `cargo run -p scoutflow-eval --example case1_policy -- POLICY.onnx [--rooms empty,one-obstacle]
//! [--trials N] [--seed FIRST] [--view-radius M] [--json FILE]` (`--json`: the figures as JSON,
//! for the policy's sidecar).

use std::path::Path;

use scoutflow_eval::{Case1Options, Contender, eval_case1};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_map::RoomKind;
use scoutflow_policy::{OnnxLocalPolicy, Policy, PolicyKind};
use scoutflow_vehicle::Limits;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: case1_policy POLICY.onnx [--rooms K,K] [--trials N] [--seed S]")?;
    let policy = Policy::load(path)?;
    if policy.kind() != PolicyKind::Search {
        return Err(format!("{path}: not a search policy").into());
    }
    let room_kinds: Vec<RoomKind> = match arg(&args, "--rooms") {
        Some(s) => s
            .split(',')
            .map(|k| match k {
                "empty" => Ok(RoomKind::Empty),
                "one-obstacle" => Ok(RoomKind::OneObstacle),
                other => Err(format!("unknown room kind {other:?} (empty, one-obstacle)")),
            })
            .collect::<Result<_, _>>()?,
        None => policy.sidecar().room_kinds.clone(),
    };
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
    scoutflow_runner::seeds::tuning_seeds("case1_policy", opts.seed, opts.trials as u64)?;
    let limits = Limits::default();
    let name = policy.name().to_string();
    let contender = Contender {
        name,
        room_kinds,
        make: Box::new(move || {
            let onnx = OnnxLocalPolicy::new(policy.clone()).map_err(|e| e.to_string())?;
            Ok(LocalPlanner::new(
                limits,
                Box::new(onnx),
                Box::new(ScriptedTransit::new(limits)),
            ))
        }),
    };
    let report = eval_case1(&[contender], &opts, &mut |r| {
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
        println!(
            "{} {}: {:.1} % mean true area, {} collisions in {} trials",
            r.environment, r.pose, r.mean_area_pct, r.collisions, r.trials
        );
    }
    let collisions: usize = report.rows.iter().map(|r| r.collisions).sum();
    println!("collisions in all cells: {collisions}");
    if let Some(file) = arg(&args, "--json") {
        let doc = serde_json::json!({
            "case": "case1",
            "protocol": "SPEC.md case 1: maps/case1-*.yaml, iris, 180 s, clean and noisy pose",
            "command": format!("cargo run -p scoutflow-eval --example case1_policy -- {}", args.join(" ")),
            "seed": opts.seed,
            "view_radius_m": opts.view_radius_m,
            "trials_per_cell": opts.trials,
            "collisions": collisions,
            "rows": report.rows,
        });
        std::fs::write(&file, serde_json::to_string_pretty(&doc)? + "\n")?;
    }
    Ok(())
}
