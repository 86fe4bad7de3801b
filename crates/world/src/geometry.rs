//! The solids of a map for `parry2d` queries: walls as thick rectangles (cuboids), obstacles as
//! convex polygons, other vehicles as discs.
//!
//! Ray casts are brute force over the solids whose bounding box lies within reach (FACTS.md:
//! BVH ray casts in parry 0.31 can miss a ray through a segment endpoint). Walls use parry's
//! cuboid slab test; obstacles use an exact Cyrus-Beck clip against the polygon's edges (parry's
//! `ConvexPolygon` ray cast is an iterative GJK, slower and only approximate); distances and
//! containment use parry's point queries.

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query::{PointQuery, Ray, RayCast};
use parry2d_f64::shape::{Ball, ConvexPolygon, Cuboid, Segment};
use scoutflow_map::{Map, Vec2};

/// An axis-aligned box, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Aabb2 {
    pub min: Vec2,
    pub max: Vec2,
}

impl Aabb2 {
    fn of_points(points: &[Vec2]) -> Self {
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for p in points {
            for k in 0..2 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        Self { min, max }
    }

    /// Squared distance from `p` to the box (0 inside).
    pub fn distance_2(&self, p: Vec2) -> f64 {
        let dx = (self.min[0] - p[0]).max(0.0).max(p[0] - self.max[0]);
        let dy = (self.min[1] - p[1]).max(0.0).max(p[1] - self.max[1]);
        dx * dx + dy * dy
    }

    /// Whether two boxes overlap (boundaries included).
    pub fn overlaps(&self, other: &Aabb2) -> bool {
        self.min[0] <= other.max[0]
            && other.min[0] <= self.max[0]
            && self.min[1] <= other.max[1]
            && other.min[1] <= self.max[1]
    }
}

/// A wall: a rectangle of the map's thickness centred on the segment, extended by half the
/// thickness at each end.
#[derive(Debug, Clone)]
pub(crate) struct WallSolid {
    pub pose: Pose,
    pub cuboid: Cuboid,
    pub aabb: Aabb2,
    /// Centre line extended by half the thickness at each end (the line-of-sight test).
    pub from: Vec2,
    pub to: Vec2,
    /// The rectangle's corners (for [`Cone`]).
    pub corners: [Vec2; 4],
}

/// An obstacle: a convex polygon (counter-clockwise) with its outward edge normals.
#[derive(Debug, Clone)]
pub(crate) struct ObstacleSolid {
    pub polygon: Option<ConvexPolygon>,
    pub vertices: Vec<Vec2>,
    /// Per edge i (vertex i to i+1): outward normal n and offset c, inside is n.p <= c.
    pub planes: Vec<(Vec2, f64)>,
    pub aabb: Aabb2,
}

/// Every solid of a map.
#[derive(Debug, Clone, Default)]
pub(crate) struct Solids {
    pub walls: Vec<WallSolid>,
    pub obstacles: Vec<ObstacleSolid>,
}

fn v(p: Vec2) -> Vector {
    Vector::new(p[0], p[1])
}

impl WallSolid {
    fn new(from: Vec2, to: Vec2, thickness_m: f64) -> Self {
        let half_t = 0.5 * thickness_m.max(0.0);
        let d = [to[0] - from[0], to[1] - from[1]];
        let len = d[0].hypot(d[1]);
        let u = if len > 0.0 {
            [d[0] / len, d[1] / len]
        } else {
            [1.0, 0.0]
        };
        let center = [0.5 * (from[0] + to[0]), 0.5 * (from[1] + to[1])];
        let angle = u[1].atan2(u[0]);
        let half_len = 0.5 * len + half_t;
        let cuboid = Cuboid::new(Vector::new(half_len, half_t));
        let pose = Pose::new(v(center), angle);
        let n = [-u[1], u[0]];
        let corners = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)].map(|(a, b)| {
            [
                center[0] + a * half_len * u[0] + b * half_t * n[0],
                center[1] + a * half_len * u[1] + b * half_t * n[1],
            ]
        });
        Self {
            pose,
            cuboid,
            aabb: Aabb2::of_points(&corners),
            from: [from[0] - half_t * u[0], from[1] - half_t * u[1]],
            to: [to[0] + half_t * u[0], to[1] + half_t * u[1]],
            corners,
        }
    }
}

impl WallSolid {
    /// Distance from `p` to the wall's rectangle (0 inside).
    pub fn distance(&self, p: Vec2) -> f64 {
        self.cuboid.distance_to_point(&self.pose, v(p), true)
    }
}

