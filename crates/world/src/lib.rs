//! Scoutflow's world model, the paper's Map Management geometry as a library with no I/O.
//!
//! - [`World`]: the static part, built once from a [`scoutflow_map::Map`]: explorable cells per
//!   room, wall and obstacle shapes for `parry2d` ray casts and collision checks, the room graph.
//! - [`Exploration`]: the dynamic part: which cells are explored, an `rstar` R-tree of the
//!   unexplored cells of each room. The map manager keeps one from the believed (possibly noisy)
//!   pose, the simulator keeps one from the true pose (true coverage).
//! - [`World::transit_route`]: a transit path planned with the vehicle's real clearance (module
//!   `transit`: a 0.05 m lattice, gates through doors, smoothed and checked with parry2d), and
//!   [`TransitCells`], the transit sub-map of points at most 0.5 m apart along it.
//! - [`reach`]: which rooms each start cannot reach, before flight.
//! - [`search_observation`] and [`transit_observation`]: the 47- and 48-value vectors of SPEC.md.
//! - [`bounds`]: the kinematic lower bounds of SPEC.md.
//!
//! Conventions (see each item): body angles counter-clockwise from body x; exploration sector k
//! holds body angles [45k - 22.5, 45k + 22.5) degrees ([`sector_index`]); a transit sector
//! with no cell reads [`World::transit_empty_sector_m`]. Bad input (indices out of range,
//! non-finite poses) never panics.

use rstar::RTree;
use scoutflow_map::{Map, Vec2};
use scoutflow_msg::{HAZARD_RAYS, Pose2, SECTORS};

pub mod bounds;
mod cells;
mod exploration;
mod geometry;
mod observation;
pub mod reach;
mod sectors;
mod tiles;
mod transit;

pub use observation::{search_observation, search_observation_in, transit_observation};
pub use sectors::sector_index;

use cells::RoomCells;
use exploration::RoomExploration;
use geometry::Solids;
use sectors::CellPoint;
use std::sync::{Arc, OnceLock};
use transit::Planner;
pub use transit::{
    GATE_LEAD_M, GATE_MAX_WIDTH_M, NEARNESS_COST, NODE_SPACING_M, PREFERRED_CLEARANCE_M,
    TransitRoute, path_length_m,
};

/// Tunable quantities of the world model (SPEC.md defaults in [`WorldConfig::default`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorldConfig {
    /// Radius of the downward camera footprint, metres (default 1.0).
    pub view_radius_m: f64,
    /// Radius of the vehicle's collision disc, metres (default 0.30).
    pub body_radius_m: f64,
    /// Clip distance of search hazard rays, metres (default 6.0).
    pub search_ray_max_m: f64,
    /// Clip distance of transit hazard rays, metres (default 2.5).
    pub transit_ray_max_m: f64,
    /// Extra clearance a transit path keeps beyond the body radius, metres (default 0.1).
    pub transit_margin_m: f64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            view_radius_m: 1.0,
            body_radius_m: 0.30,
            search_ray_max_m: 6.0,
            transit_ray_max_m: 2.5,
            transit_margin_m: 0.1,
        }
    }
}

impl WorldConfig {
    /// The clearance a transit path keeps from every wall and obstacle: body radius plus
    /// transit margin, metres.
    pub fn transit_clearance_m(&self) -> f64 {
        self.body_radius_m + self.transit_margin_m
    }
}

/// One 0.5 m cell of a room.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Centre of the cell, metres.
    pub center: Vec2,
    /// Whether the centre is clear of walls and obstacles (only explorable cells count in the
    /// area searched).
    pub explorable: bool,
}

/// Why no transit path could be laid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransitError {
    /// The target room index is not a room of the map.
    #[error("room {0} does not exist")]
    NoSuchRoom(usize),
    /// The start lies in no free cell of the map (inside a wall or an obstacle, or outside).
    #[error("the start ({0:.2}, {1:.2}) is not in a free cell of the map")]
    StartNotFree(f64, f64),
    /// No free path with the required clearance joins the start and the target room.
    #[error("no path with {clearance_m:.2} m clearance reaches room {room}")]
    Unreachable {
        /// Target room index.
        room: usize,
        /// Clearance asked for, metres.
        clearance_m: f64,
    },
}

