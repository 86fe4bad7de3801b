//! One whole mission of the in-process runner: the four-room world (Case 3a), scripted planner,
//! iris model, clean pose. Sim seconds per wall second = the mission's sim time (printed once)
//! divided by the time criterion reports.

use criterion::{Criterion, criterion_group, criterion_main};
use scoutflow_runner::{MissionConfig, run_mission};

fn mission(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../maps/case3-four-rooms.yaml"
    );
    let Ok(map) = scoutflow_map::load_map(std::path::Path::new(path)) else {
        eprintln!("cannot load {path}");
        return;
    };
    let cfg = MissionConfig::new(map);
    if let Ok(s) = run_mission(&cfg, None) {
        eprintln!(
            "four-room mission: {:.1} s simulated, completed {}",
            s.sim_time_s, s.completed
        );
    }
    let mut g = c.benchmark_group("mission");
    g.sample_size(10);
    g.bench_function("case3-four-rooms scripted iris", |b| {
        b.iter(|| run_mission(&cfg, None))
    });
    g.finish();
}

criterion_group!(benches, mission);
criterion_main!(benches);
