//! Room checks: finite corners, min below max, the cell grid, the size limit, unique ids and
//! overlaps.

use super::{element, unique_ids};
use crate::error::Problem;
use crate::geom::{EPS, finite, num, pt};
use crate::model::{CELL_SIZE_M, MapSpec, Room};

/// Whether `v` is a multiple of the cell size (to rounding).
fn on_grid(v: f64) -> bool {
    (v / CELL_SIZE_M - (v / CELL_SIZE_M).round()).abs() * CELL_SIZE_M < EPS
}

fn snap(v: f64) -> f64 {
    (v / CELL_SIZE_M).round() * CELL_SIZE_M
}

/// Check every room; a room that passes its own checks comes back (corners snapped exactly onto
/// the grid), one that fails comes back as `None`.
pub(super) fn check(spec: &MapSpec, problems: &mut Vec<Problem>) -> Vec<Option<Room>> {
    let id_ok = unique_ids("room", spec.rooms.iter().map(|r| r.id.as_str()), problems);
    let max_side_m = if spec.max_room_size_m.is_finite() && spec.max_room_size_m > 0.0 {
        spec.max_room_size_m
    } else {
        f64::INFINITY
    };
    let mut rooms: Vec<Option<Room>> = Vec::with_capacity(spec.rooms.len());
    for (index, r) in spec.rooms.iter().enumerate() {
        let el = element("room", index, &r.id);
        let before = problems.len();
        for (name, p) in [("min", r.min), ("max", r.max)] {
            if !finite(p) {
                problems.push(Problem::new(
                    &el,
                    format!("corner {name} {} is not finite", pt(p)),
                ));
            }
        }
        if problems.len() == before {
            for (k, axis) in ["x", "y"].iter().enumerate() {
                if r.min[k] >= r.max[k] {
                    problems.push(Problem::new(
                        &el,
                        format!(
                            "min {axis} ({}) is not below max {axis} ({})",
                            num(r.min[k]),
                            num(r.max[k])
                        ),
                    ));
                }
            }
            for (name, p) in [("min", r.min), ("max", r.max)] {
                if !(on_grid(p[0]) && on_grid(p[1])) {
                    problems.push(Problem::new(
                        &el,
                        format!(
                            "corner {name} {} is off the {CELL_SIZE_M} m cell grid",
                            pt(p)
                        ),
                    ));
                }
            }
            let (w, h) = (r.max[0] - r.min[0], r.max[1] - r.min[1]);
            if w > max_side_m + EPS || h > max_side_m + EPS {
                problems.push(Problem::new(
                    &el,
                    format!(
                        "is {} m x {} m; the largest side allowed is {} m (max_room_size_m)",
                        num(w),
                        num(h),
                        num(max_side_m)
                    ),
                ));
            }
        }
        rooms.push((problems.len() == before && id_ok[index]).then(|| Room {
            index,
            id: r.id.clone(),
            min: [snap(r.min[0]), snap(r.min[1])],
            max: [snap(r.max[0]), snap(r.max[1])],
            kind: r.kind,
        }));
    }
    check_overlaps(&mut rooms, problems);
    rooms
}

/// Report each pair of rooms whose rectangles share a positive area, on the later room, which
/// then takes no part in later checks.
fn check_overlaps(rooms: &mut [Option<Room>], problems: &mut Vec<Problem>) {
    for j in 0..rooms.len() {
        let (earlier, rest) = rooms.split_at_mut(j);
        let Some(b) = &rest[0] else { continue };
        let before = problems.len();
        for a in earlier.iter().flatten() {
            let lo = [a.min[0].max(b.min[0]), a.min[1].max(b.min[1])];
            let hi = [a.max[0].min(b.max[0]), a.max[1].min(b.max[1])];
            if hi[0] - lo[0] > EPS && hi[1] - lo[1] > EPS {
                problems.push(Problem::new(
                    element("room", b.index, &b.id),
                    format!(
                        "overlaps room \"{}\" (x from {} to {}, y from {} to {})",
                        a.id,
                        num(lo[0]),
                        num(hi[0]),
                        num(lo[1]),
                        num(hi[1])
                    ),
                ));
            }
        }
        if problems.len() != before {
            rest[0] = None;
        }
    }
}
