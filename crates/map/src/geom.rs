//! Small 2-D geometry helpers on plain `[f64; 2]` points (no geometry engine needed here);
//! the distance and box helpers are public for the crates that build or measure maps.

use crate::model::Vec2;

/// Tolerance of geometric comparisons, metres (coordinates are exact multiples of 0.5 m or
/// hand-written decimals, so anything below this is rounding).
pub(crate) const EPS: f64 = 1e-6;

/// The distance from `p` to the segment `a`-`b`.
pub fn dist_point_segment(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * d[0], a[1] + t * d[1]];
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// Twice the signed area of a polygon: positive when the vertices run counter-clockwise.
pub(crate) fn signed_area2(points: &[Vec2]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let a = points[i];
            let b = points[(i + 1) % n];
            a[0] * b[1] - b[0] * a[1]
        })
        .sum()
}

/// The cross product of `b - a` and `c - b`.
fn turn(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
}

/// Whether a polygon with consecutive vertices distinct and non-zero area is convex and simple:
/// every turn has the same sense (straight runs allowed) and the turns add up to one revolution.
pub(crate) fn is_convex(points: &[Vec2]) -> bool {
    let n = points.len();
    if n < 3 {
        return false;
    }
    let sense = signed_area2(points).signum();
    let mut total_rad = 0.0;
    for i in 0..n {
        let a = points[i];
        let b = points[(i + 1) % n];
        let c = points[(i + 2) % n];
        let cross = turn(a, b, c);
        let scale = (b[0] - a[0]).hypot(b[1] - a[1]) * (c[0] - b[0]).hypot(c[1] - b[1]);
        if cross * sense < -EPS * scale {
            return false;
        }
        let dot = (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1]);
        total_rad += cross.atan2(dot);
    }
    (total_rad.abs() - std::f64::consts::TAU).abs() < 1e-6
}

/// Whether `p` lies inside or on the boundary of a convex polygon in counter-clockwise order.
pub(crate) fn in_convex_ccw(p: Vec2, poly: &[Vec2]) -> bool {
    let n = poly.len();
    n >= 3
        && (0..n).all(|i| {
            let a = poly[i];
            let b = poly[(i + 1) % n];
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= -EPS
        })
}

/// The distance from `p` to a convex polygon in counter-clockwise order: 0 inside.
pub(crate) fn dist_point_convex(p: Vec2, poly: &[Vec2]) -> f64 {
    if in_convex_ccw(p, poly) {
        return 0.0;
    }
    let n = poly.len();
    (0..n)
        .map(|i| dist_point_segment(p, poly[i], poly[(i + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

/// The four corners, counter-clockwise, of a `size` box centred at `center` and rotated by
/// `yaw_rad`.
pub fn box_corners(center: Vec2, size: Vec2, yaw_rad: f64) -> Vec<Vec2> {
    let (s, c) = yaw_rad.sin_cos();
    let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
    [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]
        .iter()
        .map(|[x, y]| [center[0] + c * x - s * y, center[1] + s * x + c * y])
        .collect()
}

/// Whether both numbers of a point are finite.
pub(crate) fn finite(p: Vec2) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// A number for messages: at most three decimals, no trailing zeros.
pub(crate) fn num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() >= 1e6 {
        return format!("{v:e}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A point for messages: `(x, y)`.
pub(crate) fn pt(p: Vec2) -> String {
    format!("({}, {})", num(p[0]), num(p[1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convexity() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(is_convex(&square));
        let mut cw = square;
        cw.reverse();
        assert!(is_convex(&cw));
        let dart = [[0.0, 0.0], [2.0, 1.0], [0.0, 2.0], [1.0, 1.0]];
        assert!(!is_convex(&dart));
        // A pentagram turns the same way at every vertex but winds twice.
        let star: Vec<Vec2> = (0..5)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k * 2) / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        assert!(!is_convex(&star));
    }

    #[test]
    fn distances_and_boxes() {
        assert!((dist_point_segment([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]) - 1.0).abs() < 1e-12);
        assert!((dist_point_segment([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]) - 5.0).abs() < 1e-12);
        let b = box_corners([5.0, 5.0], [2.0, 2.0], 0.0);
        assert_eq!(b, vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]);
        assert!(signed_area2(&b) > 0.0);
        assert!(in_convex_ccw([5.0, 5.0], &b));
        assert!((dist_point_convex([8.0, 5.0], &b) - 2.0).abs() < 1e-12);
        assert_eq!(num(2.50), "2.5");
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(-0.0001), "0");
        assert_eq!(pt([10.0, 0.125]), "(10, 0.125)");
    }
}
