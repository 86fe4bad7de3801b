//! Transit paths: a global 0.5 m grid over the map, free where a body keeps its clearance, and a
//! deterministic shortest L1 path with the fewest turns.

use crate::TransitError;
use crate::cells::cells_along;
use crate::geometry::Solids;
use scoutflow_map::{CELL_SIZE_M, Map, Vec2};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// How far from `from` a free start cell is looked for when the cell holding it is not free.
pub(crate) const START_SEARCH_M: f64 = 1.0;

/// The global grid, aligned with the room grid (rooms' corners lie on the 0.5 m grid).
#[derive(Debug, Clone, Default)]
pub(crate) struct Grid {
    origin: Vec2,
    nx: usize,
    ny: usize,
    /// Room holding each cell's centre, if any.
    room: Vec<Option<usize>>,
    /// Whether each cell's centre lies in a room with at least the clearance.
    free: Vec<bool>,
    clearance_m: f64,
    /// How far from every door of the target room a path's last cell lies where it can
    /// ([`END_CLEAR_OF_DOOR_M`] beyond the view radius).
    end_from_door_m: f64,
}

/// How far past a door a vehicle is, at least, when it sees the last cell of its transit path
/// (which ends the transit): the map manager's arrival margin, so that the search of the new
/// room never starts with the body in the doorway, between the jambs.
pub(crate) const END_CLEAR_OF_DOOR_M: f64 = 0.6;

