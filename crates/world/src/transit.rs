//! Transit paths with the vehicle's real clearance (issue 18: doors from 1.0 m).
//!
//! The old planner walked a 0.5 m grid whose cells were free when their centres kept the
//! clearance, so a 1.2 m door, whose free band for a 0.4 m clearance is 0.3 m wide, held no free
//! centre and could not be passed. Now:
//!
//! 1. **A lattice of 0.05 m** ([`NODE_SPACING_M`]) over the map's bounds, aligned with the room
//!    grid (a door centred on a multiple of 0.05 m has a node on its centre line). Each node
//!    carries its exact distance to the nearest wall or obstacle (parry2d point distances,
//!    capped at [`PREFERRED_CLEARANCE_M`]); it is free when it lies in a room and keeps the
//!    clearance (body radius plus transit margin). A 1.0 m door (0.9 m between the jambs, walls
//!    0.1 m thick) leaves a 0.1 m band for a 0.4 m clearance, which always holds two nodes.
//! 2. **A shortest path** over the free nodes, 8-connected, whose step cost grows as the nodes
//!    come nearer than [`PREFERRED_CLEARANCE_M`] to a hazard (up to [`NEARNESS_COST`] + 1 times
//!    the length at the hard clearance): the path goes through the middle of doors and keeps off
//!    walls where the room lets it. For each target room one Dijkstra from its goal nodes gives
//!    the way from every node (computed once, on first use), so a query is a walk.
//! 3. **Gates.** Where the path crosses a door at most [`GATE_MAX_WIDTH_M`] wide it is made to
//!    cross it straight: through the point of the opening with the most clearance, along the
//!    door's normal, for up to [`GATE_LEAD_M`] on either side (less where something stands in
//!    the way). The vehicle steers at a cell at least the view radius ahead, so a path that
//!    turned right at a door would pull it into the jamb; a straight run of 1.5 m each side lets
//!    it line up before the door and clear the jambs after it. The legs between gates are
//!    planned again on the lattice (A*, the same costs).
//! 4. **Smoothing.** Each leg is pulled taut (a shortcut replaces a stretch of the lattice path
//!    where the straight segment keeps, by parry2d's segment-to-shape distance against every
//!    wall and obstacle, the least clearance the stretch had, up to the preferred one: a
//!    shortcut never brings the path nearer a hazard than the lattice path went).
//! 5. **The transit sub-map** of the paper: points at most 0.5 m apart along the smoothed path
//!    (every corner included), which the observation reads as the transit cells.
//!
//! Deterministic: integer costs, ties to the lower node index, no hash maps.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::{Arc, OnceLock};

use crate::TransitError;
use crate::geometry::{Solids, segments_intersect};
use scoutflow_map::geom::dist_point_segment;
use scoutflow_map::{CELL_SIZE_M, Map, Vec2};

/// Spacing of the planning lattice, metres (doubled for maps so large that the lattice would
/// exceed [`MAX_NODES`]).
pub const NODE_SPACING_M: f64 = 0.05;

/// Clearance from which a path pays no more for being near a hazard, metres.
pub const PREFERRED_CLEARANCE_M: f64 = 0.9;

/// Extra cost, per metre and per unit of `(preferred - clearance) / preferred`, of a step near a
/// hazard: a step at the hard clearance of 0.4 m costs `1 + 3 x 0.56 = 2.7` times its length.
pub const NEARNESS_COST: f64 = 3.0;

/// How far before and after a door the path runs straight along the door's normal, at most,
/// metres.
pub const GATE_LEAD_M: f64 = 2.0;

/// Doors wider than this are open plan (a hall split into sub-maps): no gate, metres.
pub const GATE_MAX_WIDTH_M: f64 = 3.0;

/// The shortest gate lead worth keeping, metres (an obstacle right at the door).
const GATE_MIN_LEAD_M: f64 = 0.3;

/// How far from `from` a free start node is looked for when `from` itself is not free.
pub(crate) const START_SEARCH_M: f64 = 1.0;

/// How far past a door a vehicle is, at least, when it sees the last cell of its transit path
/// (which ends the transit): the map manager's arrival margin, so that the search of the new
/// room never starts with the body in the doorway, between the jambs.
pub(crate) const END_CLEAR_OF_DOOR_M: f64 = 0.6;

