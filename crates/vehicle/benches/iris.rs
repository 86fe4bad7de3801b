//! The iris model's step (0.05 s, 50 substeps of 1 ms): 16 models stepped one after another
//! against the same 16 in `IrisModel::step_many` calls of 2, 4 and 16, which interleave their substeps
//! (same bits; `tests/models.rs` checks it).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_vehicle::{IrisModel, VehicleState};

const N: usize = 16;
const DT_S: f64 = 0.05;

fn fleet() -> (Vec<IrisModel>, Vec<VehicleState>, Vec<BodyVelocity>) {
    let models = vec![IrisModel::default(); N];
    let states = (0..N)
        .map(|i| VehicleState {
            pose: Pose2::new(i as f64, 0.0, 0.1 * i as f64),
            vel: BodyVelocity::default(),
        })
        .collect();
    let sps = (0..N)
        .map(|i| BodyVelocity::new(0.5 - 0.05 * i as f64, 0.02 * i as f64, 0.1))
        .collect();
    (models, states, sps)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("iris_step16");
    g.throughput(Throughput::Elements(N as u64));
    let (mut models, mut states, sps) = fleet();
    g.bench_function("one-after-another", |b| {
        b.iter(|| {
            for ((m, s), sp) in models.iter_mut().zip(&mut states).zip(&sps) {
                m.step(s, *sp, DT_S);
            }
        })
    });
    for group in [2, 4, 16] {
        let (mut models, mut states, sps) = fleet();
        g.bench_function(format!("step_many/{group}"), |b| {
            b.iter(|| {
                for ((m, s), sp) in models
                    .chunks_mut(group)
                    .zip(states.chunks_mut(group))
                    .zip(sps.chunks(group))
                {
                    let mut batch: Vec<_> = m
                        .iter_mut()
                        .zip(s.iter_mut())
                        .zip(sp)
                        .map(|((m, s), sp)| (m, s, *sp))
                        .collect();
                    IrisModel::step_many(&mut batch, DT_S);
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
