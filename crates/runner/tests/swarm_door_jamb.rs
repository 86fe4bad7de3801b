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
//! (`scoutflow_local_planner::scripted::brake_on_motion`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use scoutflow_local_planner::scripted::{
    ScriptedSearch, ScriptedTransit, TRANSIT_D_SAFE_M_BEFORE_ISSUE_18,
};
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_msg::{BodyVelocity, LocalAction};
use scoutflow_runner::{Kill, MissionConfig, SwarmConfig, run_swarm, run_swarm_observed};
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

/// The old transit (braking judged on its wish alone) until `switch` is set, the new one after;
/// both see every observation, so the one taking over has the same state (yaw filter) as if it
/// had flown all along.
struct Switched {
    old: ScriptedTransit,
    new: ScriptedTransit,
    switch: Arc<AtomicBool>,
}

impl LocalPolicy for Switched {
    fn name(&self) -> String {
        "switched-transit".to_string()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let old = self.old.act(obs, setpoint);
        let new = self.new.act(obs, setpoint);
        if self.switch.load(Ordering::Relaxed) {
            new
        } else {
            old
        }
    }

    fn reset(&mut self) {
        self.old.reset();
        self.new.reset();
    }
}

/// Flies the mission with the old transit until `switch_at_s` (never: `None`), the new one
/// after.
fn fly_switched(switch_at_s: Option<f64>) -> scoutflow_runner::SwarmSummary {
    let cfg = mission();
    let limits = cfg.mission.limits;
    let switch = Arc::new(AtomicBool::new(false));
    let make = || {
        LocalPlanner::new(
            limits,
            Box::new(ScriptedSearch::new(limits)),
            Box::new(Switched {
                old: ScriptedTransit::with_d_safe(limits, TRANSIT_D_SAFE_M_BEFORE_ISSUE_18),
                new: ScriptedTransit::new(limits),
                switch: switch.clone(),
            }),
        )
    };
    run_swarm_observed(&cfg, &make, &mut |t| {
        if switch_at_s.is_some_and(|at| t >= at - 1e-6) {
            switch.store(true, Ordering::Relaxed);
        }
    })
    .unwrap()
}

#[test]
fn from_the_same_state_after_the_turn_around_the_new_transit_keeps_off_the_jamb() {
    // The old transit all mission: vehicle 0 hits door-6's east jamb end at 93.3 s. (Should the
    // mission drift away from this state through a change elsewhere, the first half of this
    // test no longer reproduces it: find the new case in `eval swarm` rather than drop it.)
    let old = fly_switched(None);
    let (at_s, p) = old.per_vehicle[0]
        .collided
        .expect("the old transit reproduces the collision");
    assert!(
        (at_s - 93.3).abs() < 0.06 && (p[0] - 8.53).abs() < 0.02 && (p[1] - 7.80).abs() < 0.02,
        "old transit collided at {at_s} s at {p:?}"
    );
    // The same mission, the new transit from 91.0 s: the transit out of office-6 has just begun
    // (office-6 was declared searched at 90.9 s) and the vehicle still moves north-east at
    // 0.54 m/s; the state until then is the old run's.
    let new = fly_switched(Some(91.0));
    assert!(
        new.per_vehicle[0].collided.is_none(),
        "new transit: {:?}",
        new.per_vehicle[0].collided
    );
    assert!(new.completed, "{}", new.line());
}
