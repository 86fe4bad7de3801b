//! A fixed workload for profilers (callgrind, perf): `N` steps of one search env, resetting at
//! each episode's end, with the criterion bench's action.
//!
//! ```sh
//! cargo build --release -p scoutflow-env --example step_profile
//! valgrind --tool=callgrind target/release/examples/step_profile iris 20000
//! ```

use scoutflow_env::{Env, LocalOptions, SearchConfig, SearchEnv};
use scoutflow_vehicle::ModelKind;

fn main() {
    let mut args = std::env::args().skip(1);
    let model = match args.next().as_deref() {
        Some("basic") => ModelKind::Basic,
        Some("approximate") => ModelKind::Approximate,
        _ => ModelKind::Iris,
    };
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let cfg = SearchConfig {
        local: LocalOptions {
            model,
            ..LocalOptions::default()
        },
        ..SearchConfig::default()
    };
    let Ok(mut env) = SearchEnv::new(cfg) else {
        panic!("config")
    };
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
