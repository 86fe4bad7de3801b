//! Env steps per second: search (basic and iris models) on one core, and a VecEnv of 16 stepped
//! on one thread and on two (`VecEnv::with_threads`; the dev machine has 2 cores), beside the
//! same 16 copies stepped one after another (the VecEnv steps its copies in pairs, their vehicle
//! models together).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use scoutflow_env::{Env, LocalOptions, SearchConfig, SearchEnv, VecEnv};
use scoutflow_vehicle::ModelKind;

fn search(model: ModelKind) -> SearchEnv {
    let cfg = SearchConfig {
        local: LocalOptions {
            model,
            ..LocalOptions::default()
        },
        ..SearchConfig::default()
    };
    let Ok(env) = SearchEnv::new(cfg) else {
        panic!("config")
    };
    env
}

/// A fixed, gently turning action: the vehicle flies arcs, collides now and then, resets.
const ACTION: [f32; 3] = [0.05, 0.0, 0.03];

fn bench_single(c: &mut Criterion) {
    let mut g = c.benchmark_group("search_step");
    g.throughput(Throughput::Elements(1));
    for model in [ModelKind::Basic, ModelKind::Iris] {
        let mut env = search(model);
        let mut obs = vec![0.0; env.obs_len()];
        env.reset_into(Some(1), &mut obs).ok();
        g.bench_function(model.name(), |b| {
            b.iter(|| match env.step_into(&ACTION, &mut obs) {
                Ok(out) if !(out.terminated || out.truncated) => {}
                _ => {
                    env.reset_into(None, &mut obs).ok();
                }
            })
        });
    }
    g.finish();
}

fn bench_vec(c: &mut Criterion) {
    const N: usize = 16;
    let mut g = c.benchmark_group("search_vec16_step");
    g.throughput(Throughput::Elements(N as u64));
    // The same 16 copies stepped one after another by `step_into`, as the VecEnv did before it
    // stepped its copies in pairs (`Env::step_many_into`): the pairs' gain, side by side.
    for model in [ModelKind::Basic, ModelKind::Iris] {
        let mut envs: Vec<SearchEnv> = (0..N).map(|_| search(model)).collect();
        let mut obs = vec![0.0; envs[0].obs_len()];
        for (i, env) in envs.iter_mut().enumerate() {
            env.reset_into(Some(1 + i as u64), &mut obs).ok();
        }
        g.bench_function(format!("{}/one-after-another", model.name()), |b| {
            b.iter(|| {
                for env in envs.iter_mut() {
                    match env.step_into(&ACTION, &mut obs) {
                        Ok(out) if !(out.terminated || out.truncated) => {}
                        _ => {
                            env.reset_into(None, &mut obs).ok();
                        }
                    }
                }
            })
        });
    }
    for (model, threads) in [
        (ModelKind::Basic, 1),
        (ModelKind::Basic, 2),
        (ModelKind::Iris, 1),
        (ModelKind::Iris, 2),
    ] {
        let Ok(venv) = VecEnv::new((0..N).map(|_| search(model)).collect()) else {
            panic!("vec env")
        };
        let mut venv = venv.with_threads(threads);
        let mut obs = vec![0.0; N * venv.obs_len()];
        venv.reset_into(Some(1), &mut obs).ok();
        let actions: Vec<f32> = (0..N).flat_map(|_| ACTION).collect();
        let (mut rew, mut term, mut trunc) = (vec![0.0; N], vec![false; N], vec![false; N]);
        g.bench_function(format!("{}/threads-{threads}", model.name()), |b| {
            b.iter(|| venv.step_into(&actions, &mut obs, &mut rew, &mut term, &mut trunc))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_single, bench_vec);
criterion_main!(benches);
