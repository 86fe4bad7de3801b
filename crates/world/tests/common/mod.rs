//! Maps built directly in Rust for the world-model tests.
#![allow(dead_code)]

use scoutflow_map::{Map, Obstacle, Room, RoomKind, StartPose, Vec2, Wall, WallSource};
use scoutflow_world::{World, WorldConfig};

/// The four boundary walls of a rectangle.
pub fn boundary(min: Vec2, max: Vec2) -> Vec<(Vec2, Vec2)> {
    vec![
        (min, [max[0], min[1]]),
        ([max[0], min[1]], max),
        (max, [min[0], max[1]]),
        ([min[0], max[1]], min),
    ]
}

/// A map from rooms, wall segments and obstacle polygons (wall thickness 0.1 m).
pub fn map(rooms: &[(Vec2, Vec2)], walls: &[(Vec2, Vec2)], obstacles: &[Vec<Vec2>]) -> Map {
    map_with_thickness(rooms, walls, obstacles, 0.1)
}

/// As [`map`], with a chosen wall thickness.
pub fn map_with_thickness(
    rooms: &[(Vec2, Vec2)],
    walls: &[(Vec2, Vec2)],
    obstacles: &[Vec<Vec2>],
    thickness_m: f64,
) -> Map {
    Map {
        name: "test".into(),
        description: String::new(),
        wall_thickness_m: thickness_m,
        max_room_size_m: 10.0,
        rooms: rooms
            .iter()
            .enumerate()
            .map(|(index, (min, max))| Room {
                index,
                id: format!("r{index}"),
                min: *min,
                max: *max,
                kind: RoomKind::Empty,
            })
            .collect(),
        walls: walls
            .iter()
            .enumerate()
            .map(|(i, (from, to))| Wall {
                from: *from,
                to: *to,
                source: WallSource::Extra(format!("w{i}")),
            })
            .collect(),
        obstacles: obstacles
            .iter()
            .enumerate()
            .map(|(i, p)| Obstacle {
                id: format!("o{i}"),
                polygon: p.clone(),
            })
            .collect(),
        doors: vec![],
        adjacency: vec![vec![]; rooms.len()],
        starts: vec![StartPose {
            position: [1.0, 1.0],
            yaw_rad: 0.0,
        }],
    }
}

/// The 10 m x 10 m room of Case 1 with its four walls.
pub fn room10() -> World {
    World::new(
        map(
            &[([0.0, 0.0], [10.0, 10.0])],
            &boundary([0.0, 0.0], [10.0, 10.0]),
            &[],
        ),
        WorldConfig::default(),
    )
}

/// The 2 m x 2 m box at the centre of the Case 1 room.
pub fn central_box() -> Vec<Vec2> {
    vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]
}

/// The Case 1 room with one central 2 m x 2 m obstacle.
pub fn room10_box() -> World {
    World::new(
        map(
            &[([0.0, 0.0], [10.0, 10.0])],
            &boundary([0.0, 0.0], [10.0, 10.0]),
            &[central_box()],
        ),
        WorldConfig::default(),
    )
}

/// Two 10 m rooms side by side (x in [0, 10] and [10, 20]); the shared wall at x = 10 has a
/// door at y in `door` (or none).
pub fn two_rooms(door: Option<(f64, f64)>) -> World {
    let mut walls = vec![
        ([0.0, 0.0], [20.0, 0.0]),
        ([20.0, 0.0], [20.0, 10.0]),
        ([20.0, 10.0], [0.0, 10.0]),
        ([0.0, 10.0], [0.0, 0.0]),
    ];
    match door {
        Some((lo, hi)) => {
            walls.push(([10.0, 0.0], [10.0, lo]));
            walls.push(([10.0, hi], [10.0, 10.0]));
        }
        None => walls.push(([10.0, 0.0], [10.0, 10.0])),
    }
    World::new(
        map(
            &[([0.0, 0.0], [10.0, 10.0]), ([10.0, 0.0], [20.0, 10.0])],
            &walls,
            &[],
        ),
        WorldConfig::default(),
    )
}

/// Absolute closeness for f32 observation values.
pub fn close(a: f32, b: f64, tol: f64) -> bool {
    (a as f64 - b).abs() <= tol
}