/// The most lattice nodes a map gets before the spacing is doubled.
const MAX_NODES: usize = 4_000_000;

/// A shortcut may come this much nearer a hazard than the nodes it replaces (the lattice path
/// itself dips by about this much between two nodes), metres.
const SLACK_M: f64 = 0.25 * NODE_SPACING_M;

/// Node weight of a step at or beyond the preferred clearance (fixed point, 100 = 1).
const UNIT: u64 = 100;

const NONE: u32 = u32::MAX;

/// One door as the planner sees it.
#[derive(Debug, Clone)]
struct DoorGeom {
    from: Vec2,
    to: Vec2,
    width_m: f64,
}

/// The lattice and its per-room ways to the goal (built on first use).
#[derive(Debug)]
pub(crate) struct Planner {
    origin: Vec2,
    h: f64,
    nx: usize,
    ny: usize,
    /// Room holding each node (the first room whose rectangle holds it), or [`NONE`].
    room: Vec<u32>,
    /// Distance from each node to the nearest hazard, capped at the preferred clearance.
    clear: Vec<f64>,
    /// Whether each node lies in a room and keeps the hard clearance.
    free: Vec<bool>,
    /// Step weight of each node, fixed point ([`UNIT`] = 1).
    weight: Vec<u64>,
    hard_m: f64,
    pref_m: f64,
    end_from_door_m: f64,
    doors: Vec<DoorGeom>,
    /// Per target room: for each node the next node toward the room's goal ([`NONE`]: no way;
    /// the node itself: a goal).
    ways: Vec<OnceLock<Arc<Vec<u32>>>>,
}

/// A planned transit: the smoothed path and its transit cells.
#[derive(Debug, Clone, PartialEq)]
pub struct TransitRoute {
    /// Corners of the smoothed path, start to end.
    pub polyline: Vec<Vec2>,
    /// Points at most 0.5 m apart along it (every corner included): the transit sub-map.
    pub cells: Vec<Vec2>,
    /// Length of the path, metres.
    pub length_m: f64,
    /// Least distance of the path to any wall or obstacle (parry2d segment distances, capped
    /// at the preferred clearance), metres.
    pub min_clearance_m: f64,
}

