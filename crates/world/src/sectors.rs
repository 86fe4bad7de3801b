//! The 8 exploration sectors around a vehicle, filled from an R-tree of cell centres.
//!
//! Boundary convention: sector k holds the body angles [45k - 22.5, 45k + 22.5) degrees,
//! counter-clockwise from body x: the clockwise edge belongs to the sector, the counter-clockwise
//! edge to the next one (so body angle 22.5 degrees is in sector 1, -22.5 degrees in sector 0,
//! 180 degrees in sector 4). A cell exactly at the vehicle's position counts in sector 0. Angles
//! are compared without `atan2`: the offset is rotated by 22.5 degrees minus the yaw and its
//! octant read from signs and a comparison of |x| and |y| (exact up to one rounding of the
//! rotation, about 1e-16 rad).

use rstar::primitives::GeomWithData;
use rstar::{ParentNode, RTree, RTreeNode};
use scoutflow_map::Vec2;
use scoutflow_msg::{Pose2, SECTORS};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A cell centre in an R-tree with its index (room-local cell index or path index).
pub(crate) type CellPoint = GeomWithData<[f64; 2], usize>;

pub(crate) const HALF_SECTOR_RAD: f64 = std::f64::consts::PI / 8.0;

/// The octant [45k, 45k + 45) degrees holding the direction (x, y); the zero vector gives 0.
pub(crate) fn octant(x: f64, y: f64) -> usize {
    if y >= 0.0 {
        if x > 0.0 {
            if y < x { 0 } else { 1 }
        } else if y > 0.0 {
            if y > -x { 2 } else { 3 }
        } else if x < 0.0 {
            4
        } else {
            0
        }
    } else if x < 0.0 {
        if y > x { 4 } else { 5 }
    } else if -y > x {
        6
    } else {
        7
    }
}

/// The sector of a world-frame offset `d` seen from heading `(cos, sin)` of (22.5 deg - yaw).
#[inline]
pub(crate) fn sector_of(rot: (f64, f64), d: Vec2) -> usize {
    let (c, s) = rot;
    octant(c * d[0] - s * d[1], s * d[0] + c * d[1])
}

/// The body-frame sector (0..8) of world point `p` seen from `pose`.
pub fn sector_index(pose: &Pose2, p: Vec2) -> usize {
    let (s, c) = (HALF_SECTOR_RAD - pose.yaw_rad).sin_cos();
    sector_of((c, s), [p[0] - pose.x_m, p[1] - pose.y_m])
}

/// A rotation (cos, sin) by `a` radians.
pub(crate) fn rot(a: f64) -> (f64, f64) {
    let (s, c) = a.sin_cos();
    (c, s)
}

/// Rotation slack when bounding the sectors a box can reach (keeps the pruning conservative
/// against rounding at sector edges).
pub(crate) const SLACK_RAD: f64 = 1e-9;

/// The sectors (bit k for sector k) that the box `[lo, hi]` can reach from `p`: all of them
/// when `p` lies in the box, else the shortest cyclic run covering its corners' sectors (seen
/// from outside, a box spans less than 180 degrees, its extreme directions at corners).
pub(crate) fn box_mask(lo: Vec2, hi: Vec2, p: Vec2, rots: &[(f64, f64); 2]) -> u8 {
    if p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1] {
        return 0xFF;
    }
    let mut bits = 0u8;
    for c in [lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]] {
        let d = [c[0] - p[0], c[1] - p[1]];
        for r in rots {
            bits |= 1 << sector_of(*r, d);
        }
    }
    cyclic_hull(bits)
}

/// The shortest cyclic run of sectors holding every set bit of `bits`.
fn cyclic_hull(bits: u8) -> u8 {
    let mut best = (usize::MAX, 0u8);
    for s in (0..SECTORS).filter(|s| bits & (1 << s) != 0) {
        let len = (0..SECTORS)
            .filter(|b| bits & (1 << b) != 0)
            .map(|b| (b + SECTORS - s) % SECTORS + 1)
            .max()
            .unwrap_or(1);
        if len < best.0 {
            let run = (0..len).fold(0u8, |m, j| m | 1 << ((s + j) % SECTORS));
            best = (len, run);
        }
    }
    best.1
}

/// A heap entry: a subtree or a point, by squared distance (ties by push order).
struct Entry<'a> {
    d2: f64,
    seq: u32,
    item: Item<'a>,
}

enum Item<'a> {
    Node(&'a ParentNode<CellPoint>, u8),
    Point(Vec2, usize),
}

impl PartialEq for Entry<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry<'_> {}
impl PartialOrd for Entry<'_> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry<'_> {
    /// Reversed, so that `BinaryHeap` pops the nearest first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.d2.total_cmp(&self.d2).then(other.seq.cmp(&self.seq))
    }
}

