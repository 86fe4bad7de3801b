//! A room's unexplored explorable cells grouped in square tiles of cells, for the two questions
//! asked of them on every tick: the nearest cell per exploration sector (the search observation)
//! and whether any cell lies within the view radius at all (before the R-tree is asked which).
//!
//! Both answers are exact, the same numbers as a scan of every cell: a tile is skipped only when
//! a lower bound on its cells' squared distance (its box's, computed with the same roundings,
//! hence never above a cell's own) proves that none of them can matter.

use crate::Cell;
use crate::sectors::{HALF_SECTOR_RAD, SLACK_RAD, rot, sector_of};
use scoutflow_map::Vec2;
use scoutflow_msg::{Pose2, SECTORS};

/// At most this many tiles per room (tiles grow for larger rooms), so that the tile order fits a
/// stack array.
const MAX_TILES: usize = 64;

/// Cells per tile side in rooms of up to 8 tiles a side (2 m x 2 m tiles of 0.5 m cells).
const MIN_TILE_CELLS: usize = 4;

/// The unexplored explorable cells of one room, tile by tile.
#[derive(Debug, Clone)]
pub(crate) struct OpenTiles {
    /// Cells per tile side.
    side: usize,
    /// Tiles along x.
    tiles_x: usize,
    /// Cells of the room along x.
    nx: usize,
    /// Per tile: the box spanned by the centres of all its cells (explored or not).
    lo: Vec<Vec2>,
    hi: Vec<Vec2>,
    /// Per tile: where its cells start in `x`, `y`, `cell`, and how many are still unexplored
    /// (the first `len[t]` of its slots).
    start: Vec<usize>,
    len: Vec<usize>,
    x: Vec<f64>,
    y: Vec<f64>,
    cell: Vec<usize>,
}

impl OpenTiles {
    /// Every explorable cell of a room of `nx` x `ny` cells (`cells` row-major), unexplored.
    pub fn new(cells: &[Cell], nx: usize, ny: usize) -> Self {
        let side = MIN_TILE_CELLS.max(nx.max(ny).div_ceil(8));
        let (tiles_x, tiles_y) = (nx.div_ceil(side), ny.div_ceil(side));
        let n = tiles_x * tiles_y;
        debug_assert!(n <= MAX_TILES);
        let mut t = Self {
            side,
            tiles_x,
            nx,
            lo: Vec::with_capacity(n),
            hi: Vec::with_capacity(n),
            start: Vec::with_capacity(n),
            len: Vec::with_capacity(n),
            x: Vec::new(),
            y: Vec::new(),
            cell: Vec::new(),
        };
        for tj in 0..tiles_y {
            for ti in 0..tiles_x {
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                let start = t.x.len();
                for j in tj * side..((tj + 1) * side).min(ny) {
                    for i in ti * side..((ti + 1) * side).min(nx) {
                        let k = j * nx + i;
                        let Some(c) = cells.get(k) else { continue };
                        for a in 0..2 {
                            lo[a] = lo[a].min(c.center[a]);
                            hi[a] = hi[a].max(c.center[a]);
                        }
                        if c.explorable {
                            t.x.push(c.center[0]);
                            t.y.push(c.center[1]);
                            t.cell.push(k);
                        }
                    }
                }
                t.lo.push(lo);
                t.hi.push(hi);
                t.start.push(start);
                t.len.push(t.x.len() - start);
            }
        }
        t
    }

    /// The tile holding cell `cell` (row-major index in its room).
    fn tile_of(&self, cell: usize) -> usize {
        let (i, j) = (cell % self.nx.max(1), cell / self.nx.max(1));
        (j / self.side) * self.tiles_x + i / self.side
    }

    /// Bit `t % 64` for the tile of `cell`: the dirty mask [`OpenTiles::forget`] takes.
    pub fn dirty_bit(&self, cell: usize) -> u64 {
        1 << (self.tile_of(cell) % 64)
    }

