//! Soak: a one-hour simulated swarm mission in lockstep (four vehicles patrol the four-room
//! world, round after round, until the hour is up) must not grow: the process's resident memory
//! at the end stays within 10 % of what it was after the first simulated minute (issue 6).
//! Run alone (`cargo test -p scoutflow-runner --test soak -- --nocapture`) to see the figures.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_local_planner::LocalPlanner;
use scoutflow_runner::{MissionConfig, SwarmConfig, run_swarm_observed};
use scoutflow_vehicle::PoseNoise;

/// Resident set size of this process, bytes (Linux `/proc/self/statm`, second field, pages).
fn rss_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

#[test]
fn a_one_hour_patrol_does_not_grow() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../maps/case3-four-rooms.yaml"
    );
    let map = scoutflow_map::load_map(std::path::Path::new(path)).unwrap();
    let mut m = MissionConfig::new(map);
    m.seed = 11;
    m.noise = PoseNoise::default();
    m.time_limit_s = 3600.0;
    let limits = m.limits;
    let mut cfg = SwarmConfig::new(m, 4);
    cfg.rounds = u32::MAX;
    let start = rss_bytes();
    let mut after_minute = None;
    let mut samples = Vec::new();
    let summary = run_swarm_observed(&cfg, &|| LocalPlanner::scripted(limits), &mut |t| {
        let s = t.round() as u64;
        if s == 60 {
            after_minute = Some(rss_bytes());
        }
        if s.is_multiple_of(600) {
            samples.push((s, rss_bytes()));
        }
    })
    .unwrap();
    let end = rss_bytes();
    let after_minute = after_minute.unwrap();
    let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
    eprintln!(
        "soak: {:.0} s simulated in {:.1} s wall ({:.0}x), {} rounds, {} + {} collisions; RSS start {:.1} MiB, after 60 s {:.1} MiB, end {:.1} MiB ({:+.1} %); every 600 s: {}",
        summary.sim_time_s,
        summary.wall_time_s,
        summary.realtime_factor,
        summary.rounds_completed,
        summary.collisions_static,
        summary.collisions_vehicle,
        mib(start),
        mib(after_minute),
        mib(end),
        100.0 * (end as f64 / after_minute as f64 - 1.0),
        samples
            .iter()
            .map(|(s, b)| format!("{s} s {:.1}", mib(*b)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    assert!(
        summary.sim_time_s >= 3599.0,
        "the patrol ran the hour: {}",
        summary.sim_time_s
    );
    assert!(
        summary.rounds_completed >= 10,
        "the swarm kept searching, round after round: {} rounds",
        summary.rounds_completed
    );
    assert_eq!(summary.collisions_static + summary.collisions_vehicle, 0);
    assert!(
        end as f64 <= 1.10 * after_minute as f64,
        "memory grew: {:.1} MiB after the first minute, {:.1} MiB at the end",
        mib(after_minute),
        mib(end)
    );
}
