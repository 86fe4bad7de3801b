//! Inference latency of a policy: batch 1 and batch 64, on the torch-exported 47-32-32-3 MLP
//! fixture, the Rust-written 47-3 linear fixture, and the shipped policies of the three network
//! sizes (TRPO 47-32-32-3, DART 47-256-256-3, the global 14-8-8-4).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use scoutflow_policy::Policy;

fn fixture(name: &str) -> Policy {
    load("../../tests/policies", name)
}

fn load(dir: &str, name: &str) -> Policy {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    match Policy::load(dir.join(format!("{name}.onnx"))) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn observations(batch: usize, len: usize) -> Vec<f32> {
    (0..batch * len)
        .map(|i| ((i * 37) % 600) as f32 / 100.0)
        .collect()
}

fn bench_inference(c: &mut Criterion) {
    let shipped = [
        "search-basic-general",
        "search-iris-dart",
        "search-iris-lanes",
        "global-4room",
    ];
    let policies = ["search-mlp-torch", "search-linear-rust"]
        .into_iter()
        .map(|n| (n, fixture(n)))
        .chain(shipped.into_iter().map(|n| (n, load("../../policies", n))));
    for (name, policy) in policies {
        let len = policy.input_size();
        let one = observations(1, len);
        let many = observations(64, len);
        c.bench_function(&format!("{name}/batch1"), |b| {
            b.iter(|| policy.act(black_box(&one)))
        });
        c.bench_function(&format!("{name}/batch64"), |b| {
            b.iter(|| policy.act_batch(black_box(&many), 64))
        });
    }
}

criterion_group!(benches, bench_inference);
criterion_main!(benches);
