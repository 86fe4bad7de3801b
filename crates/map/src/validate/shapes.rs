//! Obstacle and extra-wall checks.

use super::{element, unique_ids};
use crate::error::Problem;
use crate::geom::{EPS, box_corners, finite, is_convex, num, pt, signed_area2};
use crate::model::{MapSpec, Obstacle, Room, ShapeSpec, Vec2, Wall, WallSource};

/// The first of `points` that lies in no room; `None` when all do, or when some room failed
/// its own checks (the answer would not be trustworthy).
fn outside_rooms(points: &[Vec2], rooms: &[Option<Room>]) -> Option<Vec2> {
    if rooms.is_empty() || rooms.iter().any(Option::is_none) {
        return None;
    }
    points
        .iter()
        .copied()
        .find(|p| !rooms.iter().flatten().any(|r| r.contains(*p)))
}

/// The polygon of a shape in counter-clockwise order, or why it is not a valid solid.
fn polygon(shape: &ShapeSpec) -> Result<Vec<Vec2>, String> {
    match shape {
        ShapeSpec::Box {
            center,
            size,
            yaw_rad,
        } => {
            if !finite(*center) || !finite(*size) || !yaw_rad.is_finite() {
                return Err("box has a number that is not finite".into());
            }
            if size[0] <= 0.0 || size[1] <= 0.0 {
                return Err(format!(
                    "box size [{}, {}] must be positive on both sides",
                    num(size[0]),
                    num(size[1])
                ));
            }
            Ok(box_corners(*center, *size, *yaw_rad))
        }
        ShapeSpec::Polygon { points } => {
            if let Some(p) = points.iter().find(|p| !finite(**p)) {
                return Err(format!("polygon point {} is not finite", pt(*p)));
            }
            let mut pts: Vec<Vec2> = Vec::with_capacity(points.len());
            for p in points {
                let repeats = pts
                    .last()
                    .is_some_and(|q| (p[0] - q[0]).hypot(p[1] - q[1]) < EPS);
                if !repeats {
                    pts.push(*p);
                }
            }
            while pts.len() > 1 && {
                let (f, l) = (pts[0], pts[pts.len() - 1]);
                (f[0] - l[0]).hypot(f[1] - l[1]) < EPS
            } {
                pts.pop();
            }
            if pts.len() < 3 {
                return Err(format!(
                    "polygon has {} distinct points; it needs at least 3",
                    pts.len()
                ));
            }
            let area2 = signed_area2(&pts);
            if area2.abs() < EPS {
                return Err("polygon has zero area".into());
            }
            if !is_convex(&pts) {
                return Err("polygon is not convex".into());
            }
            if area2 < 0.0 {
                pts.reverse();
            }
            Ok(pts)
        }
    }
}

/// Check every obstacle; valid ones come back as counter-clockwise polygons.
pub(super) fn obstacles(
    spec: &MapSpec,
    rooms: &[Option<Room>],
    problems: &mut Vec<Problem>,
) -> Vec<Option<Obstacle>> {
    unique_ids(
        "obstacle",
        spec.obstacles.iter().map(|o| o.id.as_str()),
        problems,
    );
    let mut out = Vec::with_capacity(spec.obstacles.len());
    for (i, o) in spec.obstacles.iter().enumerate() {
        let el = element("obstacle", i, &o.id);
        match polygon(&o.shape) {
            Err(reason) => {
                problems.push(Problem::new(el, reason));
                out.push(None);
            }
            Ok(poly) => {
                if let Some(p) = outside_rooms(&poly, rooms) {
                    problems.push(Problem::new(
                        el,
                        format!("vertex {} lies outside every room", pt(p)),
                    ));
                    out.push(None);
                } else {
                    out.push(Some(Obstacle {
                        id: o.id.clone(),
                        polygon: poly,
                    }));
                }
            }
        }
    }
    out
}

/// Check every extra wall; valid ones come back as [`Wall`]s.
pub(super) fn walls(
    spec: &MapSpec,
    rooms: &[Option<Room>],
    problems: &mut Vec<Problem>,
) -> Vec<Option<Wall>> {
    unique_ids("wall", spec.walls.iter().map(|w| w.id.as_str()), problems);
    let mut out = Vec::with_capacity(spec.walls.len());
    for (i, w) in spec.walls.iter().enumerate() {
        let el = element("wall", i, &w.id);
        let reason = if !finite(w.from) || !finite(w.to) {
            Some(format!("end {} or {} is not finite", pt(w.from), pt(w.to)))
        } else if (w.from[0] - w.to[0]).hypot(w.from[1] - w.to[1]) < EPS {
            Some(format!(
                "has zero length (from {} to {})",
                pt(w.from),
                pt(w.to)
            ))
        } else {
            outside_rooms(&[w.from, w.to], rooms)
                .map(|p| format!("end {} lies outside every room", pt(p)))
        };
        match reason {
            Some(r) => {
                problems.push(Problem::new(el, r));
                out.push(None);
            }
            None => out.push(Some(Wall {
                from: w.from,
                to: w.to,
                source: WallSource::Extra(w.id.clone()),
            })),
        }
    }
    out
}
