//! The validator: checks a [`MapSpec`] against every rule of the map format, collecting every
//! problem, and builds the [`Map`] when there is none.
//!
//! Elements that fail their own checks are left out of the checks that build on them (a room
//! with a non-finite corner takes no part in overlap tests, a door with an unknown room in the
//! room graph), so that one defect gives one problem, not a cascade.

mod doors;
mod rooms;
mod shapes;
mod starts;

use crate::error::Problem;
use crate::model::{Map, MapSpec, Room};
use crate::walls::room_walls;

/// The clearance a start pose needs from every wall and obstacle, metres: the vehicle's body
/// radius (SPEC: the collision disc is 0.30 m), so that no vehicle starts in collision.
pub const START_CLEARANCE_M: f64 = 0.30;

/// The most start poses (vehicles) a map may name.
pub const MAX_STARTS: usize = 64;

/// The most rooms, doors, obstacles or extra walls a map may have, each (the checks compare
/// elements pairwise; this keeps an absurd file from taking minutes to refuse).
pub const MAX_ELEMENTS: usize = 1024;

/// The wall thickness a map may use is in `(0, MAX_WALL_THICKNESS_M)`, metres.
pub const MAX_WALL_THICKNESS_M: f64 = 0.5;

/// The largest `max_room_size_m` a map may set, metres: 64 m x 64 m is 16 384 cells of 0.5 m,
/// the most a room's 16-bit cell index names.
pub const MAX_ROOM_SIZE_LIMIT_M: f64 = 64.0;

/// How a room is named in a problem: `room "r2"`, or `room 2` when it has no id.
pub(crate) fn element(kind: &str, index: usize, id: &str) -> String {
    if id.is_empty() {
        format!("{kind} {index}")
    } else {
        format!("{kind} \"{id}\"")
    }
}

/// Report empty ids and ids used twice among the elements of one kind; for each element,
/// whether its id is fine (non-empty, and the first use).
pub(crate) fn unique_ids<'a>(
    kind: &str,
    ids: impl Iterator<Item = &'a str>,
    problems: &mut Vec<Problem>,
) -> Vec<bool> {
    let mut seen: Vec<&str> = Vec::new();
    let mut ok = Vec::new();
    for (i, id) in ids.enumerate() {
        if id.is_empty() {
            problems.push(Problem::new(element(kind, i, id), "id is empty"));
            ok.push(false);
        } else if let Some(first) = seen.iter().position(|s| *s == id) {
            problems.push(Problem::new(
                element(kind, i, id),
                format!("id used twice (by {kind}s {first} and {i}, counting from 0)"),
            ));
            ok.push(false);
        } else {
            ok.push(true);
        }
        seen.push(id);
    }
    ok
}

fn check_top(spec: &MapSpec, problems: &mut Vec<Problem>) {
    if spec.name.trim().is_empty() {
        problems.push(Problem::new("name", "is empty"));
    }
    let t = spec.wall_thickness_m;
    if !(t.is_finite() && t > 0.0 && t < MAX_WALL_THICKNESS_M) {
        problems.push(Problem::new(
            "wall_thickness_m",
            format!("is {t}; it must be more than 0 and less than {MAX_WALL_THICKNESS_M} m"),
        ));
    }
    let s = spec.max_room_size_m;
    if !(s.is_finite() && s > 0.0) {
        problems.push(Problem::new(
            "max_room_size_m",
            format!("is {s}; it must be a positive number of metres"),
        ));
    } else if s > MAX_ROOM_SIZE_LIMIT_M {
        // A room's cells are indexed in 16 bits and allocated up front: a larger limit would
        // let a six-line file ask for trillions of cells (found by the map_file fuzz target).
        problems.push(Problem::new(
            "max_room_size_m",
            format!(
                "is {s}; it must be at most {} m (a room of 0.5 m cells indexed in 16 bits)",
                MAX_ROOM_SIZE_LIMIT_M
            ),
        ));
    }
    if spec.rooms.is_empty() {
        problems.push(Problem::new("rooms", "a map needs at least one room"));
    }
}

/// Check `spec`; the validated map, or every problem found.
pub(crate) fn build(spec: MapSpec) -> Result<Map, Vec<Problem>> {
    let mut problems = Vec::new();
    check_top(&spec, &mut problems);
    let counts = [
        ("rooms", spec.rooms.len()),
        ("doors", spec.doors.len()),
        ("obstacles", spec.obstacles.len()),
        ("walls", spec.walls.len()),
    ];
    for (field, n) in counts {
        if n > MAX_ELEMENTS {
            problems.push(Problem::new(
                field,
                format!(
                    "{n} elements; a map may have at most {MAX_ELEMENTS} (nothing else was checked)"
                ),
            ));
        }
    }
    if spec.starts.len() > MAX_ELEMENTS {
        problems.push(Problem::new(
            "starts",
            format!(
                "{} start poses; a map may name at most {MAX_STARTS} (nothing else was checked)",
                spec.starts.len()
            ),
        ));
    }
    if problems
        .iter()
        .any(|p| p.reason.ends_with("(nothing else was checked)"))
    {
        return Err(problems);
    }
    let rooms = rooms::check(&spec, &mut problems);
    let doors = doors::check(&spec, &rooms, &mut problems);
    let all_rooms_ok = rooms.iter().all(Option::is_some);
    if all_rooms_ok && doors.iter().all(Option::is_some) {
        doors::check_connected(&rooms, &doors, &mut problems);
    }
    let obstacles = shapes::obstacles(&spec, &rooms, &mut problems);
    let extra_walls = shapes::walls(&spec, &rooms, &mut problems);

    let good_rooms: Vec<&Room> = rooms.iter().flatten().collect();
    let good_doors: Vec<_> = doors.iter().flatten().collect();
    let mut walls = room_walls(&good_rooms, &good_doors);
    walls.extend(extra_walls.iter().flatten().cloned());
    let thickness_m = if problems.iter().any(|p| p.element == "wall_thickness_m") {
        0.0
    } else {
        spec.wall_thickness_m
    };
    let good_obstacles: Vec<_> = obstacles.iter().flatten().collect();
    starts::check(
        &spec,
        &starts::Hazards {
            rooms: &rooms,
            walls: &walls,
            obstacles: &good_obstacles,
            thickness_m,
        },
        &mut problems,
    );
    if !problems.is_empty() {
        return Err(problems);
    }

    let rooms: Vec<Room> = rooms.into_iter().flatten().collect();
    let doors: Vec<_> = doors.into_iter().flatten().collect();
    let mut adjacency = vec![Vec::new(); rooms.len()];
    for d in &doors {
        adjacency[d.rooms[0]].push(d.rooms[1]);
        adjacency[d.rooms[1]].push(d.rooms[0]);
    }
    for a in &mut adjacency {
        a.sort_unstable();
        a.dedup();
    }
    let starts = spec
        .starts
        .iter()
        .map(|s| crate::model::StartPose {
            position: s.position,
            yaw_rad: s.yaw_rad,
        })
        .collect();
    Ok(Map {
        name: spec.name,
        description: spec.description,
        wall_thickness_m: spec.wall_thickness_m,
        max_room_size_m: spec.max_room_size_m,
        rooms,
        walls,
        obstacles: obstacles.into_iter().flatten().collect(),
        doors,
        adjacency,
        starts,
    })
}