    /// Takes the cells flagged in `explored` out of the tiles marked in `dirty` (bit `t % 64`
    /// for tile t), keeping the order of the others.
    pub fn forget(&mut self, explored: &[bool], dirty: u64) {
        for t in 0..self.len.len() {
            if dirty & (1 << (t % 64)) == 0 {
                continue;
            }
            let (s, n) = (self.start[t], self.len[t]);
            let mut k = s;
            for i in s..s + n {
                let c = self.cell[i];
                if !explored.get(c).copied().unwrap_or(true) {
                    self.x[k] = self.x[i];
                    self.y[k] = self.y[i];
                    self.cell[k] = c;
                    k += 1;
                }
            }
            self.len[t] = k - s;
        }
    }

    /// Whether no unexplored cell is left.
    pub fn is_empty(&self) -> bool {
        self.len.iter().all(|&n| n == 0)
    }

    /// The squared distance from `p` to the box of tile t: never above the squared distance
    /// `dx * dx + dy * dy` of one of its cells (the same roundings of the larger offsets).
    fn lower_bound_2(&self, t: usize, p: Vec2) -> f64 {
        let (lo, hi) = (self.lo[t], self.hi[t]);
        let dx = (lo[0] - p[0]).max(0.0).max(p[0] - hi[0]);
        let dy = (lo[1] - p[1]).max(0.0).max(p[1] - hi[1]);
        dx * dx + dy * dy
    }

    /// Whether an unexplored cell's centre `q` lies within `r2` of `c` by the test the view
    /// marking uses (`dx * dx + dy * dy <= r2`, offsets `q - c`).
    pub fn any_within(&self, c: Vec2, r2: f64) -> bool {
        (0..self.len.len()).any(|t| {
            let (s, n) = (self.start[t], self.len[t]);
            n > 0
                && self.lower_bound_2(t, c) <= r2
                && self.x[s..s + n]
                    .iter()
                    .zip(&self.y[s..s + n])
                    .any(|(&x, &y)| {
                        let (dx, dy) = (x - c[0], y - c[1]);
                        dx * dx + dy * dy <= r2
                    })
        })
    }

    /// Fills `out` with, per sector, the distance from `pose` to the nearest unexplored cell in
    /// it (only those inside the box `region`, edges included, if given), or `empty_m` where
    /// the sector has none.
    ///
    /// The same numbers as the R-tree's best-first walk ([`crate::sectors::fill_sectors_in`]),
    /// bit for bit: each cell's sector and squared distance are the same expressions and the
    /// least squared distance wins. Tiles are visited nearest first and one is skipped when
    /// each sector its box can reach ([`reach_mask`]) already holds a cell no farther than the
    /// box; once no sector can gain from the nearest tile left, none can gain from any.
    pub fn fill_sectors(
        &self,
        region: Option<(Vec2, Vec2)>,
        pose: &Pose2,
        empty_m: f32,
        out: &mut [f32; SECTORS],
    ) {
        out.fill(empty_m);
        let p = pose.position();
        if self.is_empty() || !(p[0].is_finite() && p[1].is_finite() && pose.yaw_rad.is_finite()) {
            return;
        }
        let base = HALF_SECTOR_RAD - pose.yaw_rad;
        let exact = rot(base);
        let rots = [rot(base - SLACK_RAD), rot(base + SLACK_RAD)];
        let mut order = [(0.0f64, 0usize); MAX_TILES];
        let mut n = 0;
        for t in 0..self.len.len().min(MAX_TILES) {
            if self.len[t] == 0 {
                continue;
            }
            if let Some((lo, hi)) = region {
                let (l, u) = (self.lo[t], self.hi[t]);
                if !(l[0] <= hi[0] && u[0] >= lo[0] && l[1] <= hi[1] && u[1] >= lo[1]) {
                    continue;
                }
            }
            order[n] = (self.lower_bound_2(t, p), t);
            n += 1;
        }
        let order = &mut order[..n];
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut best = [f64::INFINITY; SECTORS];
        let mut found = 0u8;
        for &(lb, t) in order.iter() {
            let gain = (0..SECTORS).fold(0u8, |m, k| m | u8::from(best[k] > lb) << k);
            if gain == 0 {
                break;
            }
            if reach_mask(self.lo[t], self.hi[t], p, &rots) & gain == 0 {
                continue;
            }
            let (s, len) = (self.start[t], self.len[t]);
            for (&x, &y) in self.x[s..s + len].iter().zip(&self.y[s..s + len]) {
                if let Some((lo, hi)) = region
                    && !(x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1])
                {
                    continue;
                }
                let d = [x - p[0], y - p[1]];
                let k = sector_of(exact, d);
                let d2 = d[0] * d[0] + d[1] * d[1];
                found |= 1 << k;
                if d2 < best[k] {
                    best[k] = d2;
                }
            }
        }
        for (k, (o, d2)) in out.iter_mut().zip(best).enumerate() {
            if found & (1 << k) != 0 {
                *o = d2.sqrt() as f32;
            }
        }
    }
}

