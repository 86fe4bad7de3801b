//! The door table of issue 18 ("doors from 1.0 m"): whole search missions through doors of 1.0
//! to 1.2 m (centred, off-centre, beside a corner, beside an obstacle) and a 1.0 m corridor,
//! clean and noisy, on tuning seeds, for the scripted stack and for the scripted search with a
//! learned transit policy.
//!
//! ```sh
//! cargo run -p scoutflow-eval --example doors -- [SEEDS] [scripted|POLICY.onnx ...]
//! ```
//! (default: 4 seeds, `scripted` and `policies/transit-dart.onnx`). Measured, not asserted;
//! `crates/eval/tests/doors.rs` asserts the scripted rows.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_eval::doors::{door_table, door_table_markdown};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::scripted::ScriptedSearch;
use scoutflow_policy::{OnnxLocalPolicy, Policy};
use scoutflow_vehicle::Limits;

fn main() {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args
        .next()
        .map_or(4, |s| s.parse().expect("SEEDS is a number"));
    let mut stacks: Vec<String> = args.collect();
    if stacks.is_empty() {
        stacks = vec![
            "scripted".to_string(),
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../policies/transit-dart.onnx"
            )
            .to_string(),
        ];
    }
    let limits = Limits::default();
    for stack in stacks {
        let (name, rows) = if stack == "scripted" {
            let make = || Ok(LocalPlanner::scripted(limits));
            ("scripted".to_string(), door_table(seeds, &make, "scripted"))
        } else {
            let policy = Policy::load(std::path::Path::new(&stack)).expect("a transit policy");
            let name = policy.name().to_string();
            let make = || {
                let onnx = OnnxLocalPolicy::new(policy.clone()).map_err(|e| e.to_string())?;
                Ok(LocalPlanner::new(
                    limits,
                    Box::new(ScriptedSearch::new(limits)),
                    Box::new(onnx),
                ))
            };
            let rows = door_table(seeds, &make, &name);
            (name, rows)
        };
        match rows {
            Ok(rows) => print!("{}", door_table_markdown(&name, &rows)),
            Err(e) => eprintln!("{name}: {e}"),
        }
    }
}
