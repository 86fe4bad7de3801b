//! The map manager operator of Scoutflow (the paper's Map Management module).
//!
//! At 20 Hz it takes the pose estimate and measured velocity, marks what the vehicle sees in its
//! belief of the map (an R-tree of unexplored cells per room), and makes the local planner's
//! observation: the 47-value search observation of the current room, or the 48-value transit
//! observation of the transit sub-map while the vehicle moves between rooms. It also keeps the
//! global planner's observation (location and searched rooms) and tells when a macro action is
//! complete: a room is searched once its believed area reaches the threshold; a move is done once
//! the vehicle is inside the target room.

use std::sync::Arc;

use scoutflow_map::{RoomKind, Vec2};
use scoutflow_msg::{
    BodyVelocity, GlobalObservation, Pose2, SearchObservation, TransitObservation,
};
use scoutflow_world::{
    Exploration, TransitCells, TransitError, World, search_observation, transit_observation,
};

/// Configuration of the map manager.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MapManagerConfig {
    /// Believed area fraction at which a room counts as searched (the paper's Case 3: 0.5).
    pub search_threshold: f64,
    /// How far inside the target room the vehicle must be for a move to be complete, metres.
    pub arrive_margin_m: f64,
}

impl Default for MapManagerConfig {
    fn default() -> Self {
        Self {
            search_threshold: 0.5,
            arrive_margin_m: 0.6,
        }
    }
}

/// What the vehicle is doing, as the map manager sees it.
#[derive(Debug, Clone)]
pub enum Task {
    /// Waiting for a macro action.
    Idle,
    /// Searching this room.
    Search {
        /// Room index.
        room: usize,
    },
    /// Following a transit sub-map.
    Transit {
        /// The remaining transit cells (they hold the target room).
        cells: TransitCells,
    },
}

/// The local planner's input the map manager made this tick.
#[derive(Debug, Clone, PartialEq)]
pub enum LocalObservation {
    /// Search the room of this kind.
    Search {
        /// Kind of the room being searched.
        kind: RoomKind,
        /// The 47-value observation.
        obs: SearchObservation,
    },
    /// Follow the transit sub-map.
    Transit {
        /// The 48-value observation.
        obs: TransitObservation,
    },
    /// No task: hover.
    Hover,
}

/// A macro action that finished this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Completed {
    /// The room reached the search threshold.
    Searched(usize),
    /// The vehicle arrived in this room.
    Arrived(usize),
}

/// Everything one tick produces.
#[derive(Debug, Clone, PartialEq)]
pub struct MapManagerOutput {
    /// The local planner's input.
    pub local: LocalObservation,
    /// The macro action completed this tick, if any.
    pub completed: Option<Completed>,
    /// Cells newly explored in the belief this tick.
    pub newly_explored: usize,
}

/// Why a macro action was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapManagerError {
    /// The action names a room the map does not have.
    #[error("room {0} does not exist")]
    NoSuchRoom(usize),
    /// No transit path could be laid.
    #[error("cannot lay a transit path: {0}")]
    Transit(#[from] TransitError),
}

/// The map manager operator: a plain state machine, no I/O.
#[derive(Debug, Clone)]
pub struct MapManager {
    world: Arc<World>,
    config: MapManagerConfig,
    belief: Exploration,
    location: usize,
    searched: Vec<bool>,
    task: Task,
}

impl MapManager {
    /// A map manager for a vehicle that starts in room `start_room`.
    pub fn new(world: Arc<World>, config: MapManagerConfig, start_room: usize) -> Self {
        let belief = Exploration::new(&world);
        let n = world.map().rooms.len();
        Self {
            world,
            config,
            belief,
            location: start_room.min(n.saturating_sub(1)),
            searched: vec![false; n],
            task: Task::Idle,
        }
    }

    /// The belief map.
    pub fn belief(&self) -> &Exploration {
        &self.belief
    }

    /// The task in hand.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The configuration.
    pub fn config(&self) -> &MapManagerConfig {
        &self.config
    }

    /// The global planner's observation.
    pub fn global_observation(&self) -> GlobalObservation {
        GlobalObservation {
            location: self.location,
            searched: self.searched.clone(),
        }
    }

    /// Marks a room searched without flying it (a room claimed or finished by another vehicle).
    pub fn mark_searched(&mut self, room: usize) {
        if let Some(s) = self.searched.get_mut(room) {
            *s = true;
        }
    }

    /// Takes a macro action: the current room means search it, another room means move there
    /// (a transit sub-map is laid from `pose_estimate`).
    pub fn on_global_action(
        &mut self,
        room: usize,
        pose_estimate: &Pose2,
    ) -> Result<(), MapManagerError> {
        if room >= self.searched.len() {
            return Err(MapManagerError::NoSuchRoom(room));
        }
        if room == self.location {
            self.task = Task::Search { room };
        } else {
            let path = self.world.transit_path(pose_estimate.position(), room)?;
            self.task = Task::Transit {
                cells: TransitCells::new(&path, room),
            };
        }
        Ok(())
    }

    /// One 20 Hz tick with the pose estimate, the measured velocity and the positions of other
    /// vehicles (empty for one vehicle).
    pub fn on_pose(
        &mut self,
        pose: &Pose2,
        vel: &BodyVelocity,
        others: &[Vec2],
    ) -> MapManagerOutput {
        let p = pose.position();
        let newly_explored = self.belief.mark_seen(&self.world, p);
        let view = self.world.config().view_radius_m;
        let mut completed = None;
        match &mut self.task {
            Task::Idle => {}
            Task::Search { room } => {
                let room = *room;
                if self.belief.area_fraction(room) >= self.config.search_threshold {
                    self.searched[room] = true;
                    self.task = Task::Idle;
                    completed = Some(Completed::Searched(room));
                }
            }
            Task::Transit { cells } => {
                cells.consume_seen(view, p);
                let target = cells.target_room();
                let arrived = cells.remaining() == 0;
                if arrived || inside(&self.world, self.config.arrive_margin_m, target, p) {
                    self.location = target;
                    self.task = Task::Idle;
                    completed = Some(Completed::Arrived(target));
                }
            }
        }
        let local = match &self.task {
            Task::Idle => LocalObservation::Hover,
            Task::Search { room } => LocalObservation::Search {
                kind: self.world.map().rooms[*room].kind,
                obs: search_observation(&self.world, &self.belief, *room, pose, vel, others),
            },
            Task::Transit { cells } => LocalObservation::Transit {
                obs: transit_observation(&self.world, cells, pose, vel, others),
            },
        };
        MapManagerOutput {
            local,
            completed,
            newly_explored,
        }
    }
}

/// Whether `p` lies inside room `room` at least `margin_m` from its edges.
fn inside(world: &World, margin_m: f64, room: usize, p: Vec2) -> bool {
    world.map().rooms.get(room).is_some_and(|r| {
        p[0] >= r.min[0] + margin_m
            && p[0] <= r.max[0] - margin_m
            && p[1] >= r.min[1] + margin_m
            && p[1] <= r.max[1] - margin_m
    })
}