/// The sectors (bit k for sector k) the box `[lo, hi]` can reach from `p` (finite), `rots` the
/// sector rotation less and more a slack (as the sectors' R-tree walk has them): a superset of
/// the sectors of its points, so a tile is never skipped for a sector it holds.
///
/// Seen from where it subtends less than 113 degrees (its centre farther than 0.6 of its
/// diagonal), a box's points lie between its two extreme corners, in a run of at most 4
/// sectors with a corner at each end: the one shortest cyclic run holding every
/// corner's sectors (any run the other way round holds at least 6). Nearer (or from inside)
/// the run is not unique (the R-tree walk's `box_mask` can pick the wrong one of two runs of
/// 5 for a box seen across 135 degrees or more), so every sector counts.
fn reach_mask(lo: Vec2, hi: Vec2, p: Vec2, rots: &[(f64, f64); 2]) -> u8 {
    let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let (ex, ey) = (hi[0] - lo[0], hi[1] - lo[1]);
    let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
    if dx * dx + dy * dy <= 0.36 * (ex * ex + ey * ey) {
        return 0xFF;
    }
    let mut bits = 0u8;
    for q in [lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]] {
        let d = [q[0] - p[0], q[1] - p[1]];
        for r in rots {
            bits |= 1 << sector_of(*r, d);
        }
    }
    HULL[usize::from(bits)]
}