impl ObstacleSolid {
    fn new(polygon: &[Vec2]) -> Self {
        let mut vertices = polygon.to_vec();
        // Make the order counter-clockwise whatever the input (shoelace sign).
        let n = vertices.len();
        let area2: f64 = (0..n)
            .map(|i| {
                let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        if area2 < 0.0 {
            vertices.reverse();
        }
        let planes = (0..n)
            .filter_map(|i| {
                let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                let e = [b[0] - a[0], b[1] - a[1]];
                let len = e[0].hypot(e[1]);
                (len > 0.0).then(|| {
                    let nrm = [e[1] / len, -e[0] / len];
                    (nrm, nrm[0] * a[0] + nrm[1] * a[1])
                })
            })
            .collect();
        let polygon = ConvexPolygon::from_convex_polyline(vertices.iter().map(|p| v(*p)).collect());
        Self {
            polygon,
            aabb: Aabb2::of_points(&vertices),
            vertices,
            planes,
        }
    }

    /// Whether `p` lies inside or on the polygon.
    pub fn contains(&self, p: Vec2) -> bool {
        !self.planes.is_empty()
            && self
                .planes
                .iter()
                .all(|(n, c)| n[0] * p[0] + n[1] * p[1] <= *c)
    }

    /// Distance from `p` to the polygon (0 inside).
    pub fn distance(&self, p: Vec2) -> f64 {
        if self.contains(p) {
            return 0.0;
        }
        match &self.polygon {
            Some(poly) => poly.distance_to_local_point(v(p), true),
            None => self
                .vertices
                .iter()
                .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// Distance along the unit ray `origin + t dir` to the polygon, if below `max_t`
    /// (0 when the origin is inside). Cyrus-Beck clipping.
    pub fn ray(&self, origin: Vec2, dir: Vec2, max_t: f64) -> Option<f64> {
        if self.planes.is_empty() {
            return None;
        }
        let (mut t0, mut t1) = (0.0_f64, max_t);
        for (n, c) in &self.planes {
            let denom = n[0] * dir[0] + n[1] * dir[1];
            let dist = c - (n[0] * origin[0] + n[1] * origin[1]);
            if denom == 0.0 {
                if dist < 0.0 {
                    return None;
                }
            } else {
                let t = dist / denom;
                if denom < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some(t0)
    }
}

impl Solids {
    /// The solids of a map.
    pub fn new(map: &Map) -> Self {
        Self {
            walls: map
                .walls
                .iter()
                .map(|w| WallSolid::new(w.from, w.to, map.wall_thickness_m))
                .collect(),
            obstacles: map
                .obstacles
                .iter()
                .map(|o| ObstacleSolid::new(&o.polygon))
                .collect(),
        }
    }

    /// Whether `p` lies inside (or on) a wall rectangle.
    pub fn in_wall(&self, p: Vec2) -> bool {
        self.walls
            .iter()
            .any(|w| w.aabb.distance_2(p) == 0.0 && w.cuboid.contains_point(&w.pose, v(p)))
    }

    /// Whether `p` lies inside (or on) an obstacle.
    pub fn in_obstacle(&self, p: Vec2) -> bool {
        self.obstacles
            .iter()
            .any(|o| o.aabb.distance_2(p) == 0.0 && o.contains(p))
    }

    /// Distance from `p` to the nearest wall or obstacle surface, or `limit` if none is nearer.
    pub fn clearance_below(&self, p: Vec2, limit: f64) -> f64 {
        let mut best = limit;
        let pt = v(p);
        for w in &self.walls {
            if w.aabb.distance_2(p) < best * best {
                best = best.min(w.cuboid.distance_to_point(&w.pose, pt, true));
            }
        }
        for o in &self.obstacles {
            if o.aabb.distance_2(p) < best * best {
                best = best.min(o.distance(p));
            }
        }
        best
    }

    /// Distance from the segment `a`-`b` to the nearest wall or obstacle surface (parry's
    /// segment-to-convex distance), or `limit` if none is nearer; 0 where the segment touches or
    /// crosses a solid. A non-finite end gives 0.
    pub fn segment_clearance(&self, a: Vec2, b: Vec2, limit: f64) -> f64 {
        if !(a[0].is_finite() && a[1].is_finite() && b[0].is_finite() && b[1].is_finite()) {
            return 0.0;
        }
        let seg_box = Aabb2 {
            min: [a[0].min(b[0]), a[1].min(b[1])],
            max: [a[0].max(b[0]), a[1].max(b[1])],
        };
        let segment = Segment::new(v(a), v(b));
        let identity = Pose::IDENTITY;
        let mut best = limit;
        for w in &self.walls {
            if box_gap_2(&w.aabb, &seg_box) < best * best {
                let d = parry2d_f64::query::distance(&identity, &segment, &w.pose, &w.cuboid)
                    .map_or(0.0, |d| d.distance);
                best = best.min(d);
            }
        }
        for o in &self.obstacles {
            if box_gap_2(&o.aabb, &seg_box) < best * best {
                let d = match &o.polygon {
                    Some(poly) => {
                        parry2d_f64::query::distance(&identity, &segment, &identity, poly)
                            .map_or(0.0, |d| d.distance)
                    }
                    None => o
                        .vertices
                        .iter()
                        .map(|q| scoutflow_map::geom::dist_point_segment(*q, a, b))
                        .fold(f64::INFINITY, f64::min),
                };
                // A segment wholly inside a polygon is 0 away from it (parry measures surfaces
                // of solids, so this only guards a degenerate polygon).
                let d = if o.contains(a) || o.contains(b) {
                    0.0
                } else {
                    d
                };
                best = best.min(d);
            }
        }
        best
    }

    /// Casts `dirs.len()` unit rays from `origin`, writing the clipped distances to `out`.
    pub fn cast_rays(
        &self,
        origin: Vec2,
        dirs: &[Vec2],
        others: &[Vec2],
        radius_m: f64,
        max_m: f64,
        out: &mut [f64],
    ) {
        out.iter_mut().for_each(|d| *d = max_m);
        let max2 = max_m * max_m;
        let o = v(origin);
        for w in self
            .walls
            .iter()
            .filter(|w| w.aabb.distance_2(origin) <= max2)
        {
            let cone = Cone::new(&w.corners, &w.aabb, origin);
            // The ray in the cuboid's frame, rotated once per ray below.
            let local_o = w.pose.inverse_transform_point(o);
            for (d, best) in dirs.iter().zip(out.iter_mut()) {
                if cone.as_ref().is_some_and(|c| c.misses(*d)) {
                    continue;
                }
                let local_d = w.pose.inverse_transform_vector(v(*d));
                let ray = Ray::new(local_o, local_d);
                if let Some(t) = w.cuboid.cast_local_ray(&ray, *best, true) {
                    *best = best.min(t);
                }
            }
        }
        for ob in self
            .obstacles
            .iter()
            .filter(|ob| ob.aabb.distance_2(origin) <= max2)
        {
            let cone = Cone::new(&ob.vertices, &ob.aabb, origin);
            for (d, best) in dirs.iter().zip(out.iter_mut()) {
                if cone.as_ref().is_some_and(|c| c.misses(*d)) {
                    continue;
                }
                if let Some(t) = ob.ray(origin, *d, *best) {
                    *best = best.min(t);
                }
            }
        }
        let ball = Ball::new(radius_m.max(0.0));
        let reach = max_m + radius_m.max(0.0);
        for c in others {
            let rel = [c[0] - origin[0], c[1] - origin[1]];
            let d2 = rel[0] * rel[0] + rel[1] * rel[1];
            if d2.is_nan() || d2 > reach * reach {
                continue;
            }
            let pose = Pose::from_translation(v(*c));
            for (d, best) in dirs.iter().zip(out.iter_mut()) {
                if let Some(t) = ball.cast_ray(&pose, &Ray::new(o, v(*d)), *best, true) {
                    *best = best.min(t);
                }
            }
        }
    }

    /// Whether segment `a`-`b` crosses the (extended) centre line of a wall, endpoints included.
    pub fn wall_between(&self, a: Vec2, b: Vec2, walls: impl Iterator<Item = usize>) -> bool {
        let seg = Aabb2 {
            min: [a[0].min(b[0]), a[1].min(b[1])],
            max: [a[0].max(b[0]), a[1].max(b[1])],
        };
        walls
            .filter_map(|i| self.walls.get(i))
            .filter(|w| w.aabb.overlaps(&seg))
            .any(|w| segments_intersect(a, b, w.from, w.to))
    }
}

/// Most vertices a [`Cone`] takes (the generated obstacles have at most 7).
const CONE_MAX: usize = 8;

/// The directions from a ray origin in which a convex solid lies: the wedge between its two
/// extreme vertices, widened by a margin, so that the exact cast (parry's slab test for a wall,
/// the Cyrus-Beck clip for an obstacle) is left out only for rays that cannot meet the solid.
///
/// From an origin at least 1 mm outside the solid's box, the solid subtends less than 180
/// degrees and a ray meets it only between its extreme vertices `a` and `b` (`a x d >= 0` and
/// `d x b >= 0`). Both tests allow a margin of 1e-9 |offset| (1e-9 rad), some million times the
/// rounding of either computation, so a ray the exact cast could hit is never left out: the
/// hazard rays are the same, bit for bit. Nearer, every ray is cast. Cast from a room's walls,
/// most rays meet one or two walls' wedges (callgrind: the casts were 24 k of the iris search
/// step's 88 k instructions).
struct Cone {
    a: Vec2,
    b: Vec2,
    margin_a: f64,
    margin_b: f64,
}

impl Cone {
    /// The wedge of `vertices` (inside the box `aabb`) from `origin` (finite); `None` (cast
    /// every ray) from within 1 mm of the box, or for more than [`CONE_MAX`] vertices.
    fn new(vertices: &[Vec2], aabb: &Aabb2, origin: Vec2) -> Option<Self> {
        if vertices.is_empty() || vertices.len() > CONE_MAX || aabb.distance_2(origin) < 1e-6 {
            return None;
        }
        let mut v = [[0.0; 2]; CONE_MAX];
        for (o, q) in v.iter_mut().zip(vertices) {
            *o = [q[0] - origin[0], q[1] - origin[1]];
        }
        let v = &v[..vertices.len()];
        let cross = |p: Vec2, q: Vec2| p[0] * q[1] - p[1] * q[0];
        let norm1 = |p: Vec2| p[0].abs() + p[1].abs();
        // The extreme vertices: every other vertex counter-clockwise of `a`, clockwise of `b`
        // (up to a rounding-sized tolerance; the wedge's margin is a thousand times wider).
        let tol = |p: Vec2, q: Vec2| 1e-12 * norm1(p) * norm1(q);
        let a = *v
            .iter()
            .find(|&&p| v.iter().all(|&q| cross(p, q) >= -tol(p, q)))?;
        let b = *v
            .iter()
            .find(|&&p| v.iter().all(|&q| cross(q, p) >= -tol(p, q)))?;
        Some(Self {
            a,
            b,
            margin_a: 1e-9 * norm1(a),
            margin_b: 1e-9 * norm1(b),
        })
    }

    /// Whether the unit ray along `dir` surely misses the solid.
    fn misses(&self, dir: Vec2) -> bool {
        self.a[0] * dir[1] - self.a[1] * dir[0] < -self.margin_a
            || dir[0] * self.b[1] - dir[1] * self.b[0] < -self.margin_b
    }
}

/// Squared gap between two boxes (0 where they overlap).
fn box_gap_2(p: &Aabb2, q: &Aabb2) -> f64 {
    let dx = (p.min[0] - q.max[0]).max(0.0).max(q.min[0] - p.max[0]);
    let dy = (p.min[1] - q.max[1]).max(0.0).max(q.min[1] - p.max[1]);
    dx * dx + dy * dy
}

fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn on_segment(a: Vec2, b: Vec2, p: Vec2) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Closed segment intersection (touching counts), exact orientation signs.
pub(crate) fn segments_intersect(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyrus_beck_matches_parry_on_a_pentagon() {
        let pts = [[1.0, 0.0], [3.0, 0.5], [3.5, 2.0], [2.0, 3.0], [0.5, 1.5]];
        let ob = ObstacleSolid::new(&pts);
        let poly = ob.polygon.clone().expect("convex");
        for k in 0..72 {
            let (s, c) = (k as f64 * 5f64.to_radians()).sin_cos();
            let origin = [-1.0 + 0.05 * k as f64, 1.2];
            let ours = ob.ray(origin, [c, s], 10.0);
            let theirs = poly.cast_local_ray(&Ray::new(v(origin), Vector::new(c, s)), 10.0, true);
            match (ours, theirs) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-6, "ray {k}: {a} vs {b}"),
                (None, None) => {}
                other => panic!("ray {k}: {other:?}"),
            }
        }
    }

    /// Wherever the wedge test leaves a ray out, the exact cast finds nothing: origins
    /// inside, on, just off (1 mm to 5 cm) and around walls of any angle and obstacles, rays
    /// every 1 degree and through the vertices themselves.
    #[test]
    fn a_ray_the_wedge_leaves_out_hits_nothing() {
        let mut seed = 11u64;
        let mut unit = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let walls = [
            WallSolid::new([0.0, 0.0], [10.0, 0.0], 0.1),
            WallSolid::new([10.0, 0.0], [10.0, 10.0], 0.1),
            WallSolid::new([1.0, 2.0], [4.0, 6.5], 0.1),
            WallSolid::new([3.0, 3.0], [3.0, 3.0], 0.1),
        ];
        let obstacles = [
            ObstacleSolid::new(&[[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]),
            ObstacleSolid::new(&[[7.0, 1.0], [8.5, 1.4], [8.9, 2.9], [7.6, 3.3], [6.8, 2.2]]),
        ];
        let (mut left_out, mut cast) = (0, 0);
        for k in 0..4000 {
            let origin = if k % 4 == 0 {
                // On a vertex or an edge, exactly.
                let w = &walls[k / 4 % walls.len()];
                let (a, b) = (w.corners[k % 3], w.corners[(k + 1) % 4]);
                let t = [0.0, 0.5, 1.0][k / 16 % 3];
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            } else if k % 4 == 1 {
                // Just off a vertex or an edge: 1 mm to 5 cm, where a wedge opens to almost
                // 180 degrees.
                let w = &walls[k / 4 % walls.len()];
                let (a, b) = (w.corners[k % 3], w.corners[(k + 1) % 4]);
                let t = unit();
                let (s, c) = (unit() * std::f64::consts::TAU).sin_cos();
                let r = 1e-3 + unit() * 0.05;
                [
                    a[0] + t * (b[0] - a[0]) + r * c,
                    a[1] + t * (b[1] - a[1]) + r * s,
                ]
            } else {
                [unit() * 12.0 - 1.0, unit() * 12.0 - 1.0]
            };
            let mut dirs: Vec<Vec2> = (0..360)
                .map(|a| {
                    let (s, c) = (f64::from(a) + unit()).to_radians().sin_cos();
                    [c, s]
                })
                .collect();
            for q in walls
                .iter()
                .flat_map(|w| w.corners)
                .chain(obstacles.iter().flat_map(|o| o.vertices.clone()))
            {
                let d = [q[0] - origin[0], q[1] - origin[1]];
                let n = d[0].hypot(d[1]);
                if n > 0.0 {
                    dirs.push([d[0] / n, d[1] / n]);
                }
            }
            for w in &walls {
                let cone = Cone::new(&w.corners, &w.aabb, origin);
                let local_o = w.pose.inverse_transform_point(v(origin));
                for d in &dirs {
                    let ray = Ray::new(local_o, w.pose.inverse_transform_vector(v(*d)));
                    let hit = w.cuboid.cast_local_ray(&ray, 20.0, true);
                    cast += 1;
                    if cone.as_ref().is_some_and(|c| c.misses(*d)) {
                        left_out += 1;
                        assert_eq!(
                            hit, None,
                            "wall {:?} from {origin:?} along {d:?}",
                            w.corners
                        );
                    }
                }
            }
            for o in &obstacles {
                let cone = Cone::new(&o.vertices, &o.aabb, origin);
                for d in &dirs {
                    cast += 1;
                    if cone.as_ref().is_some_and(|c| c.misses(*d)) {
                        left_out += 1;
                        assert_eq!(o.ray(origin, *d, 20.0), None, "{origin:?} along {d:?}");
                    }
                }
            }
        }
        assert!(left_out > cast / 2, "{left_out} of {cast} left out");
    }

    #[test]
    fn clockwise_polygons_are_reoriented() {
        let ob = ObstacleSolid::new(&[[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]);
        assert!(ob.contains([0.5, 0.5]));
        assert!(!ob.contains([1.5, 0.5]));
        assert!((ob.distance([2.0, 0.5]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn segment_intersection_touching_counts() {
        assert!(segments_intersect(
            [0.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [2.0, 0.0]
        ));
        assert!(segments_intersect(
            [0.0, 0.0],
            [1.0, 1.0],
            [1.0, 1.0],
            [2.0, 0.0]
        ));
        assert!(!segments_intersect(
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [1.0, 1.0]
        ));
        assert!(segments_intersect(
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [3.0, 0.0]
        ));
    }
}
