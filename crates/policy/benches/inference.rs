//! Inference cost per action, tract and the exact path side by side, batch 1 and batch 64, on
//! the shipped shapes (TRPO 47-32-32-3, DART 47-256-256-3, the periodic-feature 191-256-256-3
//! search and 50-256-256-3 transit nets, the global 14-8-8-4) and the two test fixtures.
//!
//! ```text
//! cargo bench -p scoutflow-policy --bench inference            # the table
//! cargo bench -p scoutflow-policy --bench inference -- dart    # rows whose name holds "dart"
//! ```
//!
//! Each cell is the median of 21 samples of at least 5 ms each, measured in a process of its
//! own (this binary runs itself once per cell): tract's AVX-512 kernels leave the upper halves
//! of the vector registers dirty (no `vzeroupper`), and SSE code that runs after them in the
//! same process, ours included, is then several times slower. The last column measures the
//! exact path in a process where a tract plan was built and run first, as a policy that falls
//! back to tract would cause. Without `--bench` (as `cargo test --all-targets` runs it) each
//! case runs once in this process, a smoke test.

use std::hint::black_box;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use scoutflow_policy::{Inference, Policy};

const SAMPLES: usize = 21;
const SAMPLE_TIME: Duration = Duration::from_millis(5);

/// The policies measured: name, directory (from this crate), shape.
const CASES: [(&str, &str, &str); 7] = [
    ("search-basic-general", "../../policies", "TRPO 47-32-32-3"),
    ("search-iris-dart", "../../policies", "DART 47-256-256-3"),
    (
        "search-iris-cover",
        "../../policies",
        "periodic 191-256-256-3",
    ),
    ("transit-dart", "../../policies", "periodic 50-256-256-3"),
    ("global-4room", "../../policies", "global 14-8-8-4"),
    (
        "search-mlp-torch",
        "../../tests/policies",
        "fixture 47-32-32-3",
    ),
    ("search-linear-rust", "../../tests/policies", "fixture 47-3"),
];

fn load(dir: &str, name: &str, inference: Inference) -> Policy {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(dir)
        .join(format!("{name}.onnx"));
    match Policy::load_with(path, inference) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn observations(batch: usize, len: usize) -> Vec<f32> {
    (0..batch * len)
        .map(|i| ((i * 37) % 600) as f32 / 100.0)
        .collect()
}

/// Median nanoseconds per call of `f`: calls doubled until a sample takes [`SAMPLE_TIME`],
/// then [`SAMPLES`] samples.
fn measure(f: &mut dyn FnMut()) -> f64 {
    let mut iters = 1u64;
    loop {
        let start = Instant::now();
        for _ in 0..iters {
            f();
        }
        if start.elapsed() >= SAMPLE_TIME || iters >= 1 << 30 {
            break;
        }
        iters *= 2;
    }
    let mut samples: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..iters {
                f();
            }
            start.elapsed().as_nanos() as f64 / iters as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[SAMPLES / 2]
}

/// One cell, in this process: `mode` is `tract`, `exact` or `exact-after-tract`.
fn child(mode: &str, case: &str, batch: usize) -> f64 {
    let Some((name, dir, _)) = CASES.iter().find(|c| c.0 == case) else {
        panic!("no case {case}");
    };
    let engine = if mode == "tract" {
        Inference::Tract
    } else {
        Inference::Exact
    };
    let policy = load(dir, name, engine);
    let obs = observations(batch, policy.input_size());
    if mode == "exact-after-tract" {
        let tract = load(dir, name, Inference::Tract);
        let _ = black_box(tract.act_batch(&obs, batch));
    }
    measure(&mut || {
        let _ = black_box(policy.act_batch(black_box(&obs), batch));
    })
}

/// Runs one cell in a fresh process of this binary; NaN when it fails.
fn cell(mode: &str, case: &str, batch: usize) -> f64 {
    let Ok(exe) = std::env::current_exe() else {
        return f64::NAN;
    };
    let out = Command::new(exe)
        .args(["--child", mode, case, &batch.to_string()])
        .output();
    match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .trim()
            .parse()
            .unwrap_or(f64::NAN),
        Ok(o) => {
            eprintln!("{mode} {case}: {}", String::from_utf8_lossy(&o.stderr));
            f64::NAN
        }
        Err(e) => {
            eprintln!("{mode} {case}: {e}");
            f64::NAN
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, mode, case, batch] = args.as_slice()
        && flag == "--child"
    {
        let batch = batch.parse().unwrap_or(1);
        println!("{}", child(mode, case, batch));
        return;
    }
    let bench = args.iter().any(|a| a == "--bench");
    let filter: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    if bench {
        println!(
            "{:22} {:24} {:>5} {:>12} {:>12} {:>8} {:>14}",
            "policy",
            "shape",
            "batch",
            "tract us/act",
            "exact us/act",
            "speedup",
            "exact, tract ran"
        );
    }
    for (name, dir, shape) in CASES {
        if !filter.is_empty() && !filter.iter().any(|f| name.contains(f.as_str())) {
            continue;
        }
        for batch in [1usize, 64] {
            if !bench {
                for engine in [Inference::Tract, Inference::Exact] {
                    let p = load(dir, name, engine);
                    let obs = observations(batch, p.input_size());
                    assert!(p.act_batch(&obs, batch).is_ok(), "{name} {engine}");
                }
                continue;
            }
            let t = cell("tract", name, batch);
            let e = cell("exact", name, batch);
            let mixed = cell("exact-after-tract", name, batch);
            let per = |ns: f64| ns / batch as f64 / 1000.0;
            println!(
                "{name:22} {shape:24} {batch:>5} {:>12.2} {:>12.2} {:>7.2}x {:>14.2}",
                per(t),
                per(e),
                t / e,
                per(mixed)
            );
        }
    }
}
