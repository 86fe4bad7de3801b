//! `scoutflow eval --write-sidecars`: each policy's figures into its sidecar's `evaluation`
//! (SPEC.md "Policies": the sidecar states "the evaluation figures"), so that a sidecar says
//! how good its policy is: the command, the seed block, the figures with their 95 % intervals,
//! the CPU they were measured on and the inference engine.
//!
//! `evaluation` is an object keyed by what was measured (`case1 view 1.0 m`, `case1 view 1.0 m
//! +guard`, `case2`, `case2 +guard`); a new run of the same measurement replaces its entry and
//! leaves the others. Only the `evaluation` field of the sidecar changes (its other fields are
//! written back as they were read; the ONNX file and its sha256 are untouched).

use std::path::Path;

use anyhow::Context;
use scoutflow_eval::{Case1Report, Case2Report};
use scoutflow_policy::Policy;
use serde_json::{Value, json};

/// The CPU this process runs on, as the operating system names it.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| format!("unknown ({})", std::env::consts::ARCH))
}

/// The command line of this process, as a person would type it.
pub fn command_line() -> String {
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = "scoutflow".to_string();
    }
    args.join(" ")
}

fn seed_block(first: u64) -> &'static str {
    if scoutflow_runner::seeds::is_evaluation_seed(first) {
        "evaluation"
    } else {
        "tuning (not held out)"
    }
}

/// Writes case 1's rows of every policy in `policies` into its sidecar.
pub fn write_case1(report: &Case1Report, policies: &[Policy]) -> anyhow::Result<usize> {
    let mut written = 0;
    for p in policies {
        for guard in [false, true] {
            let name = if guard {
                format!("{}+guard", p.name())
            } else {
                p.name().to_string()
            };
            let rows: Vec<Value> = report
                .rows
                .iter()
                .filter(|r| r.policy == name)
                .map(|r| {
                    json!({
                        "environment": r.environment,
                        "pose": r.pose,
                        "trials": r.trials,
                        "true_area_pct": {"mean": r.area_ci.mean, "lo": r.area_ci.lo, "hi": r.area_ci.hi},
                        "collided": {"k": r.collision_rate.k, "n": r.collision_rate.n, "lo": r.collision_rate.lo, "hi": r.collision_rate.hi},
                        "time_to_90_s": {"mean": r.time_to_90_ci.mean, "lo": r.time_to_90_ci.lo, "hi": r.time_to_90_ci.hi, "reached": r.reached_90},
                        "bound_90_s": r.bound_90_s,
                        "failed": r.failed,
                        "stack": r.stack,
                    })
                })
                .collect();
            let Some(first) = report.rows.iter().find(|r| r.policy == name) else {
                continue;
            };
            let key = format!(
                "case1 view {:.1} m{}",
                first.view_radius_m,
                if guard { " +guard" } else { "" }
            );
            let entry = json!({
                "command": command_line(),
                "seeds": first.seeds,
                "seed_block": seed_block(first.seeds[0]),
                "model": report.model,
                "cpu": cpu_model(),
                "inference": p.inference().to_string(),
                "rows": rows,
            });
            write_entry(p.onnx_path(), &key, entry)?;
            written += 1;
        }
    }
    Ok(written)
}

/// Writes case 2's rows of every policy in `policies` into its sidecar.
pub fn write_case2(
    report: &Case2Report,
    policies: &[Policy],
    first_seed: u64,
) -> anyhow::Result<usize> {
    let mut written = 0;
    for p in policies {
        for guard in [false, true] {
            let name = if guard {
                format!("{}+guard", p.name())
            } else {
                p.name().to_string()
            };
            let rows: Vec<Value> = report
                .rows
                .iter()
                .filter(|r| r.policy == name)
                .map(|r| {
                    json!({
                        "pose": r.pose,
                        "trials": r.trials,
                        "reached": {"k": r.reached_rate.k, "n": r.reached_rate.n, "lo": r.reached_rate.lo, "hi": r.reached_rate.hi},
                        "collisions": r.collisions,
                        "time_s": {"mean": r.time_ci.mean, "lo": r.time_ci.lo, "hi": r.time_ci.hi},
                        "mean_bound_s": r.mean_bound_s,
                        "time_over_bound": r.mean_ratio,
                        "failed": r.failed,
                        "stack": r.stack,
                    })
                })
                .collect();
            if rows.is_empty() {
                continue;
            }
            let key = format!("case2{}", if guard { " +guard" } else { "" });
            let entry = json!({
                "command": command_line(),
                "first_seed": first_seed,
                "seed_block": seed_block(first_seed),
                "model": report.model,
                "cpu": cpu_model(),
                "inference": p.inference().to_string(),
                "rows": rows,
            });
            write_entry(p.onnx_path(), &key, entry)?;
            written += 1;
        }
    }
    Ok(written)
}

/// Replaces `evaluation[key]` of the sidecar beside `onnx` with `entry`.
fn write_entry(onnx: &Path, key: &str, entry: Value) -> anyhow::Result<()> {
    let path = scoutflow_policy::sidecar_path(onnx);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut v: Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let obj = v
        .as_object_mut()
        .with_context(|| format!("{}: not a JSON object", path.display()))?;
    let eval = obj.entry("evaluation").or_insert(Value::Null);
    if !eval.is_object() {
        *eval = Value::Object(serde_json::Map::new());
    }
    if let Some(map) = eval.as_object_mut() {
        map.insert(key.to_string(), entry);
    }
    let mut out = serde_json::to_string_pretty(&v)?;
    out.push('\n');
    std::fs::write(&path, out).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
