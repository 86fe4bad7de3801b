//! The collision-prevention filter in the case 1 protocol: a planner that flies straight at
//! full speed crashes into the walls without it and never with it.
//!
//! (With the guard it stays pinned where the wall stopped it, so its search is given up as
//! stalled `STALL_S` after its last new cell.)
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use scoutflow_eval::{Case1Options, Contender, eval_case1};
use scoutflow_local_planner::guard::GuardConfig;
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::RoomKind;
use scoutflow_msg::{BodyVelocity, LocalAction};
use scoutflow_vehicle::Limits;

/// Full speed ahead and a little to the left, never turning: it meets a wall within 30 s.
struct Reckless;

impl LocalPolicy for Reckless {
    fn name(&self) -> String {
        "reckless".into()
    }
    fn act(&mut self, _obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        LocalAction {
            dvx_mps: 0.25,
            dvy_mps: 0.05,
            dyaw_rate_radps: (-setpoint.yaw_rate_radps) as f32,
        }
    }
}

fn reckless() -> Contender {
    Contender {
        name: "reckless".into(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle],
        make: Box::new(|| {
            let limits = Limits::default();
            Ok(LocalPlanner::new(
                limits,
                Box::new(Reckless),
                Box::new(ScriptedTransit::new(limits)),
            ))
        }),
    }
}

#[test]
fn the_guard_keeps_a_reckless_planner_off_the_walls() {
    let opts = Case1Options {
        trials: 4,
        time_limit_s: 60.0,
        maps_dir: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../maps"),
        ..Case1Options::default()
    };
    let contenders = [reckless(), reckless().guarded(GuardConfig::default())];
    let report = eval_case1(&contenders, &opts, &mut |_| {}).unwrap();
    assert_eq!(report.rows.len(), 2 * 2 * 2);
    for row in &report.rows {
        let guarded = row.policy == "reckless+guard";
        assert!(guarded || row.policy == "reckless", "{}", row.policy);
        if guarded {
            // Pinned against a wall by the guard, it gains no cell: the trial ends at the
            // time limit or when the search is given up as stalled (scoutflow_runner::stuck),
            // never by a collision, and never before the unguarded planner's crash.
            assert_eq!(row.collisions, 0, "{row:?}");
            assert!(
                row.mean_time_s >= scoutflow_runner::stuck::STALL_S,
                "a guarded trial ended early: {row:?}"
            );
        } else {
            assert_eq!(row.collisions, row.trials, "{row:?}");
            assert!(row.mean_time_s < 30.0, "{row:?}");
        }
    }
}