/// The static world: geometry, cells and room graph of one map.
#[derive(Debug, Clone)]
pub struct World {
    map: Map,
    config: WorldConfig,
    solids: Solids,
    rooms: Vec<RoomCells>,
    /// The transit planner, built on the first transit asked for.
    planner: OnceLock<Arc<Planner>>,
    /// Routes already planned, by start (its bits) and room.
    routes: RouteCache,
    /// Body-frame unit directions of the 36 standard hazard rays.
    dirs_36: [Vec2; HAZARD_RAYS],
}

/// The routes [`World::transit_route`] has planned, keyed by the start's exact bits and the room:
/// a route is a pure function of them, so a cached one is the one planning would give. The swarm's
/// allocation asks for the route of every free vehicle to every open room, and the vehicles of one
/// process ask for the same ones (the same broadcast positions) within a tick: 64 vehicles spent
/// 87 % of their time planning those again. Bounded: cleared when full. A clone starts empty.
#[derive(Debug, Default)]
struct RouteCache(std::sync::Mutex<Routes>);

type Routes = std::collections::HashMap<(u64, u64, usize), Result<TransitRoute, TransitError>>;

impl RouteCache {
    fn lock(&self) -> std::sync::MutexGuard<'_, Routes> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Clone for RouteCache {
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Routes a [`RouteCache`] holds before it is cleared.
const ROUTE_CACHE: usize = 2048;

/// Rays cast per batch (stack buffers).
const RAY_BATCH: usize = 64;

impl World {
    /// Builds the world of a validated map.
    pub fn new(map: Map, config: WorldConfig) -> Self {
        let solids = Solids::new(&map);
        let rooms = map
            .rooms
            .iter()
            .map(|r| RoomCells::new(r, &solids))
            .collect();
        let mut dirs_36 = [[0.0; 2]; HAZARD_RAYS];
        for (k, d) in dirs_36.iter_mut().enumerate() {
            let (s, c) = (k as f64 * std::f64::consts::TAU / HAZARD_RAYS as f64).sin_cos();
            *d = [c, s];
        }
        Self {
            map,
            config,
            solids,
            rooms,
            planner: OnceLock::new(),
            routes: RouteCache::default(),
            dirs_36,
        }
    }

    pub(crate) fn solids(&self) -> &Solids {
        &self.solids
    }

    pub(crate) fn room_cells(&self, room: usize) -> Option<&RoomCells> {
        self.rooms.get(room)
    }

    /// Cells (columns along x, rows along y) of room `room`; (0, 0) out of range.
    pub fn grid_size(&self, room: usize) -> (usize, usize) {
        self.rooms.get(room).map_or((0, 0), |r| (r.nx, r.ny))
    }

    /// The value of a transit sector that holds no remaining cell: the largest room diagonal the
    /// map allows, `max_room_size_m * sqrt(2)` (14.14 m for the default 10 m sub-maps).
    pub fn transit_empty_sector_m(&self) -> f64 {
        self.map.max_room_size_m * std::f64::consts::SQRT_2
    }

    /// The map it was built from.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Every cell of room `room`, row-major from the room's lower-left corner.
    /// Out of range: empty.
    pub fn cells(&self, room: usize) -> &[Cell] {
        self.rooms.get(room).map_or(&[], |r| r.cells.as_slice())
    }

    /// Number of explorable cells of room `room`.
    /// Out of range: 0.
    pub fn explorable_count(&self, room: usize) -> usize {
        self.rooms.get(room).map_or(0, |r| r.explorable)
    }

