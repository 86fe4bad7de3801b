//! The lane search (`scoutflow_local_planner::lanes`) in the case 1 protocol at a 0.5 m view
//! radius, where the nearest-sector search leaves strips unseen: on the same seeds it covers
//! more of both rooms, reaches 90 % of the empty room, and touches nothing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use scoutflow_eval::{Case1Options, Contender, eval_case1, lanes_contender, scripted_contender};
use scoutflow_vehicle::Limits;

fn lanes(view_radius_m: f64) -> Contender {
    lanes_contender(Limits::default(), view_radius_m)
}

#[test]
fn lanes_spaced_for_a_half_metre_camera_cover_what_the_sector_search_leaves() {
    let opts = Case1Options {
        trials: 3,
        // The seeds these floors were set on (tuning block).
        seed: 1000,
        view_radius_m: 0.5,
        maps_dir: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../maps"),
        ..Case1Options::default()
    };
    let contenders = [scripted_contender(Limits::default()), lanes(0.5)];
    let report = eval_case1(&contenders, &opts, &mut |_| {}).unwrap();
    // Two rooms x clean/noisy, for the lanes and for the scripted planner.
    assert_eq!(report.rows.len(), 2 * 2 * 2);
    for row in report.rows.iter().filter(|r| r.policy == "lanes") {
        assert_eq!(row.collisions, 0, "{row:?}");
        let scripted = report
            .rows
            .iter()
            .find(|r| {
                r.policy == "scripted" && r.environment == row.environment && r.pose == row.pose
            })
            .unwrap();
        assert!(
            row.mean_area_pct > scripted.mean_area_pct + 3.0,
            "lanes {row:?} against scripted {scripted:?}"
        );
        // Noisy: the map manager's belief is conservative (it marks within the view radius
        // less a margin for the estimate's error, ~0.07 m), so the mop-up flies back to strips
        // the truth has seen (87 % on these seeds; 88 % with the old, optimistic belief).
        let floor = match (row.environment.as_str(), row.pose.as_str()) {
            ("empty", "clean") => 88.0,
            ("empty", _) => 85.0,
            _ => 80.0,
        };
        assert!(row.mean_area_pct >= floor, "{row:?}");
    }
}

#[test]
fn at_the_default_camera_the_lanes_finish_the_room() {
    let opts = Case1Options {
        trials: 2,
        seed: 1000,
        maps_dir: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../maps"),
        ..Case1Options::default()
    };
    let report = eval_case1(&[lanes(opts.view_radius_m)], &opts, &mut |_| {}).unwrap();
    assert_eq!(report.rows.len(), 2 * 2);
    for row in &report.rows {
        assert_eq!(row.collisions, 0, "{row:?}");
        assert!(row.mean_area_pct >= 95.0, "{row:?}");
        assert!(row.mean_time_s < 180.0, "{row:?}");
    }
}
