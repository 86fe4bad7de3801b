//! Loads policy files with the Rust runtime and says whether they are usable (CI's smoke check).
//!
//! ```text
//! cargo run -p scoutflow-policy --example check_policy -- POLICY.onnx [MORE.onnx ...]
//! ```
//!
//! For each file: [`Policy::load`] (sidecar beside it, sha256, graph shapes), then one action on
//! an all-zero observation. Prints name, kind, the engine (`exact`, or `tract` for a graph the
//! deterministic path cannot run), input and output sizes and that action; for a
//! local policy it also checks the action lies in the sidecar's bounds. Exits 1 when any file
//! is refused (the reason is printed), 2 on a usage error.

use std::path::Path;
use std::process::ExitCode;

use scoutflow_policy::Policy;

/// Loads one policy and runs it on a zero observation; the message says what was refused.
fn check(path: &Path) -> Result<String, String> {
    let policy = Policy::load(path).map_err(|e| e.to_string())?;
    let obs = vec![0.0f32; policy.input_size()];
    let out = policy.act(&obs).map_err(|e| e.to_string())?;
    let output = &policy.sidecar().output;
    if let (Some(low), Some(high)) = (output.low, output.high) {
        // The sidecar's bounds are f64 in the file; the graph computes in f32.
        let (low, high) = (low as f32, high as f32);
        if let Some(v) = out.iter().find(|v| **v < low || **v > high) {
            return Err(format!(
                "policy {}: action value {v} on a zero observation is outside the \
                 sidecar's bounds [{low}, {high}]",
                path.display()
            ));
        }
    }
    let values: Vec<String> = out.iter().map(|v| format!("{v:.6}")).collect();
    Ok(format!(
        "ok {}: name {}, kind {}, inference {}, input {} [{}], output {} [{}]; {} on a zero observation: [{}]",
        path.display(),
        policy.name(),
        policy.kind().as_str(),
        policy.inference(),
        policy.sidecar().input.name,
        policy.input_size(),
        output.name,
        policy.output_size(),
        output.name,
        values.join(", ")
    ))
}

fn main() -> ExitCode {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() || paths.iter().any(|p| p == "-h" || p == "--help") {
        eprintln!(
            "usage: check_policy POLICY.onnx [MORE.onnx ...] (the sidecar is NAME.json beside each)"
        );
        return ExitCode::from(2);
    }
    let mut refused = 0usize;
    for p in &paths {
        match check(Path::new(p)) {
            Ok(line) => println!("{line}"),
            Err(reason) => {
                eprintln!("refused: {reason}");
                refused += 1;
            }
        }
    }
    if refused > 0 {
        eprintln!("{refused} of {} policies refused", paths.len());
        return ExitCode::FAILURE;
    }
    println!("{} policies load and act", paths.len());
    ExitCode::SUCCESS
}
