//! Door checks (known rooms, a shared wall, the opening on it) and the room graph.

use super::{element, unique_ids};
use crate::error::Problem;
use crate::geom::{EPS, finite, num, pt};
use crate::model::{Door, MapSpec, Room, Vec2};

/// The wall two rooms share: on the line `axis` (0: `y = c`, 1: `x = c`) from `lo` to `hi`
/// along it; `None` when they share no wall of positive length.
pub(super) fn shared_edge(a: &Room, b: &Room) -> Option<(usize, f64, f64, f64)> {
    for axis in [1, 0] {
        // axis 1: a vertical line x = c, the wall runs along y (k = 1); axis 0 the reverse.
        let across = if axis == 1 { 0 } else { 1 };
        let along = 1 - across;
        let touching = (a.max[across] - b.min[across]).abs() < EPS
            || (b.max[across] - a.min[across]).abs() < EPS;
        if !touching {
            continue;
        }
        let c = if (a.max[across] - b.min[across]).abs() < EPS {
            a.max[across]
        } else {
            a.min[across]
        };
        let lo = a.min[along].max(b.min[along]);
        let hi = a.max[along].min(b.max[along]);
        if hi - lo > EPS {
            return Some((axis, c, lo, hi));
        }
    }
    None
}

fn on_line(axis: usize, c: f64, s: f64) -> Vec2 {
    if axis == 0 { [s, c] } else { [c, s] }
}

/// Check every door; a valid door comes back with room indices (lower first) and the ends of
/// its opening.
pub(super) fn check(
    spec: &MapSpec,
    rooms: &[Option<Room>],
    problems: &mut Vec<Problem>,
) -> Vec<Option<Door>> {
    unique_ids("door", spec.doors.iter().map(|d| d.id.as_str()), problems);
    let mut doors = Vec::with_capacity(spec.doors.len());
    for (i, d) in spec.doors.iter().enumerate() {
        let el = element("door", i, &d.id);
        let before = problems.len();
        let mut index = [0usize; 2];
        for (k, id) in d.rooms.iter().enumerate() {
            match spec.rooms.iter().position(|r| &r.id == id) {
                Some(j) => index[k] = j,
                None => problems.push(Problem::new(&el, format!("names unknown room \"{id}\""))),
            }
        }
        if problems.len() == before && index[0] == index[1] {
            problems.push(Problem::new(
                &el,
                format!("joins room \"{}\" to itself", d.rooms[0]),
            ));
        }
        if !finite(d.center) {
            problems.push(Problem::new(
                &el,
                format!("centre {} is not finite", pt(d.center)),
            ));
        }
        if !(d.width_m.is_finite() && d.width_m > 0.0) {
            problems.push(Problem::new(
                &el,
                format!("width_m is {}; it must be positive", d.width_m),
            ));
        }
        if problems.len() != before {
            doors.push(None);
            continue;
        }
        // Rooms that failed their own checks were reported there; skip the geometry.
        let (Some(a), Some(b)) = (&rooms[index[0]], &rooms[index[1]]) else {
            doors.push(None);
            continue;
        };
        let Some((axis, c, lo, hi)) = shared_edge(a, b) else {
            problems.push(Problem::new(
                &el,
                format!("rooms \"{}\" and \"{}\" share no wall", a.id, b.id),
            ));
            doors.push(None);
            continue;
        };
        let along = if axis == 0 { 0 } else { 1 };
        let across = 1 - along;
        let wall = format!(
            "the wall rooms \"{}\" and \"{}\" share (from {} to {})",
            a.id,
            b.id,
            pt(on_line(axis, c, lo)),
            pt(on_line(axis, c, hi))
        );
        let s = d.center[along];
        if (d.center[across] - c).abs() > EPS || s < lo - EPS || s > hi + EPS {
            problems.push(Problem::new(
                &el,
                format!("centre {} is not on {wall}", pt(d.center)),
            ));
            doors.push(None);
            continue;
        }
        let (from, to) = (s - 0.5 * d.width_m, s + 0.5 * d.width_m);
        if from < lo - EPS || to > hi + EPS {
            problems.push(Problem::new(
                &el,
                format!(
                    "opening from {} to {} (width_m {}) extends beyond {wall}",
                    pt(on_line(axis, c, from)),
                    pt(on_line(axis, c, to)),
                    num(d.width_m)
                ),
            ));
            doors.push(None);
            continue;
        }
        doors.push(Some(Door {
            id: d.id.clone(),
            rooms: [index[0].min(index[1]), index[0].max(index[1])],
            from: on_line(axis, c, from.max(lo)),
            to: on_line(axis, c, to.min(hi)),
        }));
    }
    doors
}

/// Report every room that no chain of doors joins to the first room.
pub(super) fn check_connected(
    rooms: &[Option<Room>],
    doors: &[Option<Door>],
    problems: &mut Vec<Problem>,
) {
    let n = rooms.len();
    let Some(Some(first)) = rooms.first() else {
        return;
    };
    let mut reached = vec![false; n];
    reached[0] = true;
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        for d in doors.iter().flatten() {
            let other = if d.rooms[0] == i {
                d.rooms[1]
            } else if d.rooms[1] == i {
                d.rooms[0]
            } else {
                continue;
            };
            if other < n && !reached[other] {
                reached[other] = true;
                stack.push(other);
            }
        }
    }
    for (room, _) in rooms.iter().zip(&reached).filter(|(_, r)| !**r) {
        if let Some(room) = room {
            problems.push(Problem::new(
                element("room", room.index, &room.id),
                format!(
                    "cannot be reached from room \"{}\" through any door (the room graph is disconnected)",
                    first.id
                ),
            ));
        }
    }
}