impl Grid {
    pub fn new(map: &Map, solids: &Solids, clearance_m: f64, view_radius_m: f64) -> Self {
        if map.rooms.is_empty() {
            return Self::default();
        }
        let (min, max) = map.bounds();
        let (nx, ny) = (cells_along(max[0] - min[0]), cells_along(max[1] - min[1]));
        let mut room = Vec::with_capacity(nx * ny);
        let mut free = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let c = [
                    min[0] + (i as f64 + 0.5) * CELL_SIZE_M,
                    min[1] + (j as f64 + 0.5) * CELL_SIZE_M,
                ];
                let r = map.room_at(c);
                room.push(r);
                free.push(r.is_some() && solids.clearance_below(c, clearance_m) >= clearance_m);
            }
        }
        Self {
            origin: min,
            nx,
            ny,
            room,
            free,
            clearance_m,
            end_from_door_m: view_radius_m.max(0.0) + END_CLEAR_OF_DOOR_M,
        }
    }

    fn center(&self, idx: usize) -> Vec2 {
        let (i, j) = (idx % self.nx.max(1), idx / self.nx.max(1));
        [
            self.origin[0] + (i as f64 + 0.5) * CELL_SIZE_M,
            self.origin[1] + (j as f64 + 0.5) * CELL_SIZE_M,
        ]
    }

    fn cell_at(&self, p: Vec2) -> Option<usize> {
        let fi = ((p[0] - self.origin[0]) / CELL_SIZE_M).floor();
        let fj = ((p[1] - self.origin[1]) / CELL_SIZE_M).floor();
        let ok = fi >= 0.0 && fj >= 0.0 && fi < self.nx as f64 && fj < self.ny as f64;
        ok.then(|| fj as usize * self.nx + fi as usize)
    }

    fn start_cell(&self, from: Vec2) -> Option<usize> {
        if let Some(c) = self.cell_at(from).filter(|c| self.free[*c]) {
            return Some(c);
        }
        let mut best: Option<(f64, usize)> = None;
        let reach = (START_SEARCH_M / CELL_SIZE_M).ceil() as i64 + 1;
        let fi = ((from[0] - self.origin[0]) / CELL_SIZE_M).floor() as i64;
        let fj = ((from[1] - self.origin[1]) / CELL_SIZE_M).floor() as i64;
        for j in (fj - reach)..=(fj + reach) {
            for i in (fi - reach)..=(fi + reach) {
                if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
                    continue;
                }
                let idx = j as usize * self.nx + i as usize;
                let c = self.center(idx);
                let d = (c[0] - from[0]).hypot(c[1] - from[1]);
                if self.free[idx] && d <= START_SEARCH_M && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, idx));
                }
            }
        }
        best.map(|(_, idx)| idx)
    }

    /// The transit path of [`crate::World::transit_path`].
    pub fn path(&self, map: &Map, from: Vec2, to_room: usize) -> Result<Vec<Vec2>, TransitError> {
        self.path_avoiding(map, from, to_room, &[], 0.0)
    }

    /// [`TransitGrid::path`] with the cells within `radius_m` of each point of `blocked` taken
    /// out of the free cells (stalled vehicles).
    pub fn path_avoiding(
        &self,
        map: &Map,
        from: Vec2,
        to_room: usize,
        blocked: &[Vec2],
        radius_m: f64,
    ) -> Result<Vec<Vec2>, TransitError> {
        let owned;
        let free: &[bool] = if blocked.is_empty() {
            &self.free
        } else {
            let r2 = radius_m * radius_m;
            owned = (0..self.free.len())
                .map(|i| {
                    let c = self.center(i);
                    self.free[i]
                        && blocked.iter().all(|b| {
                            let (dx, dy) = (c[0] - b[0], c[1] - b[1]);
                            dx * dx + dy * dy > r2
                        })
                })
                .collect::<Vec<bool>>();
            &owned
        };
        let target = map
            .rooms
            .get(to_room)
            .ok_or(TransitError::NoSuchRoom(to_room))?;
        let start = (from[0].is_finite() && from[1].is_finite())
            .then(|| self.start_cell(from))
            .flatten()
            .ok_or(TransitError::StartNotFree(from[0], from[1]))?;
        let unreachable = TransitError::Unreachable {
            room: to_room,
            clearance_m: self.clearance_m,
        };
        let in_target = |idx: usize| free[idx] && self.room[idx] == Some(to_room);
        let c = self.clearance_m;
        let deep = |idx: usize| {
            let p = self.center(idx);
            p[0] - target.min[0] >= c
                && target.max[0] - p[0] >= c
                && p[1] - target.min[1] >= c
                && target.max[1] - p[1] >= c
        };
        // Where it can, the path ends where seeing its last cell means the body is clear of the
        // doors (the view radius plus the arrival margin from each of them); else deep in the
        // room; else anywhere in it.
        let doors: Vec<(Vec2, Vec2)> = map
            .doors
            .iter()
            .filter(|d| d.rooms.contains(&to_room))
            .map(|d| (d.from, d.to))
            .collect();
        let clear_of_doors = |idx: usize| {
            let p = self.center(idx);
            doors
                .iter()
                .all(|(a, b)| point_segment_m(p, *a, *b) >= self.end_from_door_m)
        };
        let mut goal: Vec<bool> = (0..self.free.len())
            .map(|i| in_target(i) && deep(i) && clear_of_doors(i))
            .collect();
        if !goal.iter().any(|g| *g) {
            goal = (0..self.free.len())
                .map(|i| in_target(i) && deep(i))
                .collect();
        }
        if !goal.iter().any(|g| *g) {
            goal = (0..self.free.len()).map(in_target).collect();
        }
        let end = self.search(free, start, &goal).ok_or(unreachable)?;
        Ok(end.into_iter().map(|i| self.center(i)).collect())
    }

    /// Lexicographic Dijkstra over (cell, heading) with cost (steps, turns); ties go to the
    /// lower state index, so the result is deterministic. Returns the cells start..goal.
    fn search(&self, free: &[bool], start: usize, goal: &[bool]) -> Option<Vec<usize>> {
        const NONE: usize = 4;
        let n = free.len();
        let mut best = vec![(u32::MAX, u32::MAX); n * 5];
        let mut parent = vec![usize::MAX; n * 5];
        let mut heap = BinaryHeap::new();
        let s0 = start * 5 + NONE;
        best[s0] = (0, 0);
        heap.push(Reverse((0u32, 0u32, s0)));
        while let Some(Reverse((len, turns, state))) = heap.pop() {
            if (len, turns) > best[state] {
                continue;
            }
            let (cell, dir) = (state / 5, state % 5);
            if goal[cell] {
                let mut cells = vec![cell];
                let mut s = state;
                while parent[s] != usize::MAX {
                    s = parent[s];
                    cells.push(s / 5);
                }
                cells.reverse();
                return Some(cells);
            }
            let (i, j) = (cell % self.nx, cell / self.nx);
            let steps = [
                (i + 1 < self.nx).then(|| cell + 1),
                (i > 0).then(|| cell.wrapping_sub(1)),
                (j + 1 < self.ny).then(|| cell + self.nx),
                (j > 0).then(|| cell.wrapping_sub(self.nx)),
            ];
            for (d, next) in steps.iter().enumerate() {
                let Some(next) = *next else { continue };
                if !free[next] {
                    continue;
                }
                let cost = (len + 1, turns + u32::from(dir != NONE && dir != d));
                let ns = next * 5 + d;
                if cost < best[ns] {
                    best[ns] = cost;
                    parent[ns] = state;
                    heap.push(Reverse((cost.0, cost.1, ns)));
                }
            }
        }
        None
    }
}

/// Distance from `p` to the segment `a`-`b`, metres.
fn point_segment_m(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - (a[0] + t * dx)).hypot(p[1] - (a[1] + t * dy))
}
