//! `eval generalise` on a few held-out generated maps: every row is there, every mission is
//! judged by true area, and a generated single room is searched by the scripted stack.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_eval::{GeneraliseOptions, eval_generalise, held_out_worlds, scripted_contender};
use scoutflow_mapgen::HELD_OUT_SEEDS;
use scoutflow_vehicle::Limits;

#[test]
fn the_held_out_set_comes_from_the_held_out_block_and_every_row_is_reported() {
    let opts = GeneraliseOptions {
        rooms: 3,
        buildings: 2,
        threads: 2,
        ..GeneraliseOptions::default()
    };
    let worlds = held_out_worlds(&opts).unwrap();
    assert_eq!(worlds.len(), 5);
    for w in &worlds {
        assert!(HELD_OUT_SEEDS.contains(&w.config.seed), "{:?}", w.config);
    }
    assert!(worlds[3].map.rooms.len() >= 3, "a building has rooms");
    let report =
        eval_generalise(&opts, &[scripted_contender(Limits::default())], &mut |_| {}).unwrap();
    // 2 sets x 2 poses x 3 vehicle counts.
    assert_eq!(report.rows.len(), 12);
    let rooms_x1 = report
        .rows
        .iter()
        .find(|r| r.set == "room" && r.vehicles == 1 && r.pose == "clean")
        .unwrap();
    assert_eq!(rooms_x1.missions, 3);
    assert_eq!(rooms_x1.completed, 3, "{rooms_x1:?}");
    assert_eq!(rooms_x1.collided, 0);
    assert!(rooms_x1.lowest_room_pct >= 50.0, "{rooms_x1:?}");
    // Completed means every room reached the threshold by true area.
    for m in report.missions.iter().filter(|m| m.completed) {
        assert!(m.room_true_pct.iter().all(|&a| a >= 50.0), "{m:?}");
    }
    let md = report.markdown();
    assert!(md.contains("| scripted | building | noisy | 4 |"), "{md}");
    // The swarm on each building: one line per building and pose, with 1, 2 and 4 vehicles.
    for w in worlds.iter().filter(|w| w.set == "building") {
        let line = format!(
            "| scripted | clean | {} | {} |",
            w.map.name,
            w.map.rooms.len()
        );
        assert!(md.contains(&line), "{line}\n{md}");
    }
    assert!(md.contains("Two vehicles were"), "{md}");
}

#[test]
fn every_held_out_world_can_be_reached_from_every_start() {
    use scoutflow_world::WorldConfig;
    use scoutflow_world::reach::{ReachConfig, check_reachability};
    let cfg = ReachConfig::for_world(&WorldConfig::default());
    let worlds = held_out_worlds(&GeneraliseOptions::default()).unwrap();
    assert_eq!(worlds.len(), 70);
    for w in &worlds {
        let problems = check_reachability(&w.map, &cfg);
        assert!(problems.is_empty(), "{}: {problems:?}", w.map.name);
    }
}
