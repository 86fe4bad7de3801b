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
    BodyVelocity, CellId, GlobalObservation, Pose2, SearchObservation, TransitObservation,
};
use scoutflow_world::{
    Exploration, TransitCells, TransitError, World, search_observation, transit_observation,
};

/// How far transit paths keep from a stalled vehicle's centre, metres (two body radii, the
/// transit margin and room to pass).
pub const BLOCKER_CLEARANCE_M: f64 = 1.2;

/// Ticks (20 Hz) a transit may go without consuming a cell before its path is laid again from
/// where the vehicle is (8 s).
pub const TRANSIT_STALL_TICKS: u32 = 160;

/// How far inside another room a searching vehicle must be to count as having strayed out of
/// the room it searches, metres.
pub const STRAYED_MARGIN_M: f64 = 0.3;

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

impl Task {
    /// The task as the one number the trace, the status and the swarm's poses carry: 0 idle,
    /// 1 search, 2 transit.
    pub fn mode(&self) -> u8 {
        match self {
            Task::Idle => 0,
            Task::Search { .. } => 1,
            Task::Transit { .. } => 2,
        }
    }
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

impl LocalObservation {
    /// The hazard rays of the observation (SPEC.md: 36 distances, body angles 0, 10, ..., 350
    /// degrees), metres; empty when hovering with no task.
    pub fn hazard_rays(&self) -> &[f32] {
        match self {
            Self::Search { obs, .. } => &obs[..scoutflow_msg::HAZARD_RAYS],
            Self::Transit { obs } => &obs[..scoutflow_msg::HAZARD_RAYS],
            Self::Hover => &[],
        }
    }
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

/// Why a map delta from another vehicle was refused (nothing of it was merged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MergeError {
    /// A cell names a room the map does not have.
    #[error("cell names room {room}; the map has {rooms} rooms")]
    NoSuchRoom {
        /// Room named.
        room: u16,
        /// Rooms in the map.
        rooms: usize,
    },
    /// A cell lies outside its room's grid, or is not explorable (inside an obstacle).
    #[error("cell {cell} of room {room} is outside the room's grid or not explorable")]
    NotExplorable {
        /// Room.
        room: u16,
        /// Cell.
        cell: u16,
    },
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
    /// Own newly explored cells not yet taken for a delta (`None`: not sharing).
    fresh: Option<Vec<CellId>>,
    /// Stalled vehicles that transit paths go around (world frame).
    blockers: Vec<Vec2>,
    /// Ticks of the transit in hand without a cell consumed.
    stalled_ticks: u32,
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
            fresh: None,
            blockers: Vec::new(),
            stalled_ticks: 0,
        }
    }

    /// The world this map manager reads (geometry and cells of every room).
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// A stalled vehicle (lost, or collided) at `position`: transit paths laid from now on keep
    /// [`BLOCKER_CLEARANCE_M`] from it. Returns whether the task in hand is a transit, which the
    /// caller may want to lay again ([`MapManager::on_global_action`]).
    pub fn add_blocker(&mut self, position: Vec2) -> bool {
        self.blockers.push(position);
        matches!(self.task, Task::Transit { .. })
    }

    /// Starts keeping the cells this vehicle explores for [`MapManager::take_fresh`] (a swarm
    /// vehicle shares them; a lone vehicle keeps nothing).
    pub fn share_explored(&mut self) {
        if self.fresh.is_none() {
            self.fresh = Some(Vec::new());
        }
    }

    /// The cells this vehicle explored itself since the last call (empty when not sharing).
    /// Merged cells of other vehicles are never in it.
    pub fn take_fresh(&mut self) -> Vec<CellId> {
        self.fresh.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Merges cells another vehicle explored into the belief. The whole list is checked first, so
    /// a list with one bad cell merges nothing. A room whose believed area reaches the
    /// threshold counts as searched from then on (searched by the swarm). Returns the cells that
    /// were new here.
    pub fn merge(&mut self, cells: &[CellId]) -> Result<usize, MergeError> {
        let rooms = self.world.map().rooms.len();
        for c in cells {
            let r = usize::from(c.room);
            if r >= rooms {
                return Err(MergeError::NoSuchRoom {
                    room: c.room,
                    rooms,
                });
            }
            let ok = self
                .world
                .cells(r)
                .get(usize::from(c.cell))
                .is_some_and(|cell| cell.explorable);
            if !ok {
                return Err(MergeError::NotExplorable {
                    room: c.room,
                    cell: c.cell,
                });
            }
        }
        let mut newly = 0;
        for c in cells {
            if self
                .belief
                .mark_cell(usize::from(c.room), usize::from(c.cell))
            {
                newly += 1;
            }
        }
        if newly > 0 {
            for r in 0..rooms {
                if self.belief.area_fraction(r) >= self.config.search_threshold {
                    self.searched[r] = true;
                }
            }
        }
        Ok(newly)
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

    /// Drops the task in hand (a swarm vehicle outbid for its room); the vehicle hovers until the
    /// next macro action. The location stays the last room it arrived in.
    pub fn cancel_task(&mut self) {
        self.task = Task::Idle;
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
            let path = self.transit_to(pose_estimate, room)?;
            self.stalled_ticks = 0;
            self.task = Task::Transit {
                cells: TransitCells::new(&path, room),
            };
        }
        Ok(())
    }

    /// The transit path from `pose` to `room`, around the stalled vehicles.
    fn transit_to(&self, pose: &Pose2, room: usize) -> Result<Vec<Vec2>, TransitError> {
        if self.blockers.is_empty() {
            self.world.transit_path(pose.position(), room)
        } else {
            self.world.transit_path_avoiding(
                pose.position(),
                room,
                &self.blockers,
                BLOCKER_CLEARANCE_M,
            )
        }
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
        let newly_explored = match self.fresh.as_mut() {
            None => self.belief.mark_seen(&self.world, p),
            Some(fresh) => self
                .belief
                .mark_seen_with(&self.world, p, &mut |room, cell| {
                    if let (Ok(room), Ok(cell)) = (u16::try_from(room), u16::try_from(cell)) {
                        fresh.push(CellId { room, cell });
                    }
                }),
        };
        let mut completed = None;
        match &mut self.task {
            Task::Idle => {}
            Task::Search { room } => {
                let room = *room;
                if self.belief.area_fraction(room) >= self.config.search_threshold {
                    self.searched[room] = true;
                    self.task = Task::Idle;
                    completed = Some(Completed::Searched(room));
                } else if let Some(other) = self.world.map().room_at(p)
                    && other != room
                    && inside(&self.world, STRAYED_MARGIN_M, other, p)
                    && let Ok(path) = self.transit_to(pose, room)
                {
                    // The search wandered out through a door: fly back in first (the move's
                    // arrival asks the global planner again, which resumes the search).
                    self.stalled_ticks = 0;
                    self.task = Task::Transit {
                        cells: TransitCells::new(&path, room),
                    };
                }
            }
            Task::Transit { cells } => {
                let consumed = cells.consume_visible(&self.world, p);
                let target = cells.target_room();
                let arrived = cells.remaining() == 0;
                self.stalled_ticks = if consumed > 0 {
                    0
                } else {
                    self.stalled_ticks + 1
                };
                if arrived || inside(&self.world, self.config.arrive_margin_m, target, p) {
                    self.location = target;
                    self.task = Task::Idle;
                    completed = Some(Completed::Arrived(target));
                } else if self.stalled_ticks >= TRANSIT_STALL_TICKS
                    && let Ok(path) = self.transit_to(pose, target)
                {
                    // No transit cell consumed for a while (a wall between the vehicle and the
                    // nearest remaining cell, a stalled vehicle in the way): lay the path again
                    // from here.
                    self.stalled_ticks = 0;
                    self.task = Task::Transit {
                        cells: TransitCells::new(&path, target),
                    };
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

#[cfg(test)]
mod tests {
    use super::*;
    use scoutflow_map::parse_map;

    fn world() -> Arc<World> {
        let map = parse_map(
            "name: two\nrooms:\n  - {id: a, min: [0, 0], max: [4, 4]}\n  - {id: b, min: [4, 0], max: [8, 4]}\ndoors:\n  - {id: d, rooms: [a, b], center: [4, 2], width_m: 1.5}\nstarts:\n  - {position: [2, 2]}\n",
            "test",
        )
        .unwrap();
        Arc::new(World::new(map, scoutflow_world::WorldConfig::default()))
    }

    #[test]
    fn shared_cells_merge_in_any_order_and_bad_ones_merge_nothing() {
        let w = world();
        let mut a = MapManager::new(w.clone(), MapManagerConfig::default(), 0);
        a.share_explored();
        a.on_pose(&Pose2::new(2.0, 2.0, 0.0), &BodyVelocity::default(), &[]);
        a.on_pose(&Pose2::new(6.0, 2.0, 0.0), &BodyVelocity::default(), &[]);
        let cells = a.take_fresh();
        assert!(!cells.is_empty());
        assert!(a.take_fresh().is_empty(), "taken once");
        let mut b = MapManager::new(w.clone(), MapManagerConfig::default(), 0);
        let mut c = MapManager::new(w.clone(), MapManagerConfig::default(), 0);
        let mut rev = cells.clone();
        rev.reverse();
        assert_eq!(b.merge(&cells).unwrap(), cells.len());
        assert_eq!(c.merge(&rev).unwrap(), cells.len());
        assert_eq!(b.merge(&cells).unwrap(), 0, "merging twice adds nothing");
        for r in 0..2 {
            assert_eq!(b.belief().explored_count(r), a.belief().explored_count(r));
            assert_eq!(c.belief().explored_count(r), a.belief().explored_count(r));
        }
        // Merged cells are not shared again.
        b.share_explored();
        assert!(b.take_fresh().is_empty());
        // One bad cell: nothing of the list is merged.
        let mut d = MapManager::new(w, MapManagerConfig::default(), 0);
        let mut bad = cells.clone();
        bad.push(CellId { room: 9, cell: 0 });
        assert!(matches!(
            d.merge(&bad),
            Err(MergeError::NoSuchRoom { room: 9, .. })
        ));
        let mut bad = cells;
        bad.insert(0, CellId { room: 1, cell: 999 });
        assert!(matches!(
            d.merge(&bad),
            Err(MergeError::NotExplorable { .. })
        ));
        assert_eq!(
            d.belief().explored_count(0) + d.belief().explored_count(1),
            0
        );
    }
}
