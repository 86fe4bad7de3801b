//! Transit paths, transit cells and the transit observation.

mod common;

use common::{close, map, two_rooms};
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_world::{TransitCells, TransitError, World, WorldConfig, transit_observation};
use std::f64::consts::{FRAC_PI_2, SQRT_2};

fn turns(path: &[[f64; 2]]) -> usize {
    let dirs: Vec<[i64; 2]> = path
        .windows(2)
        .map(|w| {
            [
                ((w[1][0] - w[0][0]) * 2.0).round() as i64,
                ((w[1][1] - w[0][1]) * 2.0).round() as i64,
            ]
        })
        .collect();
    dirs.windows(2).filter(|d| d[0] != d[1]).count()
}

fn assert_four_connected(w: &World, path: &[[f64; 2]]) {
    for s in path.windows(2) {
        let step = (s[1][0] - s[0][0]).abs() + (s[1][1] - s[0][1]).abs();
        assert!((step - 0.5).abs() < 1e-9, "not a 4-connected step: {s:?}");
    }
    for p in path {
        assert!(
            w.clearance_m(*p) >= 0.5 - 1e-9,
            "{p:?} too close to a hazard"
        );
    }
}

fn l1_length(path: &[[f64; 2]]) -> f64 {
    0.5 * (path.len() as f64 - 1.0)
}

/// Three open 10 m rooms in an L: A (x 0..10, y 0..10), B (x 10..20, y 0..10), C (x 10..20,
/// y 10..20); A-B and B-C share open boundaries.
fn l_shape() -> World {
    let walls = vec![
        ([0.0, 0.0], [20.0, 0.0]),
        ([20.0, 0.0], [20.0, 20.0]),
        ([20.0, 20.0], [10.0, 20.0]),
        ([10.0, 20.0], [10.0, 10.0]),
        ([10.0, 10.0], [0.0, 10.0]),
        ([0.0, 10.0], [0.0, 0.0]),
    ];
    let rooms = [
        ([0.0, 0.0], [10.0, 10.0]),
        ([10.0, 0.0], [20.0, 10.0]),
        ([10.0, 10.0], [20.0, 20.0]),
    ];
    World::new(map(&rooms, &walls, &[]), WorldConfig::default())
}

#[test]
fn path_length_is_the_manhattan_distance_in_open_rooms() {
    let w = l_shape();
    let path = w.transit_path([1.1, 1.4], 2).expect("a path");
    assert_eq!(path[0], [1.25, 1.25]);
    let end = *path.last().expect("non-empty");
    assert_eq!(end, [10.75, 10.75], "the nearest cell 0.5 m inside C");
    assert_four_connected(&w, &path);
    let manhattan = (end[0] - 1.25) + (end[1] - 1.25);
    assert!((l1_length(&path) - manhattan).abs() < 1e-9);
    assert!((manhattan - 19.0).abs() < 1e-9);
    // The one 1-turn path: along y = 1.25 to x = 10.75, then up.
    assert_eq!(turns(&path), 1);
    assert_eq!(path[19], [10.75, 1.25]);
    assert_eq!(w.transit_path([1.1, 1.4], 2), Ok(path));
}

#[test]
fn path_goes_through_the_door_with_fewest_turns() {
    let w = two_rooms(Some((4.0, 6.0)));
    let path = w.transit_path([1.25, 1.25], 1).expect("a path");
    assert_four_connected(&w, &path);
    let crossing = path
        .windows(2)
        .find(|s| s[0][0] < 10.0 && s[1][0] > 10.0)
        .expect("crosses x = 10");
    assert!(
        crossing[0][1] == 4.75 || crossing[0][1] == 5.25,
        "{crossing:?}"
    );
    let end = *path.last().expect("non-empty");
    assert_eq!(end, [10.75, 4.75]);
    // 13 m (26 steps); up first then straight through the door: one turn, not two.
    assert_eq!(path.len(), 27);
    assert_eq!(turns(&path), 1);
    assert_eq!(path[7], [1.25, 4.75]);
}

#[test]
fn path_errors() {
    let w = two_rooms(None);
    assert_eq!(
        w.transit_path([1.25, 1.25], 5),
        Err(TransitError::NoSuchRoom(5))
    );
    assert!(matches!(
        w.transit_path([-5.0, -5.0], 1),
        Err(TransitError::StartNotFree(..))
    ));
    assert!(matches!(
        w.transit_path([f64::NAN, 1.0], 1),
        Err(TransitError::StartNotFree(..))
    ));
    assert!(matches!(
        w.transit_path([1.25, 1.25], 1),
        Err(TransitError::Unreachable { room: 1, .. })
    ));
    // A start too close to a wall snaps to the nearest free cell within 1 m.
    let path = w.transit_path([0.2, 5.1], 0).expect("snapped start");
    assert_eq!(path, vec![[0.75, 5.25]]);
}

