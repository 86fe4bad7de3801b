//! Start pose checks: how many, inside a room, clear of walls, obstacles and each other.

use super::{MAX_STARTS, START_CLEARANCE_M};
use crate::error::Problem;
use crate::geom::{dist_point_convex, dist_point_segment, finite, in_convex_ccw, num, pt};
use crate::model::{MapSpec, Obstacle, Room, Wall, WallSource};

/// What a start pose must keep clear of.
pub(super) struct Hazards<'a> {
    /// Rooms, `None` where a room failed its own checks.
    pub rooms: &'a [Option<Room>],
    /// Every valid wall segment.
    pub walls: &'a [Wall],
    /// Every valid obstacle.
    pub obstacles: &'a [&'a Obstacle],
    /// Wall thickness, metres (0 when the file's value is invalid).
    pub thickness_m: f64,
}

fn wall_name(w: &Wall, rooms: &[Option<Room>]) -> String {
    match &w.source {
        WallSource::RoomEdge(i) => {
            let id = rooms
                .get(*i)
                .and_then(Option::as_ref)
                .map_or(String::new(), |r| r.id.clone());
            format!(
                "the wall of room \"{id}\" from {} to {}",
                pt(w.from),
                pt(w.to)
            )
        }
        WallSource::Extra(id) => format!("wall \"{id}\""),
    }
}

/// Check the number of starts and each start.
pub(super) fn check(spec: &MapSpec, hz: &Hazards<'_>, problems: &mut Vec<Problem>) {
    let n = spec.starts.len();
    if n == 0 {
        problems.push(Problem::new(
            "starts",
            format!("no start pose; a map needs 1 to {MAX_STARTS}"),
        ));
    } else if n > MAX_STARTS {
        problems.push(Problem::new(
            "starts",
            format!("{n} start poses; a map may name at most {MAX_STARTS}"),
        ));
    }
    let all_rooms_ok = !hz.rooms.is_empty() && hz.rooms.iter().all(Option::is_some);
    for (i, s) in spec.starts.iter().enumerate() {
        let el = format!("start {i}");
        let p = s.position;
        if !finite(p) {
            problems.push(Problem::new(
                el,
                format!("position {} is not finite", pt(p)),
            ));
            continue;
        }
        if !s.yaw_rad.is_finite() {
            problems.push(Problem::new(&el, "yaw_rad is not finite"));
        }
        if all_rooms_ok && !hz.rooms.iter().flatten().any(|r| r.contains(p)) {
            problems.push(Problem::new(
                el,
                format!("position {} lies outside every room", pt(p)),
            ));
            continue;
        }
        if let Some(o) = hz.obstacles.iter().find(|o| in_convex_ccw(p, &o.polygon)) {
            problems.push(Problem::new(
                el,
                format!("position {} lies inside obstacle \"{}\"", pt(p), o.id),
            ));
            continue;
        }
        let nearest_wall = hz
            .walls
            .iter()
            .map(|w| {
                (
                    dist_point_segment(p, w.from, w.to) - 0.5 * hz.thickness_m,
                    w,
                )
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((d, w)) = nearest_wall.filter(|(d, _)| *d < START_CLEARANCE_M - 1e-9) {
            problems.push(Problem::new(
                &el,
                format!(
                    "position {} is {} m from {}; it needs {START_CLEARANCE_M} m (the body radius)",
                    pt(p),
                    num(d.max(0.0)),
                    wall_name(w, hz.rooms)
                ),
            ));
        }
        let nearest_obstacle = hz
            .obstacles
            .iter()
            .map(|o| (dist_point_convex(p, &o.polygon), o))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((d, o)) = nearest_obstacle.filter(|(d, _)| *d < START_CLEARANCE_M - 1e-9) {
            problems.push(Problem::new(
                &el,
                format!(
                    "position {} is {} m from obstacle \"{}\"; it needs {START_CLEARANCE_M} m (the body radius)",
                    pt(p),
                    num(d),
                    o.id
                ),
            ));
        }
        for (j, other) in spec.starts[..i].iter().enumerate() {
            let q = other.position;
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if finite(q) && d < 2.0 * START_CLEARANCE_M - 1e-9 {
                problems.push(Problem::new(
                    &el,
                    format!(
                        "position {} is {} m from start {j}; two bodies of radius {START_CLEARANCE_M} m would touch",
                        pt(p),
                        num(d)
                    ),
                ));
            }
        }
    }
}