    /// Distances along `n` rays from `pose` at body angles `k * 360 / n` degrees to the first wall,
    /// obstacle or other vehicle's disc (centres in `others_in_world`), clipped to `max_m`.
    ///
    /// A ray starting inside a solid reads 0. A negative or NaN `max_m` counts as 0; a
    /// non-finite pose gives 0 on every ray. `others_in_world` must not hold the vehicle itself.
    pub fn hazard_rays(&self, pose: &Pose2, others_in_world: &[Vec2], max_m: f64, out: &mut [f32]) {
        let max_m = max_m.max(0.0);
        let origin = pose.position();
        if !(origin[0].is_finite() && origin[1].is_finite() && pose.yaw_rad.is_finite()) {
            out.fill(0.0);
            return;
        }
        let n = out.len();
        let (s, c) = pose.yaw_rad.sin_cos();
        let radius = self.config.body_radius_m;
        for (b, chunk) in out.chunks_mut(RAY_BATCH).enumerate() {
            let mut dirs = [[0.0; 2]; RAY_BATCH];
            for (k, d) in dirs.iter_mut().enumerate().take(chunk.len()) {
                let idx = b * RAY_BATCH + k;
                let body = if n == HAZARD_RAYS {
                    self.dirs_36[idx]
                } else {
                    let (sa, ca) = (idx as f64 * std::f64::consts::TAU / n as f64).sin_cos();
                    [ca, sa]
                };
                *d = [c * body[0] - s * body[1], s * body[0] + c * body[1]];
            }
            let mut dist = [0.0; RAY_BATCH];
            let m = chunk.len();
            self.solids.cast_rays(
                origin,
                &dirs[..m],
                others_in_world,
                radius,
                max_m,
                &mut dist[..m],
            );
            for (o, d) in chunk.iter_mut().zip(dist.iter()) {
                *o = *d as f32;
            }
        }
    }

    /// Whether a body disc at `position` touches a wall, an obstacle or another vehicle's disc.
    ///
    /// Touching counts (distance <= radius). `others_in_world` must not hold the vehicle itself.
    /// A non-finite position collides.
    pub fn collides(&self, position: Vec2, others_in_world: &[Vec2]) -> bool {
        if !(position[0].is_finite() && position[1].is_finite()) {
            return true;
        }
        let r = self.config.body_radius_m.max(0.0);
        let r2 = 4.0 * r * r;
        self.solids.clearance_below(position, r + 1.0) <= r
            || others_in_world.iter().any(|o| {
                let (dx, dy) = (o[0] - position[0], o[1] - position[1]);
                dx * dx + dy * dy <= r2
            })
    }

    /// Distance from `position` to the nearest wall or obstacle surface, metres (0 inside one).
    /// `f64::INFINITY` for a map without walls and obstacles; 0 for a non-finite position.
    pub fn clearance_m(&self, position: Vec2) -> f64 {
        if !(position[0].is_finite() && position[1].is_finite()) {
            return 0.0;
        }
        self.solids.clearance_below(position, f64::INFINITY)
    }

    /// Whether the straight segment from `a` to `b` crosses a wall (obstacles do not block the
    /// downward camera).
    ///
    /// A wall here is its centre line extended by half the thickness at each end (the same
    /// extent as its rectangle), touching counts, and the test is exact (orientation signs), so a
    /// line of sight through the point where two walls meet is blocked. Door openings, cut out
    /// of the walls, let it pass.
    pub fn wall_between(&self, a: Vec2, b: Vec2) -> bool {
        self.solids.wall_between(a, b, 0..self.solids.walls.len())
    }

    fn planner(&self) -> &Planner {
        self.planner.get_or_init(|| {
            Arc::new(Planner::new(
                &self.map,
                &self.solids,
                self.config.transit_clearance_m(),
                self.config.view_radius_m,
            ))
        })
    }

    /// The transit path of SPEC.md, planned with the vehicle's real clearance (issue 18): the
    /// transit cells (points at most 0.5 m apart, every corner included) along a smoothed path
    /// from `from` to room `to_room` that keeps at least `body_radius_m + transit_margin_m` from
    /// every wall and obstacle. See [`World::transit_route`].
    pub fn transit_path(&self, from: Vec2, to_room: usize) -> Result<Vec<Vec2>, TransitError> {
        self.transit_route(from, to_room).map(|r| r.cells)
    }