#[test]
fn transit_cells_are_consumed_in_view() {
    let path: Vec<[f64; 2]> = (0..5).map(|i| [1.25 + 0.5 * i as f64, 1.25]).collect();
    let mut t = TransitCells::new(&path, 3);
    assert_eq!(t.target_room(), 3);
    assert_eq!(t.remaining(), 5);
    // Within 1 m (boundary included): 1.25, 1.75, 2.25.
    assert_eq!(t.consume_seen(1.0, [1.25, 1.25]), 3);
    assert_eq!(t.consume_seen(1.0, [1.25, 1.25]), 0);
    assert_eq!(t.remaining(), 2);
    assert_eq!(t.remaining_cells(), vec![[2.75, 1.25], [3.25, 1.25]]);
    assert_eq!(t.consume_seen(f64::NAN, [1.25, 1.25]), 0);
}

#[test]
fn transit_observation_layout_and_bearing() {
    let w = two_rooms(Some((4.0, 6.0)));
    let path: Vec<[f64; 2]> = (0..5).map(|i| [1.25 + 0.5 * i as f64, 1.25]).collect();
    let mut t = TransitCells::new(&path, 1);
    t.consume_seen(1.0, [1.25, 1.25]);
    let pose = Pose2::new(1.25, 1.25, FRAC_PI_2);
    let vel = BodyVelocity::new(0.1, -0.2, 0.3);
    let obs = transit_observation(&w, &t, &pose, &vel, &[]);
    assert_eq!(obs.len(), 48);
    // Hazards clipped at 2.5 m: body x (world +y) is clear; body right (world +x) is clear;
    // body back (world -y) meets the wall y = 0.05 at 1.2 m.
    assert!(close(obs[0], 2.5, 1e-6));
    assert!(close(obs[18], 1.2, 1e-6), "{}", obs[18]);
    assert!(close(obs[9], 1.2, 1e-6), "{}", obs[9]);
    // The nearest remaining cell (2.75, 1.25) lies at world +x: body angle -90 degrees, sector 6.
    let empty = 10.0 * SQRT_2;
    for k in 0..8 {
        let want = if k == 6 { 1.5 } else { empty };
        assert!(
            close(obs[36 + k], want, 1e-5),
            "sector {k}: {}",
            obs[36 + k]
        );
    }
    assert!(close(obs[44], -FRAC_PI_2, 1e-6), "{}", obs[44]);
    assert!(close(obs[45], 0.1, 1e-7) && close(obs[46], -0.2, 1e-7) && close(obs[47], 0.3, 1e-7));
    // Nothing left: bearing 0, every sector the empty value.
    let none = TransitCells::new(&[], 1);
    let obs = transit_observation(&w, &none, &pose, &vel, &[]);
    assert_eq!(obs[44], 0.0);
    assert!(obs[36..44].iter().all(|v| close(*v, empty, 1e-5)));
}

/// Regression (the learned search collided with a door jamb, case3-four-rooms): a transit ended
/// when the camera saw its last cell, with the body still between the jambs, and the new
/// room's search began there. Now the last cell lies the view radius plus 0.6 m from every
/// door of the target room, so seeing it means the body is clear of the doorway.
#[test]
fn a_transit_ends_where_seeing_its_last_cell_means_the_body_is_past_the_door() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/case3-four-rooms.yaml");
    let w = World::new(
        scoutflow_map::load_map(&path).unwrap(),
        WorldConfig::default(),
    );
    // From r1 (upper right) to r3 (lower right) through the door at (15, 10), 1.5 m wide.
    let path = w.transit_path([15.0, 15.0], 3).unwrap();
    let last = *path.last().unwrap();
    let door_far = (last[0] - 15.0).abs().max(0.75) - 0.75;
    let to_door = door_far.hypot(10.0 - last[1]);
    assert!(
        to_door >= 1.0 + 0.6 - 1e-9,
        "last cell {last:?} is {to_door:.2} m from the door"
    );
    // Still a short way: the cell nearest the door that is far enough.
    assert!(to_door < 1.6 + 0.75, "{last:?}");
}