/// `HULL[bits]`: the shortest cyclic run of sectors holding every set bit of `bits` (the first
/// such run from sector 0 where several are as short).
const HULL: [u8; 256] = {
    let mut table = [0u8; 256];
    let mut bits = 1;
    while bits < 256 {
        let (mut best_len, mut best_run) = (usize::MAX, 0u8);
        let mut s = 0;
        while s < SECTORS {
            if bits & (1 << s) != 0 {
                // The run from s counter-clockwise to the farthest set bit.
                let mut len = 1;
                let mut b = 0;
                while b < SECTORS {
                    if bits & (1 << b) != 0 {
                        let l = (b + SECTORS - s) % SECTORS + 1;
                        if l > len {
                            len = l;
                        }
                    }
                    b += 1;
                }
                if len < best_len {
                    let mut run = 0u8;
                    let mut j = 0;
                    while j < len {
                        run |= 1 << ((s + j) % SECTORS);
                        j += 1;
                    }
                    best_len = len;
                    best_run = run;
                }
            }
            s += 1;
        }
        table[bits] = best_run;
        bits += 1;
    }
    table
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sectors::{CellPoint, fill_sectors_in};
    use rstar::RTree;

    /// A 64-bit LCG's uniform in [0, 1).
    struct Lcg(u64);
    impl Lcg {
        fn unit(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Rooms of several sizes (one past 8 tiles a side), some cells not explorable, cells
    /// explored at random, poses inside and outside, regions or none: the tiles give a scan of
    /// every cell's sectors bit for bit, and `any_within` a scan's answer. So did the R-tree
    /// walk the search observation used before (which can in principle be wrong: see
    /// [`reach_mask`]; in these cases it never is).
    #[test]
    fn tiles_agree_with_a_scan_of_every_cell() {
        let mut rng = Lcg(7);
        let (mut walks, mut walk_differs) = (0, 0);
        for (nx, ny) in [(20, 20), (8, 12), (3, 1), (37, 9), (1, 1)] {
            let cells: Vec<Cell> = (0..nx * ny)
                .map(|k| Cell {
                    center: [
                        0.3 + ((k % nx) as f64 + 0.5) * 0.5,
                        -1.1 + ((k / nx) as f64 + 0.5) * 0.5,
                    ],
                    explorable: rng.unit() > 0.1,
                })
                .collect();
            let mut tiles = OpenTiles::new(&cells, nx, ny);
            let mut explored = vec![false; cells.len()];
            for round in 0..30 {
                let mut dirty = 0;
                for (k, e) in explored.iter_mut().enumerate() {
                    if !*e && rng.unit() < 0.08 {
                        *e = true;
                        dirty |= tiles.dirty_bit(k);
                    }
                }
                tiles.forget(&explored, dirty);
                let open: Vec<CellPoint> = cells
                    .iter()
                    .enumerate()
                    .filter(|(k, c)| c.explorable && !explored[*k])
                    .map(|(k, c)| CellPoint::new(c.center, k))
                    .collect();
                assert_eq!(tiles.is_empty(), open.is_empty());
                let tree = RTree::bulk_load(open.clone());
                for _ in 0..40 {
                    let pose = Pose2::new(
                        -2.0 + rng.unit() * (0.5 * nx as f64 + 4.0),
                        -3.0 + rng.unit() * (0.5 * ny as f64 + 4.0),
                        (rng.unit() - 0.5) * 7.0,
                    );
                    let region = (round % 3 == 1).then(|| {
                        let a = [rng.unit() * 6.0, rng.unit() * 4.0 - 1.0];
                        (
                            [a[0], a[1]],
                            [a[0] + rng.unit() * 5.0, a[1] + rng.unit() * 5.0],
                        )
                    });
                    let mut ours = [0.0f32; SECTORS];
                    tiles.fill_sectors(region, &pose, 14.5, &mut ours);
                    let scan = scan_sectors(&open, region, &pose, 14.5);
                    assert_eq!(ours.map(f32::to_bits), scan.map(f32::to_bits), "{pose:?}");
                    let mut walk = [0.0f32; SECTORS];
                    fill_sectors_in(&tree, region, &pose, 14.5, &mut walk);
                    walks += 1;
                    walk_differs += usize::from(walk != scan);
                    let c = pose.position();
                    let r = rng.unit() * 2.0;
                    let r2 = r * r;
                    let scan = open.iter().any(|p| {
                        let (dx, dy) = (p.geom()[0] - c[0], p.geom()[1] - c[1]);
                        dx * dx + dy * dy <= r2
                    });
                    assert_eq!(tiles.any_within(c, r2), scan);
                }
            }
        }
        assert_eq!(
            walk_differs, 0,
            "the R-tree walk differed in {walk_differs} of {walks}"
        );
    }

    /// Every cell, each in its sector: the definition the tiles must meet.
    fn scan_sectors(
        open: &[CellPoint],
        region: Option<(Vec2, Vec2)>,
        pose: &Pose2,
        empty_m: f32,
    ) -> [f32; SECTORS] {
        let mut out = [empty_m; SECTORS];
        let p = pose.position();
        let exact = rot(HALF_SECTOR_RAD - pose.yaw_rad);
        let mut best = [None::<f64>; SECTORS];
        for q in open.iter().map(|c| *c.geom()) {
            if region.is_some_and(|(lo, hi)| {
                !(q[0] >= lo[0] && q[0] <= hi[0] && q[1] >= lo[1] && q[1] <= hi[1])
            }) {
                continue;
            }
            let d = [q[0] - p[0], q[1] - p[1]];
            let k = sector_of(exact, d);
            let d2 = d[0] * d[0] + d[1] * d[1];
            best[k] = Some(best[k].map_or(d2, |b: f64| b.min(d2)));
        }
        for (o, b) in out.iter_mut().zip(best) {
            if let Some(d2) = b {
                *o = d2.sqrt() as f32;
            }
        }
        out
    }

    /// The runs of the table are those of the walk's `cyclic_hull`.
    #[test]
    fn hull_table_is_the_shortest_cyclic_run() {
        for bits in 0..=255u8 {
            let run = HULL[usize::from(bits)];
            assert_eq!(run & bits, bits, "{bits:08b}");
            let len = run.count_ones();
            // Contiguous: a run of len set bits, cyclically.
            assert!(
                (0..8).any(|s| run == (0..len).fold(0u8, |m, j| m | 1 << ((s + j) % 8))),
                "{bits:08b} -> {run:08b}"
            );
            for s in 0..8 {
                for l in 1..len {
                    let other = (0..l).fold(0u8, |m, j| m | 1 << ((s + j) % 8));
                    assert_ne!(other & bits, bits, "{bits:08b}: a shorter run {other:08b}");
                }
            }
        }
    }
}