    /// The transit route from `from` to room `to_room` (module `transit`): a shortest path over
    /// a 0.05 m lattice of the nodes that keep the clearance (`body_radius_m +
    /// transit_margin_m`), whose steps cost more the nearer they come to a hazard (up to
    /// [`PREFERRED_CLEARANCE_M`]), straight through each door of at most [`GATE_MAX_WIDTH_M`]
    /// along its normal for up to [`GATE_LEAD_M`] each side, pulled taut where the straight
    /// segment (checked against every wall and obstacle with parry2d distances) keeps the
    /// clearance the lattice path had; then the transit cells along it.
    ///
    /// The path starts at the free node nearest `from` (within 1 m, no wall between; else
    /// [`TransitError::StartNotFree`]) and ends at the nearest node of the target room that lies
    /// the view radius plus 0.6 m from each of the room's doors and the clearance inside its
    /// rectangle (else the clearance inside it, else anywhere in it). Deterministic.
    pub fn transit_route(&self, from: Vec2, to_room: usize) -> Result<TransitRoute, TransitError> {
        let key = (from[0].to_bits(), from[1].to_bits(), to_room);
        if let Some(r) = self.routes.lock().get(&key) {
            return r.clone();
        }
        let r = self
            .planner()
            .route(&self.map, &self.solids, from, to_room, &[], 0.0);
        let mut cache = self.routes.lock();
        if cache.len() >= ROUTE_CACHE {
            cache.clear();
        }
        cache.insert(key, r.clone());
        r
    }

    /// Whether [`World::transit_route`] finds a way from `from` into room `to_room` (without
    /// laying it; errors as there).
    pub fn transit_reaches(&self, from: Vec2, to_room: usize) -> Result<bool, TransitError> {
        self.planner()
            .reaches(&self.map, &self.solids, from, to_room)
    }

    /// [`World::transit_path`] around stalled vehicles: lattice nodes within `radius_m` of a
    /// point of `blocked` are not free.
    pub fn transit_path_avoiding(
        &self,
        from: Vec2,
        to_room: usize,
        blocked: &[Vec2],
        radius_m: f64,
    ) -> Result<Vec<Vec2>, TransitError> {
        self.planner()
            .route(&self.map, &self.solids, from, to_room, blocked, radius_m)
            .map(|r| r.cells)
    }

    /// Distance from the segment `a`-`b` to the nearest wall or obstacle surface (parry2d), or
    /// `limit_m` if none is nearer; 0 where it touches one.
    pub fn segment_clearance_m(&self, a: Vec2, b: Vec2, limit_m: f64) -> f64 {
        self.solids.segment_clearance(a, b, limit_m)
    }
}

/// What is explored: per room, a flag per cell and an R-tree of the unexplored explorable cells.
#[derive(Debug, Clone)]
pub struct Exploration {
    rooms: Vec<RoomExploration>,
}

impl Exploration {
    /// Nothing explored yet.
    pub fn new(world: &World) -> Self {
        Self {
            rooms: (0..world.map.rooms.len())
                .map(|r| RoomExploration::new(world, r))
                .collect(),
        }
    }

    /// Marks explored every explorable cell, of any room, whose centre is within the view radius
    /// of `position` and not behind a wall; returns how many were newly explored.
    ///
    /// "Within" includes the boundary (distance <= view radius). The position may lie outside
    /// every room (a noisy pose). `world` must be the world this was made from; a non-finite
    /// position marks nothing.
    pub fn mark_seen(&mut self, world: &World, position: Vec2) -> usize {
        self.mark_seen_with(world, position, &mut |_, _| {})
    }

    /// [`Exploration::mark_seen`] that also calls `on_new(room, cell)` for each newly explored
    /// cell (what a vehicle shares with the swarm), in room order, then the R-tree's order.
    pub fn mark_seen_with(
        &mut self,
        world: &World,
        position: Vec2,
        on_new: &mut dyn FnMut(usize, usize),
    ) -> usize {
        self.mark_seen_within(world, position, world.config().view_radius_m, on_new)
    }

