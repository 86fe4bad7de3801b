//! The reachability check before flight (issue 18): which rooms each start cannot reach, and
//! the door that stops it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_map::parse_map;
use scoutflow_world::WorldConfig;
use scoutflow_world::reach::{Cause, ReachConfig, check_reachability, describe, preflight};

/// Rooms r0 | r1 | r2 | r3 in a row (6 m each), doors d01, d12, d23 of the given widths, an
/// optional obstacle, starts in r0 and r3.
fn row(widths: [f64; 3], obstacle: &str) -> scoutflow_map::Map {
    let text = format!(
        "name: row\nrooms:\n  - {{id: r0, min: [0, 0], max: [6, 6]}}\n  - {{id: r1, min: [6, 0], max: [12, 6]}}\n  \
         - {{id: r2, min: [12, 0], max: [18, 6]}}\n  - {{id: r3, min: [18, 0], max: [24, 6]}}\ndoors:\n  \
         - {{id: d01, rooms: [r0, r1], center: [6, 3], width_m: {}}}\n  - {{id: d12, rooms: [r1, r2], center: [12, 3], width_m: {}}}\n  \
         - {{id: d23, rooms: [r2, r3], center: [18, 3], width_m: {}}}\n{obstacle}starts:\n  - {{position: [3, 3]}}\n  - {{position: [21, 3]}}\n",
        widths[0], widths[1], widths[2]
    );
    parse_map(&text, "row.yaml").unwrap()
}

#[test]
fn doors_of_the_promised_width_pass() {
    let cfg = ReachConfig::default();
    assert!((cfg.needed_width_m() - 1.0).abs() < 1e-12);
    assert!(check_reachability(&row([1.0, 1.0, 1.0], ""), &cfg).is_empty());
    assert!(check_reachability(&row([1.5, 1.2, 2.0], ""), &cfg).is_empty());
}

#[test]
fn a_narrow_door_is_named_for_every_room_behind_it_and_each_start() {
    let map = row([1.5, 0.9, 1.5], "");
    let cfg = ReachConfig::default();
    let u = check_reachability(&map, &cfg);
    // From start 0, r2 and r3 lie behind d12; from start 1, r0 and r1.
    let lines: Vec<String> = u
        .iter()
        .map(|u| describe(&map, "row.yaml", u, &cfg))
        .collect();
    assert_eq!(
        lines,
        vec![
            "row.yaml: door \"d12\": 0.90 m wide; a vehicle of radius 0.30 m needs 1.00 m, so room \"r0\" cannot be reached from start 1",
            "row.yaml: door \"d12\": 0.90 m wide; a vehicle of radius 0.30 m needs 1.00 m, so room \"r1\" cannot be reached from start 1",
            "row.yaml: door \"d12\": 0.90 m wide; a vehicle of radius 0.30 m needs 1.00 m, so room \"r2\" cannot be reached from start 0",
            "row.yaml: door \"d12\": 0.90 m wide; a vehicle of radius 0.30 m needs 1.00 m, so room \"r3\" cannot be reached from start 0",
        ]
    );
    // The first door on the way is named, not a later one.
    let map = row([0.8, 0.9, 1.5], "");
    let u = check_reachability(&map, &cfg);
    let r3 = u.iter().find(|u| u.room == 3).unwrap();
    assert!(
        matches!(r3.cause, Cause::NarrowDoor { door: 0, .. }),
        "{r3:?}"
    );
    // A preflight counts only the starts flown.
    assert_eq!(
        preflight(&map, "row.yaml", &WorldConfig::default(), Some(&[1]), false)
            .unwrap_err()
            .lines
            .len(),
        2,
        "r0 and r1 lie behind d12 from start 1"
    );
    let warnings = preflight(&map, "row.yaml", &WorldConfig::default(), None, true).unwrap();
    assert_eq!(warnings.len(), 5, "and r1, r2, r3 behind d01 from start 0");
}

#[test]
fn starts_with_one_cause_are_named_together() {
    // Two starts in r0: one line for both.
    let text = "name: two\nrooms:\n  - {id: a, min: [0, 0], max: [6, 6]}\n  - {id: b, min: [6, 0], max: [12, 6]}\n\
                doors:\n  - {id: d, rooms: [a, b], center: [6, 3], width_m: 0.95}\nstarts:\n  - {position: [2, 2]}\n  - {position: [4, 4]}\n";
    let map = parse_map(text, "two.yaml").unwrap();
    let cfg = ReachConfig::default();
    let u = check_reachability(&map, &cfg);
    assert_eq!(u.len(), 1);
    assert_eq!(u[0].starts, vec![0, 1]);
    assert!(
        describe(&map, "two.yaml", &u[0], &cfg).ends_with("cannot be reached from starts 0 and 1")
    );
}

#[test]
fn a_door_wide_enough_but_blocked_is_named_with_the_clearance() {
    // A 1.2 m door at (12, 3) with a box right in front of it in r2: no way keeps 0.4 m.
    let map = row(
        [1.5, 1.2, 1.5],
        "obstacles:\n  - {id: o, shape: {box: {center: [12.45, 3], size: [0.4, 2.0]}}}\n",
    );
    let cfg = ReachConfig::default();
    let u = check_reachability(&map, &cfg);
    let r2 = u
        .iter()
        .find(|u| u.room == 2 && u.starts == vec![0])
        .expect("r2 from start 0");
    assert!(
        matches!(r2.cause, Cause::NoClearance { door: Some(1), .. }),
        "{r2:?}"
    );
    let line = describe(&map, "row.yaml", r2, &cfg);
    assert_eq!(
        line,
        "row.yaml: room \"r2\" cannot be reached from start 0: no path through door \"d12\" (1.20 m wide) keeps 0.40 m (a vehicle of radius 0.30 m and the transit margin of 0.10 m) from every wall and obstacle"
    );
}