/// Fills `out` with, per sector, the distance from `pose` to the nearest point of `tree` in it,
/// or `empty_m` where the sector has none; returns the nearest point overall, if any.
///
/// A nearest-neighbour walk of the R-tree (best first, as `nearest_neighbor_iter`) that fills
/// the sectors in order of distance and prunes every subtree whose box reaches only sectors
/// already filled (a sector whose wedge misses the box cannot hold one of its points). It
/// ends when all 8 sectors are filled or nothing that could fill one is left.
pub(crate) fn fill_sectors(
    tree: &RTree<CellPoint>,
    pose: &Pose2,
    empty_m: f32,
    out: &mut [f32; SECTORS],
) -> Option<Vec2> {
    fill_sectors_in(tree, None, pose, empty_m, out)
}

/// [`fill_sectors`] over the points of `tree` inside the box `region` (`[lo, hi]`, edges
/// included) only; `None`: every point.
pub(crate) fn fill_sectors_in(
    tree: &RTree<CellPoint>,
    region: Option<(Vec2, Vec2)>,
    pose: &Pose2,
    empty_m: f32,
    out: &mut [f32; SECTORS],
) -> Option<Vec2> {
    let inside = |q: Vec2| {
        region
            .is_none_or(|(lo, hi)| q[0] >= lo[0] && q[0] <= hi[0] && q[1] >= lo[1] && q[1] <= hi[1])
    };
    let meets = |l: Vec2, u: Vec2| {
        region
            .is_none_or(|(lo, hi)| l[0] <= hi[0] && u[0] >= lo[0] && l[1] <= hi[1] && u[1] >= lo[1])
    };
    out.fill(empty_m);
    let p = pose.position();
    if tree.size() == 0 || !(p[0].is_finite() && p[1].is_finite() && pose.yaw_rad.is_finite()) {
        return None;
    }
    let base = HALF_SECTOR_RAD - pose.yaw_rad;
    let exact = rot(base);
    let rots = [rot(base - SLACK_RAD), rot(base + SLACK_RAD)];
    let mut open = 0xFFu8;
    let mut nearest = None;
    let mut seq = 0u32;
    let mut heap = BinaryHeap::with_capacity(64);
    let root = tree.root();
    let env = root.envelope();
    heap.push(Entry {
        d2: env.distance_2(&p),
        seq,
        item: Item::Node(root, 0xFF),
    });
    while let Some(Entry { d2, item, .. }) = heap.pop() {
        match item {
            Item::Point(q, k) => {
                if open & (1 << k) == 0 {
                    continue;
                }
                nearest.get_or_insert(q);
                out[k] = d2.sqrt() as f32;
                open &= !(1 << k);
                if open == 0 {
                    break;
                }
            }
            Item::Node(node, mask) => {
                if mask & open == 0 {
                    continue;
                }
                for child in node.children() {
                    seq += 1;
                    match child {
                        RTreeNode::Leaf(point) => {
                            let q = *point.geom();
                            if !inside(q) {
                                continue;
                            }
                            let d = [q[0] - p[0], q[1] - p[1]];
                            let k = sector_of(exact, d);
                            if open & (1 << k) != 0 {
                                heap.push(Entry {
                                    d2: d[0] * d[0] + d[1] * d[1],
                                    seq,
                                    item: Item::Point(q, k),
                                });
                            }
                        }
                        RTreeNode::Parent(sub) => {
                            let env = sub.envelope();
                            if !meets(env.lower(), env.upper()) {
                                continue;
                            }
                            let m = box_mask(env.lower(), env.upper(), p, &rots) & open;
                            if m != 0 {
                                heap.push(Entry {
                                    d2: env.distance_2(&p),
                                    seq,
                                    item: Item::Node(sub, m),
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    nearest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn octants_half_open() {
        let cases = [
            ((1.0, 0.0), 0),
            ((1.0, 1.0), 1),
            ((0.0, 1.0), 2),
            ((-1.0, 1.0), 3),
            ((-1.0, 0.0), 4),
            ((-1.0, -1.0), 5),
            ((0.0, -1.0), 6),
            ((1.0, -1.0), 7),
            ((0.0, 0.0), 0),
            ((1.0, 0.999), 0),
            ((-1.0, -0.999), 4),
        ];
        for ((x, y), k) in cases {
            assert_eq!(octant(x, y), k, "({x}, {y})");
        }
    }

    #[test]
    fn cyclic_hull_wraps() {
        assert_eq!(cyclic_hull(0b1000_0001), 0b1000_0001);
        assert_eq!(cyclic_hull(0b0000_0101), 0b0000_0111);
        assert_eq!(cyclic_hull(0b1000_0010), 0b1000_0011);
        assert_eq!(cyclic_hull(0), 0);
    }

    #[test]
    fn box_mask_from_outside_and_inside() {
        let rots = [rot(HALF_SECTOR_RAD), rot(HALF_SECTOR_RAD)];
        // A box straight ahead (+x) at yaw 0: sector 0 only.
        assert_eq!(
            box_mask([2.0, -0.1], [3.0, 0.1], [0.0, 0.0], &rots),
            0b0000_0001
        );
        // A box spanning +x to +y: sectors 0, 1, 2.
        assert_eq!(
            box_mask([0.5, 0.5], [3.0, 3.0], [0.0, 0.0], &rots) & 0b111,
            0b111
        );
        assert_eq!(box_mask([-1.0, -1.0], [1.0, 1.0], [0.0, 0.0], &rots), 0xFF);
    }
}
