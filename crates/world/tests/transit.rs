//! Transit paths, transit cells and the transit observation.

mod common;

use common::{close, map, two_rooms};
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_world::{TransitCells, TransitError, World, WorldConfig, transit_observation};
use std::f64::consts::{FRAC_PI_2, SQRT_2};

/// Every segment of a path keeps `need` from every wall and obstacle (parry2d distances; the
/// lattice path may dip a hair between two nodes), and cells lie at most 0.5 m apart.
fn assert_clear(w: &World, path: &[[f64; 2]], need: f64) {
    for s in path.windows(2) {
        let c = w.segment_clearance_m(s[0], s[1], 2.0);
        assert!(c >= need - 0.015, "{s:?} is {c:.3} m from a hazard");
        let step = (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]);
        assert!(step <= 0.5 + 1e-9, "cells {step} m apart: {s:?}");
    }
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
fn paths_are_smoothed_in_open_rooms_and_round_the_corner_with_room_to_spare() {
    let w = l_shape();
    let r = w.transit_route([1.1, 1.4], 2).expect("a path");
    let end = *r.polyline.last().expect("non-empty");
    assert!((r.polyline[0][0] - 1.1).abs() < 0.05 && (r.polyline[0][1] - 1.4).abs() < 0.05);
    assert_eq!(w.map().room_at(end), Some(2), "{end:?}");
    assert!(end[0] >= 10.4 - 1e-9 && end[1] >= 10.4 - 1e-9, "{end:?}");
    // Any-angle: far shorter than the 19 m L1 path, a little longer than the straight line to
    // the nearest deep point of C (12.9 m), because it keeps off the L's inner corner.
    assert!(r.length_m > 12.9 && r.length_m < 14.5, "{} m", r.length_m);
    assert!(r.polyline.len() <= 6, "{:?}", r.polyline);
    // Round the inner corner at (10, 10) with more than the hard clearance where the rooms
    // leave room for it.
    assert!(r.min_clearance_m >= 0.6, "{}", r.min_clearance_m);
    assert_clear(&w, &r.cells, 0.4);
    assert!((crate_path_length(&r.cells) - r.length_m).abs() < 1e-9);
    // Deterministic.
    assert_eq!(w.transit_route([1.1, 1.4], 2), Ok(r));
}

fn crate_path_length(p: &[[f64; 2]]) -> f64 {
    scoutflow_world::path_length_m(p)
}

#[test]
fn path_goes_through_the_middle_of_a_gap() {
    let w = two_rooms(Some((4.0, 6.0)));
    let path = w.transit_path([1.25, 1.25], 1).expect("a path");
    assert_clear(&w, &path, 0.4);
    let crossing = path
        .windows(2)
        .find(|s| s[0][0] <= 10.0 && s[1][0] > 10.0)
        .expect("crosses x = 10");
    let y = crossing[0][1]
        + (crossing[1][1] - crossing[0][1]) * (10.0 - crossing[0][0])
            / (crossing[1][0] - crossing[0][0]);
    assert!((y - 5.0).abs() < 0.25, "crosses at y = {y}: {crossing:?}");
    assert_eq!(w.map().room_at(*path.last().unwrap()), Some(1));
}

/// Issue 18: a 1.2 m gap (1.1 m between the wall ends) held no free 0.5 m cell centre for a
/// 0.4 m clearance; the 0.05 m lattice passes it, and a 1.0 m one, through their middles.
#[test]
fn narrow_gaps_are_passed_through_their_middle() {
    for (lo, hi) in [(4.4, 5.6), (4.5, 5.5), (4.27, 5.27)] {
        let w = two_rooms(Some((lo, hi)));
        let r = w.transit_route([2.0, 8.0], 1).expect("a path");
        assert_clear(&w, &r.cells, 0.4);
        let mid = 0.5 * (lo + hi);
        let crossing = r
            .polyline
            .windows(2)
            .find(|s| s[0][0] <= 10.0 && s[1][0] > 10.0)
            .expect("crosses x = 10");
        let y = crossing[0][1]
            + (crossing[1][1] - crossing[0][1]) * (10.0 - crossing[0][0])
                / (crossing[1][0] - crossing[0][0]);
        assert!((y - mid).abs() < 0.03, "gap {lo}..{hi}: crosses at y = {y}");
    }
    // A 0.8 m gap, 0.7 m between the walls' ends, leaves 0.35 m either side of its middle.
    let w = two_rooms(Some((4.6, 5.4)));
    assert!(matches!(
        w.transit_path([2.0, 8.0], 1),
        Err(TransitError::Unreachable { room: 1, .. })
    ));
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
    for far in [
        [f64::INFINITY, 1.0],
        [1e300, -1e300],
        [f64::MAX, f64::MIN],
        [30.0, 5.0],
    ] {
        assert!(
            matches!(w.transit_path(far, 1), Err(TransitError::StartNotFree(..))),
            "{far:?}"
        );
        assert!(w.transit_reaches(far, 1).is_err());
    }
    assert!(matches!(
        w.transit_path([1.25, 1.25], 1),
        Err(TransitError::Unreachable { room: 1, .. })
    ));
    // A start too close to a wall snaps to the nearest free node within 1 m (0.4 m from the
    // wall's surface at x = 0.05), which here already lies deep enough in the room.
    let path = w.transit_path([0.2, 5.1], 0).expect("snapped start");
    assert_eq!(path.len(), 1);
    assert!(
        (path[0][0] - 0.45).abs() < 1e-9 && (path[0][1] - 5.1).abs() < 1e-9,
        "{path:?}"
    );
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

/// A route asked for again comes from the world's cache: the very route planning gives, also
/// for a world that never planned it (a clone starts with no cache).
#[test]
fn a_cached_route_is_the_planned_one() {
    let w = l_shape();
    let fresh = w.clone();
    let from = [1.3, 1.7];
    for room in 0..w.map().rooms.len() {
        let first = w.transit_route(from, room);
        let again = w.transit_route(from, room);
        assert_eq!(first, again);
        assert_eq!(fresh.transit_route(from, room), first);
    }
    assert!(matches!(
        w.transit_route(from, 99),
        Err(TransitError::NoSuchRoom(99))
    ));
    assert_eq!(w.transit_route(from, 99), w.transit_route(from, 99));
}