    /// [`Exploration::mark_seen_with`] with a radius of its own instead of the view radius: the
    /// map manager's conservative belief marks only what lies within the view radius less a
    /// margin for the pose estimate's error. A negative or non-finite radius marks nothing.
    pub fn mark_seen_within(
        &mut self,
        world: &World,
        position: Vec2,
        radius_m: f64,
        on_new: &mut dyn FnMut(usize, usize),
    ) -> usize {
        if !(position[0].is_finite() && position[1].is_finite() && radius_m.is_finite()) {
            return 0;
        }
        self.rooms
            .iter_mut()
            .enumerate()
            .map(|(room, state)| {
                exploration::mark_seen_room(state, world, room, position, radius_m, &mut |cell| {
                    on_new(room, cell)
                })
            })
            .sum()
    }

    /// Marks one cell explored (index into [`World::cells`]); true if it was not yet.
    /// Cells that are not explorable, and indices out of range, are left alone (false).
    pub fn mark_cell(&mut self, room: usize, cell: usize) -> bool {
        let Some(state) = self.rooms.get_mut(room) else {
            return false;
        };
        let Some(flag) = state.explored.get_mut(cell) else {
            return false;
        };
        if *flag {
            return false;
        }
        // Only explorable cells are in the tree; removing one proves it explorable.
        let Some(center) = state.centres.get(cell) else {
            return false;
        };
        let found = state
            .unexplored
            .remove(&CellPoint::new(*center, cell))
            .is_some();
        if found {
            *flag = true;
            state.explored_count += 1;
            let dirty = state.open.dirty_bit(cell);
            state.forget_explored(dirty);
        }
        found
    }

    /// Whether cell `cell` of room `room` is explored.
    /// Out of range, or not explorable: false.
    pub fn is_explored(&self, room: usize, cell: usize) -> bool {
        self.rooms
            .get(room)
            .and_then(|s| s.explored.get(cell))
            .copied()
            .unwrap_or(false)
    }

    /// Number of explored explorable cells of room `room`.
    /// Out of range: 0.
    pub fn explored_count(&self, room: usize) -> usize {
        self.rooms.get(room).map_or(0, |s| s.explored_count)
    }

    /// Number of unexplored explorable cells of room `room` (out of range: 0).
    pub fn unexplored_count(&self, room: usize) -> usize {
        self.rooms.get(room).map_or(0, |s| s.unexplored.size())
    }

    /// Explored explorable cells / explorable cells of room `room`, in [0, 1].
    /// A room without explorable cells counts as fully searched (1); out of range: 0.
    pub fn area_fraction(&self, room: usize) -> f64 {
        match self.rooms.get(room) {
            Some(s) if s.explorable == 0 => 1.0,
            Some(s) => s.explored_count as f64 / s.explorable as f64,
            None => 0.0,
        }
    }

    /// For each of the 8 sectors (centred on body angle 45 k degrees, 45 degrees wide), the
    /// distance from `pose` to the nearest unexplored explorable cell centre of room `room`, or
    /// the room's diagonal where the sector has none.
    ///
    /// Sector k holds body angles [45k - 22.5, 45k + 22.5) degrees (see [`sector_index`]).
    /// Room out of range: all 0. A non-finite pose: all the diagonal.
    pub fn sector_distances(&self, world: &World, room: usize, pose: &Pose2, out: &mut [f32; 8]) {
        let (Some(state), Some(r)) = (self.rooms.get(room), world.map.rooms.get(room)) else {
            out.fill(0.0);
            return;
        };
        state
            .open
            .fill_sectors(None, pose, r.diagonal_m() as f32, out);
    }

    /// [`Exploration::sector_distances`] over the unexplored cells of room `room` whose centres
    /// lie in `region` only (a swarm vehicle's share of a room it searches with others).
    pub fn sector_distances_in(
        &self,
        world: &World,
        room: usize,
        region: &Region,
        pose: &Pose2,
        out: &mut [f32; 8],
    ) {
        let (Some(state), Some(r)) = (self.rooms.get(room), world.map.rooms.get(room)) else {
            out.fill(0.0);
            return;
        };
        state.open.fill_sectors(
            Some((region.lo, region.hi)),
            pose,
            r.diagonal_m() as f32,
            out,
        );
    }

