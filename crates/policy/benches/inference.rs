//! Inference latency of a policy: batch 1 and batch 64, on the torch-exported 47-32-32-3 MLP
//! fixture and on the Rust-written 47-3 linear fixture.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use scoutflow_policy::Policy;

fn fixture(name: &str) -> Policy {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/policies");
    match Policy::load(dir.join(format!("{name}.onnx"))) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn observations(batch: usize) -> Vec<f32> {
    (0..batch * 47)
        .map(|i| ((i * 37) % 600) as f32 / 100.0)
        .collect()
}

fn bench_inference(c: &mut Criterion) {
    for name in ["search-mlp-torch", "search-linear-rust"] {
        let policy = fixture(name);
        let one = observations(1);
        let many = observations(64);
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