/// Length of a polyline, metres.
pub fn path_length_m(path: &[Vec2]) -> f64 {
    path.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

impl Planner {
    pub fn new(map: &Map, solids: &Solids, clearance_m: f64, view_radius_m: f64) -> Self {
        let pref_m = PREFERRED_CLEARANCE_M.max(clearance_m);
        let doors = map
            .doors
            .iter()
            .map(|d| DoorGeom {
                from: d.from,
                to: d.to,
                width_m: (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]),
            })
            .collect();
        let end_from_door_m = view_radius_m.max(0.0) + END_CLEAR_OF_DOOR_M;
        let (min, max) = map.bounds();
        let span = [max[0] - min[0], max[1] - min[1]];
        if map.rooms.is_empty() || !(span[0].is_finite() && span[1].is_finite()) {
            return Self {
                origin: [0.0, 0.0],
                h: NODE_SPACING_M,
                nx: 0,
                ny: 0,
                room: Vec::new(),
                clear: Vec::new(),
                free: Vec::new(),
                weight: Vec::new(),
                hard_m: clearance_m,
                pref_m,
                end_from_door_m,
                doors,
                ways: Vec::new(),
            };
        }
        let mut h = NODE_SPACING_M;
        let count = |h: f64| {
            (
                (span[0] / h).round() as usize + 1,
                (span[1] / h).round() as usize + 1,
            )
        };
        while count(h).0.saturating_mul(count(h).1) > MAX_NODES {
            h *= 2.0;
        }
        let (nx, ny) = count(h);
        let n = nx * ny;
        let mut room = vec![NONE; n];
        let index_range = |lo: f64, hi: f64, o: f64, len: usize| {
            let a = ((lo - o) / h - 1e-9).ceil().max(0.0) as usize;
            let b = ((hi - o) / h + 1e-9).floor();
            let b = if b < 0.0 {
                0
            } else {
                (b as usize).min(len - 1)
            };
            (a, b)
        };
        for (ri, r) in map.rooms.iter().enumerate() {
            let (i0, i1) = index_range(r.min[0], r.max[0], min[0], nx);
            let (j0, j1) = index_range(r.min[1], r.max[1], min[1], ny);
            for j in j0..=j1 {
                for i in i0..=i1.max(i0) {
                    if i > i1 || i >= nx {
                        break;
                    }
                    let idx = j * nx + i;
                    if room[idx] == NONE {
                        room[idx] = ri as u32;
                    }
                }
            }
        }
        let mut clear: Vec<f64> = room
            .iter()
            .map(|r| if *r == NONE { 0.0 } else { pref_m })
            .collect();
        let node = |i: usize, j: usize| [min[0] + i as f64 * h, min[1] + j as f64 * h];
        let mut rasterise = |lo: Vec2, hi: Vec2, dist: &dyn Fn(Vec2) -> f64| {
            let (i0, i1) = index_range(lo[0] - pref_m, hi[0] + pref_m, min[0], nx);
            let (j0, j1) = index_range(lo[1] - pref_m, hi[1] + pref_m, min[1], ny);
            if i0 > i1 || j0 > j1 {
                return;
            }
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let idx = j * nx + i;
                    if room[idx] != NONE && clear[idx] > 0.0 {
                        let d = dist(node(i, j));
                        if d < clear[idx] {
                            clear[idx] = d;
                        }
                    }
                }
            }
        };
        for w in &solids.walls {
            rasterise(w.aabb.min, w.aabb.max, &|p| w.distance(p));
        }
        for o in &solids.obstacles {
            rasterise(o.aabb.min, o.aabb.max, &|p| o.distance(p));
        }
        // Nodes on the lattice's border lie on the outer walls; never free, so that a step from a
        // free node never leaves the lattice.
        let border = |i: usize| {
            let (x, y) = (i % nx, i / nx);
            x == 0 || y == 0 || x + 1 == nx || y + 1 == ny
        };
        let free: Vec<bool> = (0..n)
            .map(|i| !border(i) && room[i] != NONE && clear[i] >= clearance_m - 1e-9)
            .collect();
        let weight = clear
            .iter()
            .map(|c| {
                let near = ((pref_m - c) / pref_m).clamp(0.0, 1.0);
                (UNIT as f64 * (1.0 + NEARNESS_COST * near)).round() as u64
            })
            .collect();
        Self {
            origin: min,
            h,
            nx,
            ny,
            room,
            clear,
            free,
            weight,
            hard_m: clearance_m,
            pref_m,
            end_from_door_m,
            doors,
            ways: (0..map.rooms.len()).map(|_| OnceLock::new()).collect(),
        }
    }

    fn pos(&self, idx: usize) -> Vec2 {
        let (i, j) = (idx % self.nx.max(1), idx / self.nx.max(1));
        [
            self.origin[0] + i as f64 * self.h,
            self.origin[1] + j as f64 * self.h,
        ]
    }

    /// The up to 8 free neighbours of the free node `idx` with the step's cost factor
    /// (straight 1000, diagonal 1414); a diagonal only where both straight neighbours beside
    /// it are free. Free nodes never lie on the lattice's border.
    fn neighbours(&self, idx: usize, free: &[bool], out: &mut Vec<(usize, u64)>) {
        out.clear();
        let (i, j) = (idx % self.nx, idx / self.nx);
        if i == 0 || j == 0 || i + 1 >= self.nx || j + 1 >= self.ny {
            return;
        }
        let nx = self.nx;
        let (e, w, n, s) = (idx + 1, idx - 1, idx + nx, idx - nx);
        let (fe, fw, fn_, fs) = (free[e], free[w], free[n], free[s]);
        for (k, f) in [(e, fe), (w, fw), (n, fn_), (s, fs)] {
            if f {
                out.push((k, 1000));
            }
        }
        for (k, a, b) in [
            (n + 1, fn_, fe),
            (n - 1, fn_, fw),
            (s + 1, fs, fe),
            (s - 1, fs, fw),
        ] {
            if a && b && free[k] {
                out.push((k, 1414));
            }
        }
    }

    fn step_cost(&self, a: usize, b: usize, factor: u64) -> u64 {
        (self.weight[a] + self.weight[b]) * factor / 1000
    }

    /// The goal nodes of room `to_room`: where it can, the path ends where seeing its last
    /// cell means the body is clear of the doors (the view radius plus the arrival margin from
    /// each of them); else deep in the room (at least the clearance inside its rectangle); else
    /// anywhere in it.
    fn goals(&self, map: &Map, to_room: usize, free: &[bool]) -> Vec<bool> {
        let Some(target) = map.rooms.get(to_room) else {
            return vec![false; free.len()];
        };
        let c = self.hard_m;
        let in_target = |idx: usize| free[idx] && self.room[idx] == to_room as u32;
        let deep = |idx: usize| {
            let p = self.pos(idx);
            p[0] - target.min[0] >= c
                && target.max[0] - p[0] >= c
                && p[1] - target.min[1] >= c
                && target.max[1] - p[1] >= c
        };
        let doors: Vec<(Vec2, Vec2)> = map
            .doors
            .iter()
            .filter(|d| d.rooms.contains(&to_room))
            .map(|d| (d.from, d.to))
            .collect();
        let clear_of_doors = |idx: usize| {
            let p = self.pos(idx);
            doors
                .iter()
                .all(|(a, b)| dist_point_segment(p, *a, *b) >= self.end_from_door_m)
        };
        let mut goal: Vec<bool> = (0..free.len())
            .map(|i| in_target(i) && deep(i) && clear_of_doors(i))
            .collect();
        if !goal.iter().any(|g| *g) {
            goal = (0..free.len()).map(|i| in_target(i) && deep(i)).collect();
        }
        if !goal.iter().any(|g| *g) {
            goal = (0..free.len()).map(in_target).collect();
        }
        goal
    }

    /// Multi-source Dijkstra from the goal nodes: the next node toward a goal from every node
    /// ([`NONE`] where none is reached). The costs are small integers, so the queue is a ring
    /// of buckets (Dial's algorithm); a bucket is taken in the order it was filled, so the
    /// result is fixed.
    fn ways_to(&self, goal: &[bool], free: &[bool]) -> Vec<u32> {
        let n = free.len();
        let mut dist = vec![u64::MAX; n];
        let mut next = vec![NONE; n];
        // The dearest step: two nodes at the most weight, diagonally.
        let max_step = (2 * self.weight.iter().copied().max().unwrap_or(UNIT)) * 1414 / 1000;
        let ring = max_step as usize + 1;
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); ring];
        let mut pending = 0usize;
        for (i, g) in goal.iter().enumerate() {
            if *g {
                dist[i] = 0;
                next[i] = i as u32;
                buckets[0].push(i as u32);
                pending += 1;
            }
        }
        let mut nb = Vec::with_capacity(8);
        let mut d = 0u64;
        let mut bucket = Vec::new();
        while pending > 0 {
            let slot = (d % ring as u64) as usize;
            std::mem::swap(&mut bucket, &mut buckets[slot]);
            pending -= bucket.len();
            for &u in &bucket {
                let u = u as usize;
                if dist[u] != d {
                    continue;
                }
                self.neighbours(u, free, &mut nb);
                for &(v, f) in &nb {
                    let nd = d + self.step_cost(u, v, f);
                    if nd < dist[v] {
                        dist[v] = nd;
                        next[v] = u as u32;
                        buckets[(nd % ring as u64) as usize].push(v as u32);
                        pending += 1;
                    }
                }
            }
            bucket.clear();
            d += 1;
        }
        next
    }

    fn room_ways(&self, map: &Map, to_room: usize) -> Option<Arc<Vec<u32>>> {
        let cell = self.ways.get(to_room)?;
        Some(
            cell.get_or_init(|| {
                let goal = self.goals(map, to_room, &self.free);
                Arc::new(self.ways_to(&goal, &self.free))
            })
            .clone(),
        )
    }

    /// Free nodes within [`START_SEARCH_M`] of `from`, nearest first (ties to the lower
    /// index); empty for a point that is not finite or lies farther than that outside the
    /// lattice.
    fn start_candidates(&self, from: Vec2, free: &[bool]) -> Vec<usize> {
        let far = START_SEARCH_M + self.h;
        let (hi_x, hi_y) = (
            self.origin[0] + (self.nx as f64) * self.h,
            self.origin[1] + (self.ny as f64) * self.h,
        );
        let inside = from[0] >= self.origin[0] - far
            && from[0] <= hi_x + far
            && from[1] >= self.origin[1] - far
            && from[1] <= hi_y + far;
        if self.nx == 0 || !inside {
            return Vec::new();
        }
        let reach = (START_SEARCH_M / self.h).ceil() as i64 + 1;
        let fi = ((from[0] - self.origin[0]) / self.h).round() as i64;
        let fj = ((from[1] - self.origin[1]) / self.h).round() as i64;
        let mut c: Vec<(f64, usize)> = Vec::new();
        for j in (fj - reach).max(0)..=(fj + reach).min(self.ny as i64 - 1) {
            for i in (fi - reach).max(0)..=(fi + reach).min(self.nx as i64 - 1) {
                let idx = j as usize * self.nx + i as usize;
                let p = self.pos(idx);
                let d = (p[0] - from[0]).hypot(p[1] - from[1]);
                if free[idx] && d <= START_SEARCH_M {
                    c.push((d, idx));
                }
            }
        }
        // Unstable is exact here: no two candidates share a node index.
        c.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        c.into_iter().map(|(_, idx)| idx).collect()
    }

    /// The first of `candidates` with no wall between it and `from` for which `ok` holds:
    /// `Ok(node)`, or `Err(true)` when some had no wall between but none was `ok`, `Err(false)`
    /// when every one lay behind a wall.
    fn first_start(
        &self,
        solids: &Solids,
        from: Vec2,
        candidates: &[usize],
        ok: impl Fn(usize) -> bool,
    ) -> Result<usize, bool> {
        let mut seen = false;
        for &c in candidates {
            let p = self.pos(c);
            let near = (p[0] - from[0]).hypot(p[1] - from[1]) < 1e-9;
            // The cheap test first: a wall test for every candidate would cost a pass over
            // every wall each.
            if !seen || ok(c) {
                let visible = near || !solids.wall_between(from, p, 0..solids.walls.len());
                if visible {
                    seen = true;
                    if ok(c) {
                        return Ok(c);
                    }
                }
            }
        }
        Err(seen)
    }

    /// The route of [`crate::World::transit_route`].
    pub fn route(
        &self,
        map: &Map,
        solids: &Solids,
        from: Vec2,
        to_room: usize,
        blocked: &[Vec2],
        radius_m: f64,
    ) -> Result<TransitRoute, TransitError> {
        if to_room >= map.rooms.len() {
            return Err(TransitError::NoSuchRoom(to_room));
        }
        let unreachable = TransitError::Unreachable {
            room: to_room,
            clearance_m: self.hard_m,
        };
        let owned_free;
        let free: &[bool] = if blocked.is_empty() {
            &self.free
        } else {
            let r2 = radius_m * radius_m;
            owned_free = (0..self.free.len())
                .map(|i| {
                    let c = self.pos(i);
                    self.free[i]
                        && blocked.iter().all(|b| {
                            let (dx, dy) = (c[0] - b[0], c[1] - b[1]);
                            dx * dx + dy * dy > r2
                        })
                })
                .collect::<Vec<bool>>();
            &owned_free
        };
        let starts = self.start_candidates(from, free);
        if starts.is_empty() {
            return Err(TransitError::StartNotFree(from[0], from[1]));
        }
        let ways = if blocked.is_empty() {
            self.room_ways(map, to_room).ok_or(unreachable.clone())?
        } else {
            Arc::new(self.ways_to(&self.goals(map, to_room, free), free))
        };
        let start = match self.first_start(solids, from, &starts, |s| ways[s] != NONE) {
            Ok(s) => s,
            Err(true) => return Err(unreachable),
            Err(false) => return Err(TransitError::StartNotFree(from[0], from[1])),
        };
        let mut nodes = vec![start];
        let mut at = start;
        while ways[at] as usize != at {
            at = ways[at] as usize;
            nodes.push(at);
            if nodes.len() > ways.len() {
                return Err(unreachable);
            }
        }
        let polyline = self
            .gated(solids, &nodes, free)
            .unwrap_or_else(|| self.smooth(solids, &self.points_of(&nodes)));
        Ok(self.finish(solids, polyline))
    }

    /// Whether [`Planner::route`] (no stalled vehicles) would find a way from `from` to room
    /// `to_room`, without laying it.
    pub fn reaches(
        &self,
        map: &Map,
        solids: &Solids,
        from: Vec2,
        to_room: usize,
    ) -> Result<bool, TransitError> {
        if to_room >= map.rooms.len() {
            return Err(TransitError::NoSuchRoom(to_room));
        }
        let starts = self.start_candidates(from, &self.free);
        if starts.is_empty() {
            return Err(TransitError::StartNotFree(from[0], from[1]));
        }
        let Some(ways) = self.room_ways(map, to_room) else {
            return Ok(false);
        };
        match self.first_start(solids, from, &starts, |s| ways[s] != NONE) {
            Ok(_) => Ok(true),
            Err(true) => Ok(false),
            Err(false) => Err(TransitError::StartNotFree(from[0], from[1])),
        }
    }

    fn points_of(&self, nodes: &[usize]) -> Vec<(Vec2, f64)> {
        nodes
            .iter()
            .map(|&i| (self.pos(i), self.clear[i]))
            .collect()
    }

    /// The lattice path `nodes` with a gate at each door it crosses (at most
    /// [`GATE_MAX_WIDTH_M`] wide), the legs between planned again and smoothed; `None` if a
    /// leg cannot be planned (then the caller smooths `nodes` as they are).
    fn gated(&self, solids: &Solids, nodes: &[usize], free: &[bool]) -> Option<Vec<Vec2>> {
        let gates = self.gates(solids, nodes);
        if gates.is_empty() {
            return None;
        }
        let mut out: Vec<Vec2> = Vec::new();
        let mut from = (self.pos(nodes[0]), nodes[0]);
        let end = nodes[nodes.len() - 1];
        for g in &gates {
            let to = g.points.first().copied()?;
            let leg = self.leg(solids, from, to, free)?;
            append(&mut out, &leg);
            append(&mut out, &g.points);
            let last = g.points.last().copied()?;
            from = (last, self.nearest_free(solids, last, free)?);
        }
        let leg = self.leg(solids, from, self.pos(end), free)?;
        append(&mut out, &leg);
        Some(out)
    }

    /// The nearest free node to `p` with no wall between (within [`START_SEARCH_M`]).
    fn nearest_free(&self, solids: &Solids, p: Vec2, free: &[bool]) -> Option<usize> {
        self.first_start(solids, p, &self.start_candidates(p, free), |_| true)
            .ok()
    }

    /// A smoothed leg from `from` (a point and a free node at it or beside it) to `to`.
    fn leg(
        &self,
        solids: &Solids,
        from: (Vec2, usize),
        to: Vec2,
        free: &[bool],
    ) -> Option<Vec<Vec2>> {
        let goal = self.nearest_free(solids, to, free)?;
        let nodes = self.astar(from.1, goal, free)?;
        let mut pts = Vec::with_capacity(nodes.len() + 2);
        pts.push((from.0, solids.clearance_below(from.0, self.pref_m)));
        pts.extend(self.points_of(&nodes));
        pts.push((to, solids.clearance_below(to, self.pref_m)));
        Some(self.smooth(solids, &pts))
    }

    /// A* over the free nodes from `start` to `goal` with the costs of [`Planner::ways_to`]
    /// (octile heuristic at the least weight: admissible and consistent).
    fn astar(&self, start: usize, goal: usize, free: &[bool]) -> Option<Vec<usize>> {
        let (gi, gj) = ((goal % self.nx) as i64, (goal / self.nx) as i64);
        let heur = |idx: usize| {
            let (i, j) = ((idx % self.nx) as i64, (idx / self.nx) as i64);
            let (dx, dy) = ((i - gi).unsigned_abs(), (j - gj).unsigned_abs());
            let (lo, hi) = (dx.min(dy), dx.max(dy));
            2 * UNIT * (hi - lo) + 2 * UNIT * lo * 1414 / 1000
        };
        let n = free.len();
        let mut dist = vec![u64::MAX; n];
        let mut parent = vec![NONE; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        dist[start] = 0;
        heap.push(Reverse((heur(start), 0u64, start as u32)));
        let mut nb = Vec::with_capacity(8);
        while let Some(Reverse((_, d, u))) = heap.pop() {
            let u = u as usize;
            if u == goal {
                let mut path = vec![u];
                let mut at = u;
                while at != start {
                    at = parent[at] as usize;
                    path.push(at);
                    if path.len() > n {
                        return None;
                    }
                }
                path.reverse();
                return Some(path);
            }
            if closed[u] || d > dist[u] {
                continue;
            }
            closed[u] = true;
            self.neighbours(u, free, &mut nb);
            for &(v, f) in &nb {
                let nd = d + self.step_cost(u, v, f);
                if !closed[v] && nd < dist[v] {
                    dist[v] = nd;
                    parent[v] = u as u32;
                    heap.push(Reverse((nd + heur(v), nd, v as u32)));
                }
            }
        }
        None
    }

    /// The gates of the doors the lattice path crosses, in path order.
    ///
    /// A gate's leads are capped so that the path never folds back on itself: the lead in
    /// reaches no farther back along the door's normal than the point the path comes from
    /// (its start, or the previous gate's centre), the lead out no farther on than the point it
    /// goes to (the next gate's centre, or its end). A path that went back and forth within the
    /// view radius would have its cells consumed out of order.
    fn gates(&self, solids: &Solids, nodes: &[usize]) -> Vec<Gate> {
        let pts: Vec<Vec2> = nodes.iter().map(|&i| self.pos(i)).collect();
        let mut crossings: Vec<(usize, usize, usize)> = Vec::new(); // (door, first seg, last seg)
        for (s, w) in pts.windows(2).enumerate() {
            for (d, door) in self.doors.iter().enumerate() {
                if door.width_m > GATE_MAX_WIDTH_M
                    || !segments_intersect(w[0], w[1], door.from, door.to)
                {
                    continue;
                }
                match crossings.last_mut() {
                    Some(c) if c.0 == d && c.2 + 1 >= s => c.2 = s,
                    _ => crossings.push((d, s, s)),
                }
            }
        }
        // (centre, normal along the travel, the least clearance to keep along the leads)
        let mut found: Vec<(Vec2, Vec2, f64)> = Vec::new();
        for (d, first, last) in crossings {
            let door = &self.doors[d];
            if !door.width_m.is_finite() || door.width_m <= 0.0 {
                continue;
            }
            let (before, after) = (pts[first], pts[last + 1]);
            let u = [
                (door.to[0] - door.from[0]) / door.width_m,
                (door.to[1] - door.from[1]) / door.width_m,
            ];
            let mut n = [-u[1], u[0]];
            let travel = (after[0] - before[0]) * n[0] + (after[1] - before[1]) * n[1];
            if travel.abs() < 1e-12 {
                continue;
            }
            if travel < 0.0 {
                n = [-n[0], -n[1]];
            }
            let Some((centre, c_c)) = self.gate_centre(solids, door, pts[first + 1]) else {
                continue;
            };
            let need = c_c.min(self.pref_m) - SLACK_M;
            if need >= self.hard_m - SLACK_M {
                found.push((centre, n, need));
            }
        }
        let (Some(&start), Some(&end)) = (pts.first(), pts.last()) else {
            return Vec::new();
        };
        let along = |n: Vec2, a: Vec2, b: Vec2| (b[0] - a[0]) * n[0] + (b[1] - a[1]) * n[1];
        let mut gates: Vec<Gate> = Vec::new();
        for k in 0..found.len() {
            let (centre, n, need) = found[k];
            let back_to = if k == 0 { start } else { found[k - 1].0 };
            let on_to = found.get(k + 1).map_or(end, |g| g.0);
            let lead = |sign: f64, most: f64| {
                let mut l = most.min(GATE_LEAD_M);
                while l >= GATE_MIN_LEAD_M - 1e-9 {
                    let g = [centre[0] + sign * n[0] * l, centre[1] + sign * n[1] * l];
                    if solids.clearance_below(g, self.pref_m) >= self.hard_m
                        && solids.segment_clearance(centre, g, self.pref_m) >= need
                    {
                        return Some(g);
                    }
                    l -= 0.1;
                }
                None
            };
            let mut points = Vec::with_capacity(3);
            points.extend(lead(-1.0, along(n, back_to, centre)));
            points.push(centre);
            points.extend(lead(1.0, along(n, centre, on_to)));
            // Two gates close together (a short corridor): straight from one centre to the
            // next where that keeps the clearance, instead of out and back between the leads.
            if let Some(prev) = gates.last_mut() {
                let need2 = need.min(prev.need);
                if (prev.centre[0] - centre[0]).hypot(prev.centre[1] - centre[1])
                    <= 2.0 * GATE_LEAD_M
                    && solids.segment_clearance(prev.centre, centre, self.pref_m) >= need2
                {
                    while prev.points.last().is_some_and(|p| *p != prev.centre) {
                        prev.points.pop();
                    }
                    let skip = usize::from(points.first() != Some(&centre));
                    prev.points.extend(points.into_iter().skip(skip));
                    prev.centre = centre;
                    prev.need = need;
                    continue;
                }
            }
            gates.push(Gate {
                points,
                centre,
                need,
            });
        }
        gates
    }

    /// The point of `door`'s opening with the most clearance (among ties, the nearest to
    /// `crossing`), and that clearance.
    fn gate_centre(&self, solids: &Solids, door: &DoorGeom, crossing: Vec2) -> Option<(Vec2, f64)> {
        let steps = (door.width_m / 0.01).ceil().clamp(1.0, 100_000.0) as usize;
        let mut best: Option<(f64, f64, Vec2)> = None;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let p = [
                door.from[0] + t * (door.to[0] - door.from[0]),
                door.from[1] + t * (door.to[1] - door.from[1]),
            ];
            let c = solids.clearance_below(p, self.pref_m);
            let d = (p[0] - crossing[0]).hypot(p[1] - crossing[1]);
            let better = match best {
                None => true,
                Some((bc, bd, _)) => c > bc + 1e-9 || (c > bc - 1e-9 && d < bd),
            };
            if better {
                best = Some((c, d, p));
            }
        }
        best.map(|(c, _, p)| (p, c))
    }

    /// Pulls a path taut: from each corner, the farthest point whose straight segment keeps the
    /// least clearance of the points it skips (up to the preferred clearance), less
    /// [`SLACK_M`]. Neighbouring points are always joined.
    fn smooth(&self, solids: &Solids, pts: &[(Vec2, f64)]) -> Vec<Vec2> {
        let mut out = Vec::new();
        if pts.is_empty() {
            return out;
        }
        let mut a = 0;
        out.push(pts[0].0);
        while a + 1 < pts.len() {
            let mut least = pts[a].1.min(self.pref_m);
            let mut j = a + 1;
            let mut best = a + 1;
            while j < pts.len() {
                least = least.min(pts[j].1);
                if j > a + 1
                    && solids.segment_clearance(pts[a].0, pts[j].0, self.pref_m) < least - SLACK_M
                {
                    break;
                }
                best = j;
                j += 1;
            }
            out.push(pts[best].0);
            a = best;
        }
        out.dedup();
        out
    }

    /// The route along `polyline`: its transit cells, length and least clearance.
    fn finish(&self, solids: &Solids, polyline: Vec<Vec2>) -> TransitRoute {
        let mut cells = Vec::new();
        let mut min_clearance_m = self.pref_m;
        for w in polyline.windows(2) {
            let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            let parts = (len / CELL_SIZE_M - 1e-9).ceil().max(1.0) as usize;
            for k in 0..parts {
                let t = k as f64 / parts as f64;
                cells.push([
                    w[0][0] + t * (w[1][0] - w[0][0]),
                    w[0][1] + t * (w[1][1] - w[0][1]),
                ]);
            }
            min_clearance_m =
                min_clearance_m.min(solids.segment_clearance(w[0], w[1], self.pref_m));
        }
        if let Some(last) = polyline.last() {
            cells.push(*last);
            if polyline.len() == 1 {
                min_clearance_m = solids.clearance_below(*last, self.pref_m);
            }
        }
        TransitRoute {
            length_m: path_length_m(&polyline),
            polyline,
            cells,
            min_clearance_m,
        }
    }
}

/// A gate: the points through a door (lead in, the opening's best point, lead out).
#[derive(Debug, Clone)]
struct Gate {
    points: Vec<Vec2>,
    centre: Vec2,
    need: f64,
}

/// Appends `pts` to `out`, leaving out a first point equal to the last one there.
fn append(out: &mut Vec<Vec2>, pts: &[Vec2]) {
    for p in pts {
        if out.last() != Some(p) {
            out.push(*p);
        }
    }
}
