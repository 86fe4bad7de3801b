//! Scoutflow's world model, the paper's Map Management geometry as a library with no I/O.
//!
//! - [`World`]: the static part, built once from a [`scoutflow_map::Map`]: explorable cells per
//!   room, wall and obstacle shapes for `parry2d` ray casts and collision checks, the room graph.
//! - [`Exploration`]: the dynamic part: which cells are explored, an `rstar` R-tree of the
//!   unexplored cells of each room. The map manager keeps one from the believed (possibly noisy)
//!   pose, the simulator keeps one from the true pose (true coverage).
//! - [`TransitCells`]: a transit sub-map, the string of cells of an L1 path to a target room.
//! - [`search_observation`] and [`transit_observation`]: the 47- and 48-value vectors of SPEC.md.
//! - [`bounds`]: the kinematic lower bounds of SPEC.md.
//!
//! SKELETON: signatures fixed by the lead; bodies are filled in by the world-model work.

use scoutflow_map::{Map, Vec2};
use scoutflow_msg::{BodyVelocity, Pose2, SearchObservation, TransitObservation};

pub mod bounds;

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
    /// Extra clearance a transit path keeps beyond the body radius, metres (default 0.2).
    pub transit_margin_m: f64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            view_radius_m: 1.0,
            body_radius_m: 0.30,
            search_ray_max_m: 6.0,
            transit_ray_max_m: 2.5,
            transit_margin_m: 0.2,
        }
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
}

impl World {
    /// Builds the world of a validated map.
    pub fn new(map: Map, config: WorldConfig) -> Self {
        Self { map, config }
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
    pub fn cells(&self, room: usize) -> &[Cell] {
        let _ = room;
        todo!()
    }

    /// Number of explorable cells of room `room`.
    pub fn explorable_count(&self, room: usize) -> usize {
        let _ = room;
        todo!()
    }

    /// Distances along `n` rays from `pose` at body angles `k * 360 / n` degrees to the first wall,
    /// obstacle or other vehicle's disc (centres in `others_in_world`), clipped to `max_m`.
    pub fn hazard_rays(&self, pose: &Pose2, others_in_world: &[Vec2], max_m: f64, out: &mut [f32]) {
        let _ = (pose, others_in_world, max_m, out);
        todo!()
    }

    /// Whether a body disc at `position` touches a wall, an obstacle or another vehicle's disc.
    pub fn collides(&self, position: Vec2, others_in_world: &[Vec2]) -> bool {
        let _ = (position, others_in_world);
        todo!()
    }

    /// Distance from `position` to the nearest wall or obstacle surface, metres (0 inside one).
    pub fn clearance_m(&self, position: Vec2) -> f64 {
        let _ = position;
        todo!()
    }

    /// Whether the straight segment from `a` to `b` crosses a wall (obstacles do not block the
    /// downward camera).
    pub fn wall_between(&self, a: Vec2, b: Vec2) -> bool {
        let _ = (a, b);
        todo!()
    }

    /// The L1 transit path of SPEC.md: cell centres of a 4-connected shortest path over the
    /// free cells of the whole map (clearance at least body radius plus margin), from the cell
    /// holding `from` to a cell inside room `to_room`, at least the clearance away from its
    /// boundary where possible. Among shortest paths, the one with the fewest turns.
    pub fn transit_path(&self, from: Vec2, to_room: usize) -> Result<Vec<Vec2>, TransitError> {
        let _ = (from, to_room);
        todo!()
    }
}

/// What is explored: per room, a flag per cell and an R-tree of the unexplored explorable cells.
#[derive(Debug, Clone)]
pub struct Exploration {}

impl Exploration {
    /// Nothing explored yet.
    pub fn new(world: &World) -> Self {
        let _ = world;
        todo!()
    }

    /// Marks explored every explorable cell, of any room, whose centre is within the view radius
    /// of `position` and not behind a wall; returns how many were newly explored.
    pub fn mark_seen(&mut self, world: &World, position: Vec2) -> usize {
        let _ = (world, position);
        todo!()
    }

    /// Marks one cell explored (index into [`World::cells`]); true if it was not yet.
    pub fn mark_cell(&mut self, room: usize, cell: usize) -> bool {
        let _ = (room, cell);
        todo!()
    }

    /// Whether cell `cell` of room `room` is explored.
    pub fn is_explored(&self, room: usize, cell: usize) -> bool {
        let _ = (room, cell);
        todo!()
    }

    /// Number of explored explorable cells of room `room`.
    pub fn explored_count(&self, room: usize) -> usize {
        let _ = room;
        todo!()
    }

    /// Explored explorable cells / explorable cells of room `room`, in [0, 1].
    pub fn area_fraction(&self, room: usize) -> f64 {
        let _ = room;
        todo!()
    }

    /// For each of the 8 sectors (centred on body angle 45 k degrees, 45 degrees wide), the
    /// distance from `pose` to the nearest unexplored explorable cell centre of room `room`, or
    /// the room's diagonal where the sector has none.
    pub fn sector_distances(&self, world: &World, room: usize, pose: &Pose2, out: &mut [f32; 8]) {
        let _ = (world, room, pose, out);
        todo!()
    }
}

/// A transit sub-map: the remaining cells of a transit path, in an R-tree.
#[derive(Debug, Clone)]
pub struct TransitCells {}

impl TransitCells {
    /// A transit sub-map from a path's cell centres.
    pub fn new(path: &[Vec2], target_room: usize) -> Self {
        let _ = (path, target_room);
        todo!()
    }

    /// The room the path leads to.
    pub fn target_room(&self) -> usize {
        todo!()
    }

    /// Removes the cells within the view radius of `position`; returns how many.
    pub fn consume_seen(&mut self, view_radius_m: f64, position: Vec2) -> usize {
        let _ = (view_radius_m, position);
        todo!()
    }

    /// Cells not yet consumed.
    pub fn remaining(&self) -> usize {
        todo!()
    }

    /// Centres of the cells not yet consumed, in path order.
    pub fn remaining_cells(&self) -> Vec<Vec2> {
        todo!()
    }
}

/// The 47-value search observation of SPEC.md for a vehicle at `pose` (the believed pose)
/// searching room `room`, with measured velocity `vel` and other vehicles at `others_in_world`.
pub fn search_observation(
    world: &World,
    exploration: &Exploration,
    room: usize,
    pose: &Pose2,
    vel: &BodyVelocity,
    others_in_world: &[Vec2],
) -> SearchObservation {
    let _ = (world, exploration, room, pose, vel, others_in_world);
    todo!()
}

/// The 48-value transit observation of SPEC.md.
pub fn transit_observation(
    world: &World,
    transit: &TransitCells,
    pose: &Pose2,
    vel: &BodyVelocity,
    others_in_world: &[Vec2],
) -> TransitObservation {
    let _ = (world, transit, pose, vel, others_in_world);
    todo!()
}
