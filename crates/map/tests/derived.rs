//! The derived data of a loaded map: doors, obstacles, extra walls, adjacency, cells.

use scoutflow_map::{Map, RoomKind, WallSource, parse_map};

fn load(text: &str) -> Map {
    match parse_map(text, "t.yaml") {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    }
}

const TWO_ROOMS: &str = "
name: t
rooms:
  - {id: a, min: [0, 0], max: [10, 10]}
  - {id: b, min: [0, 10], max: [10, 15], kind: general}
doors:
  - {id: d1, rooms: [b, a], center: [3, 10], width_m: 1.5}
  - {id: d2, rooms: [a, b], center: [8, 10], width_m: 2}
walls:
  - {id: w1, from: [2.25, 1], to: [2.25, 3]}
obstacles:
  - id: tri          # clockwise in the file
    shape: {polygon: {points: [[6, 6], [7, 8], [8, 6]]}}
  - id: turned       # a 2 m x 1 m box turned a quarter turn
    shape: {box: {center: [5, 12.5], size: [2, 1], yaw_rad: 1.5707963267948966}}
starts:
  - {position: [5, 3], yaw_rad: 1}
";

#[test]
fn doors_take_room_indices_lower_first_and_their_opening_ends() {
    let map = load(TWO_ROOMS);
    assert_eq!(map.doors[0].id, "d1");
    assert_eq!(map.doors[0].rooms, [0, 1]);
    assert_eq!(
        (map.doors[0].from, map.doors[0].to),
        ([2.25, 10.0], [3.75, 10.0])
    );
    assert_eq!(
        (map.doors[1].from, map.doors[1].to),
        ([7.0, 10.0], [9.0, 10.0])
    );
    // Two doors between the same rooms: one neighbour each.
    assert_eq!(map.adjacency, vec![vec![1], vec![0]]);
    assert_eq!(map.rooms[1].kind, RoomKind::General);
}

#[test]
fn walls_cut_both_doors_and_end_with_the_extra_wall() {
    let map = load(TWO_ROOMS);
    let top_of_a: Vec<_> = map
        .walls
        .iter()
        .filter(|w| w.source == WallSource::RoomEdge(0) && w.from[1] == 10.0 && w.to[1] == 10.0)
        .map(|w| (w.from[0], w.to[0]))
        .collect();
    assert_eq!(top_of_a, vec![(0.0, 2.25), (3.75, 7.0), (9.0, 10.0)]);
    // a: bottom, right, 3 top pieces, left = 6; b: right, top, left = 3; then w1.
    assert_eq!(map.walls.len(), 10);
    let last = map.walls.last().unwrap();
    assert_eq!(last.source, WallSource::Extra("w1".into()));
    assert_eq!((last.from, last.to), ([2.25, 1.0], [2.25, 3.0]));
}

#[test]
fn obstacles_become_counter_clockwise_polygons() {
    let map = load(TWO_ROOMS);
    assert_eq!(
        map.obstacles[0].polygon,
        vec![[8.0, 6.0], [7.0, 8.0], [6.0, 6.0]]
    );
    let turned = &map.obstacles[1].polygon;
    let want = [[5.5, 11.5], [5.5, 13.5], [4.5, 13.5], [4.5, 11.5]];
    assert_eq!(turned.len(), 4);
    for (p, q) in turned.iter().zip(want) {
        assert!(
            (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12,
            "{p:?} {q:?}"
        );
    }
}

#[test]
fn explorable_cells_leave_out_obstacles_and_walls() {
    let map = load(TWO_ROOMS);
    // Room a: 400 cells; w1 runs along x = 2.25 over the centres y = 1.25 .. 2.75 (4 cells).
    // The triangle (6,6) (8,6) (7,8) spans x from 6 + (y-6)/2 to 8 - (y-6)/2: at y = 6.25 it
    // holds 4 centres, at 6.75 and 7.25 two each, at 7.75 (x 6.875..7.125) none.
    let tri_cells = [
        [6.25, 6.25],
        [6.75, 6.25],
        [7.25, 6.25],
        [7.75, 6.25],
        [6.75, 6.75],
        [7.25, 6.75],
        [6.75, 7.25],
        [7.25, 7.25],
    ];
    let cells = map.explorable_cells(0);
    assert_eq!(cells.len(), 400 - 4 - tri_cells.len());
    for c in tri_cells {
        assert!(!cells.contains(&c), "{c:?}");
    }
    assert!(cells.contains(&[6.25, 6.75]) && cells.contains(&[7.25, 7.75]));
    assert!(!cells.contains(&[2.25, 1.25]) && cells.contains(&[2.25, 0.75]));
    // Room b: 200 cells, the turned box (x 4.5..5.5, y 11.5..13.5) holds 2 x 4.
    assert_eq!(map.explorable_cells(1).len(), 200 - 8);
    assert!(map.explorable_cells(2).is_empty());
    assert_eq!(map.rooms[0].cell_centers()[0], [0.25, 0.25]);
    assert_eq!(map.rooms[0].cell_centers()[20], [0.25, 0.75]);
}

#[test]
fn clearance_from_hazards() {
    let map = load(TWO_ROOMS);
    // (5, 3): bottom wall surface 2.95 m away, w1 2.75 m less half its thickness.
    assert!((map.hazard_clearance_m([5.0, 3.0]) - 2.7).abs() < 1e-12);
    assert_eq!(map.hazard_clearance_m([7.0, 7.0]), 0.0);
    assert!(map.is_blocked([7.0, 7.0]) && !map.is_blocked([5.0, 5.0]));
    assert_eq!(map.room_at([5.0, 12.0]), Some(1));
    assert_eq!(map.bounds(), ([0.0, 0.0], [10.0, 15.0]));
}
