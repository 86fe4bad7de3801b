//! The door table of issue 18 ("doors from 1.0 m"): whole search missions through doors of 1.0
//! to 1.2 m (centred, off-centre, beside a corner, beside an obstacle) and a 1.0 m corridor,
//! clean and noisy, on tuning seeds, for the scripted stack and for the scripted search with a
//! learned transit policy.
//!
//! ```sh
//! cargo run -p scoutflow-eval --example doors -- [SEEDS] [scripted|POLICY.onnx[+guard] ...]
//! ```
//! (default: 4 seeds, `scripted`, `policies/transit-dart.onnx` and the same with collision
//! prevention, `+guard`). Measured, not asserted; `crates/eval/tests/doors.rs` asserts the
//! scripted rows.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_eval::doors::{door_table, door_table_markdown};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::guard::GuardConfig;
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
        let dart = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../policies/transit-dart.onnx"
        );
        stacks = vec![
            "scripted".to_string(),
            dart.to_string(),
            format!("{dart}+guard"),
        ];
    }
    let limits = Limits::default();
    for stack in stacks {
        let (name, rows) = if stack == "scripted" {
            let make = || Ok(LocalPlanner::scripted(limits));
            ("scripted".to_string(), door_table(seeds, &make, "scripted"))
        } else {
            let (file, guard) = match stack.strip_suffix("+guard") {
                Some(file) => (file, true),
                None => (stack.as_str(), false),
            };
            let policy = Policy::load(std::path::Path::new(file)).expect("a transit policy");
            let name = format!("{}{}", policy.name(), if guard { "+guard" } else { "" });
            let make = || {
                let onnx = OnnxLocalPolicy::new(policy.clone()).map_err(|e| e.to_string())?;
                let mut lp = LocalPlanner::new(
                    limits,
                    Box::new(ScriptedSearch::new(limits)),
                    Box::new(onnx),
                );
                if guard {
                    lp.set_guard(Some(GuardConfig::default()));
                }
                Ok(lp)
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
