//! A fixed workload for profilers (callgrind, perf): `N` steps of one search env, resetting at
//! each episode's end, with the criterion bench's action; or, with `vec`, a VecEnv of 16 on one
//! thread and on two in alternating bursts (robust to a machine whose other core comes and
//! goes: the median of each and of their ratio).
//!
//! ```sh
//! cargo build --release -p scoutflow-env --example step_profile
//! valgrind --tool=callgrind target/release/examples/step_profile iris 20000
//! target/release/examples/step_profile vec iris 20
//! ```

use scoutflow_env::{Env, LocalOptions, SearchConfig, SearchEnv, VecEnv};
use scoutflow_vehicle::ModelKind;

fn model(name: Option<&str>) -> ModelKind {
    match name {
        Some("basic") => ModelKind::Basic,
        Some("approximate") => ModelKind::Approximate,
        _ => ModelKind::Iris,
    }
}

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

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Alternating bursts of about 0.25 s of a VecEnv of 16 on 1 and on 2 threads.
fn vec_scaling(model: ModelKind, rounds: usize) {
    const N: usize = 16;
    let make = |threads| {
        let Ok(v) = VecEnv::new((0..N).map(|_| search(model)).collect()) else {
            panic!("vec env")
        };
        v.with_threads(threads)
    };
    let mut venvs = [make(1), make(2)];
    let mut obs = vec![0.0; N * venvs[0].obs_len()];
    for v in &mut venvs {
        v.reset_into(Some(1), &mut obs).ok();
    }
    let actions: Vec<f32> = (0..N).flat_map(|_| [0.05, 0.0, 0.03]).collect();
    let (mut rew, mut term, mut trunc) = (vec![0.0; N], vec![false; N], vec![false; N]);
    let mut rates = [Vec::new(), Vec::new()];
    let mut ratios = Vec::new();
    for _ in 0..rounds {
        let mut r = [0.0; 2];
        for (k, v) in venvs.iter_mut().enumerate() {
            let t = std::time::Instant::now();
            let mut steps = 0;
            while t.elapsed().as_secs_f64() < 0.25 {
                v.step_into(&actions, &mut obs, &mut rew, &mut term, &mut trunc)
                    .ok();
                steps += N;
            }
            r[k] = steps as f64 / t.elapsed().as_secs_f64();
            rates[k].push(r[k]);
        }
        ratios.push(r[1] / r[0]);
    }
    println!(
        "VecEnv of {N} {}: 1 thread {:.0} steps/s, 2 threads {:.0} steps/s (medians of {rounds}), ratio {:.2}x (median of each round's)",
        model.name(),
        median(&mut rates[0]),
        median(&mut rates[1]),
        median(&mut ratios)
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let first = args.next();
    if first.as_deref() == Some("vec") {
        let m = model(args.next().as_deref());
        let rounds = args.next().and_then(|s| s.parse().ok()).unwrap_or(20);
        vec_scaling(m, rounds);
        return;
    }
    let model = model(first.as_deref());
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let mut env = search(model);
    let mut obs = vec![0.0; env.obs_len()];
    env.reset_into(Some(1), &mut obs).ok();
    let (mut resets, mut reward) = (0usize, 0.0f64);
    let t = std::time::Instant::now();
    for _ in 0..steps {
        match env.step_into(&[0.05, 0.0, 0.03], &mut obs) {
            Ok(out) if !(out.terminated || out.truncated) => reward += f64::from(out.reward),
            _ => {
                resets += 1;
                env.reset_into(None, &mut obs).ok();
            }
        }
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{} steps of {}: {resets} resets, reward {reward}, {:.2} us/step",
        steps,
        model.name(),
        1e6 * s / steps as f64
    );
}