    /// The unexplored explorable cells of room `room` whose centres lie in `region`.
    pub fn unexplored_in(&self, room: usize, region: &Region) -> usize {
        self.rooms.get(room).map_or(0, |s| {
            s.unexplored
                .locate_in_envelope(rstar::AABB::from_corners(region.lo, region.hi))
                .count()
        })
    }

    /// The centres of the unexplored explorable cells of room `room`, in the tree's order.
    pub fn unexplored_centres(&self, room: usize) -> Vec<Vec2> {
        self.rooms.get(room).map_or(Vec::new(), |s| {
            s.unexplored.iter().map(|p| *p.geom()).collect()
        })
    }
}

/// A part of a room that one of several vehicles searching it takes (a box, edges included,
/// world frame): its search observation sees only the unexplored cells inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Lower corner, metres.
    pub lo: Vec2,
    /// Upper corner, metres.
    pub hi: Vec2,
}

/// A transit sub-map: the remaining cells of a transit path, in an R-tree.
#[derive(Debug, Clone)]
pub struct TransitCells {
    cells: Vec<Vec2>,
    consumed: Vec<bool>,
    tree: RTree<CellPoint>,
    target_room: usize,
}

impl TransitCells {
    /// A transit sub-map from a path's cell centres.
    pub fn new(path: &[Vec2], target_room: usize) -> Self {
        let points = path
            .iter()
            .enumerate()
            .map(|(i, p)| CellPoint::new(*p, i))
            .collect();
        Self {
            cells: path.to_vec(),
            consumed: vec![false; path.len()],
            tree: RTree::bulk_load(points),
            target_room,
        }
    }

    /// The room the path leads to.
    pub fn target_room(&self) -> usize {
        self.target_room
    }

    /// Removes the cells within the view radius of `position`; returns how many.
    ///
    /// "Within" includes the boundary; no line-of-sight test (the path keeps clear of walls).
    pub fn consume_seen(&mut self, view_radius_m: f64, position: Vec2) -> usize {
        let r2 = view_radius_m * view_radius_m;
        if !(position[0].is_finite() && position[1].is_finite() && view_radius_m >= 0.0) {
            return 0;
        }
        let mut n = 0;
        for p in self.tree.drain_within_distance(position, r2) {
            if let Some(flag) = self.consumed.get_mut(p.data) {
                *flag = true;
                n += 1;
            }
        }
        n
    }

    /// [`TransitCells::consume_seen`] with line of sight: a cell behind a wall of `world` stays
    /// (a path that starts in a corner may run on the far side of the wall within the view
    /// radius; consuming those cells would point the vehicle through the wall).
    pub fn consume_visible(&mut self, world: &World, position: Vec2) -> usize {
        let view_radius_m = world.config().view_radius_m;
        let r2 = view_radius_m * view_radius_m;
        if !(position[0].is_finite() && position[1].is_finite() && view_radius_m >= 0.0) {
            return 0;
        }
        let seen: Vec<CellPoint> = self
            .tree
            .locate_within_distance(position, r2)
            .filter(|p| {
                self.cells
                    .get(p.data)
                    .is_some_and(|c| !world.wall_between(position, *c))
            })
            .copied()
            .collect();
        let mut n = 0;
        for p in seen {
            if self.tree.remove(&p).is_some()
                && let Some(flag) = self.consumed.get_mut(p.data)
            {
                *flag = true;
                n += 1;
            }
        }
        n
    }

    /// Cells not yet consumed.
    pub fn remaining(&self) -> usize {
        self.tree.size()
    }

    /// Centres of the cells not yet consumed, in path order.
    pub fn remaining_cells(&self) -> Vec<Vec2> {
        self.cells
            .iter()
            .zip(&self.consumed)
            .filter(|(_, c)| !**c)
            .map(|(p, _)| *p)
            .collect()
    }

    /// Per sector, the distance from `pose` to the nearest remaining cell in it (`empty_m` where
    /// none); returns the nearest remaining cell, if any.
    pub fn sector_distances(
        &self,
        pose: &Pose2,
        empty_m: f32,
        out: &mut [f32; SECTORS],
    ) -> Option<Vec2> {
        sectors::fill_sectors(&self.tree, pose, empty_m, out)
    }
}
