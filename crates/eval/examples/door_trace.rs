//! Debug helper (issue 18): one door mission with the scripted stack, the last samples before
//! its end with the true clearance, mode, and velocity and setpoint in the world frame.
//!
//! `cargo run -p scoutflow-eval --example door_trace -- PLACE WIDTH SEED [noisy|clean] [LAST]
//! [transit]` (PLACE: centred, off-centre, corner, obstacle, corridor; `transit`: fly from the
//! start to the last room instead of searching every room)
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_eval::doors::{DoorPlace, door_map};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_runner::{MissionConfig, TraceRecord, read_trace, run_mission_with};
use scoutflow_vehicle::{Limits, PoseNoise};
use scoutflow_world::World;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let place = DoorPlace::ALL
        .into_iter()
        .find(|p| p.as_str() == a[0])
        .expect("a place");
    let width: f64 = a[1].parse().unwrap();
    let seed: u64 = a[2].parse().unwrap();
    let noisy = a.get(3).is_some_and(|s| s == "noisy");
    let last: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(60);
    let map = door_map(width, place).unwrap();
    let mut cfg = MissionConfig::new(map.clone());
    cfg.noise = PoseNoise::when(noisy);
    cfg.seed = seed;
    cfg.time_limit_s = 600.0;
    cfg.start_pose = scoutflow_eval::draw_start(&map, 0, seed, 1.0).ok();
    if a.get(5).is_some_and(|s| s == "transit") {
        cfg.goal = scoutflow_runner::Goal::TransitTo(map.rooms.len() - 1);
    }
    let mut trace = Vec::new();
    let s = run_mission_with(
        &cfg,
        LocalPlanner::scripted(Limits::default()),
        "scripted",
        Some(&mut trace),
    )
    .unwrap();
    println!("{}", s.line());
    let recs = read_trace(trace.as_slice()).unwrap();
    let world = World::new(map, cfg.world);
    let n = recs.len();
    for r in recs.iter().skip(n.saturating_sub(last)) {
        match r {
            TraceRecord::Sample(s) => {
                let (sn, cs) = s.pose[2].sin_cos();
                let w = |b: [f64; 3]| [b[0] * cs - b[1] * sn, b[0] * sn + b[1] * cs];
                let v = w(s.vel);
                let sp = w(s.sp);
                println!(
                    "t {:6.2} m{} pos ({:5.2},{:5.2}) est ({:5.2},{:5.2}) clear {:5.3} vel_w ({:5.2},{:5.2}) sp_w ({:5.2},{:5.2})",
                    s.t,
                    s.mode,
                    s.pose[0],
                    s.pose[1],
                    s.est[0],
                    s.est[1],
                    world.clearance_m([s.pose[0], s.pose[1]]),
                    v[0],
                    v[1],
                    sp[0],
                    sp[1]
                )
            }
            other => println!("{other:?}"),
        }
    }
}
