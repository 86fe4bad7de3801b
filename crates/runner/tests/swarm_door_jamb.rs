//! Issue 17, item 8: the one collision of `scoutflow eval swarm` (700 noisy missions): office-8,
//! two vehicles, seed 1070015, vehicle 1 lost at 52 s. Vehicle 0 searched office-6 for half a
//! second (vehicle 1's cells had taken it near the threshold), turned back out through door-6 on
//! a transit, drifted east while its velocity loop reversed the search's north-east motion, and
//! ran south into the east jamb's end at (8.75, 7.55) at 93.3 s: the transit's avoidance capped
//! its wish at the braking curve while the lagging vehicle closed on the jamb end faster than
//! that curve from 0.9 m on, and never slowed enough (pose noise let one scan in two see the end
//! 0.1 to 0.2 m farther than it was).
//!
//! The transit now brakes on its measured motion as well
//! (`scoutflow_local_planner::scripted::brake_on_motion`; its unit test
//! `braking_on_motion_brakes_below_the_curve_when_the_vehicle_lags`).
//!
//! Issue 18 re-planned the transit paths (with the vehicle's real clearance, straight through
//! each door along its normal), so this mission no longer reaches that state: the second test
//! here, which flew the old transit until 91.0 s to reproduce the collision, lost its
//! collision. Looking for a new case as it asked, the old transit (0.55 m, braking on its wish
//! alone) flew 580 noisy swarm missions on the evaluation seeds from 1,070,000 with the new
//! paths (office-8 with 2 vehicles, with and without vehicle 1 lost at 52 s, seeds to
//! 1,070,189; office-8 and case3-four-rooms with 4, seeds to 1,070,039; floor-12 with 4, to
//! 1,070,019; case3-hall with 2, to 1,070,039) without a collision, so there is none to keep.
//! The mission itself stays: the new transit must fly it without collision.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_local_planner::LocalPlanner;
use scoutflow_runner::{Kill, MissionConfig, SwarmConfig, run_swarm};
use scoutflow_vehicle::PoseNoise;

/// `scoutflow run --map maps/office-8.yaml --vehicles 2 --noisy --seed 1070015 --kill 1@52.0`.
fn mission() -> SwarmConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../maps/office-8.yaml");
    let map = scoutflow_map::load_map(std::path::Path::new(path)).unwrap();
    let mut m = MissionConfig::new(map);
    m.noise = PoseNoise::when(true);
    m.seed = 1_070_015;
    let mut cfg = SwarmConfig::new(m, 2);
    cfg.kill = Some(Kill {
        vehicle: 1,
        at_s: 52.0,
    });
    cfg
}

#[test]
fn office8_seed_1070015_vehicle_lost_at_52_s_flies_without_collision() {
    let cfg = mission();
    let limits = cfg.mission.limits;
    let s = run_swarm(&cfg, &|| LocalPlanner::scripted(limits)).unwrap();
    assert_eq!(
        s.collisions_static + s.collisions_vehicle,
        0,
        "{}\n{:?}",
        s.line(),
        s.per_vehicle.iter().map(|v| v.collided).collect::<Vec<_>>()
    );
    assert!(s.completed, "{}", s.line());
}
