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
    Exploration, Region, TransitCells, TransitError, World, search_observation_in,
    transit_observation,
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
    /// How the belief marks what the vehicle has seen when the pose estimate is noisy.
    #[serde(default)]
    pub belief: BeliefConfig,
}

impl Default for MapManagerConfig {
    fn default() -> Self {
        Self {
            search_threshold: 0.5,
            arrive_margin_m: 0.6,
            belief: BeliefConfig::default(),
        }
    }
}

impl MapManagerConfig {
    /// This configuration for a pose estimate whose position error has standard deviation
    /// `sigma_xy_m` per axis and whose heading error has `sigma_yaw_rad` (SPEC.md pose noise).
    pub fn for_pose_noise(mut self, sigma_xy_m: f64, sigma_yaw_rad: f64) -> Self {
        self.belief.pose_sigma_m = sigma_xy_m.max(0.0);
        self.belief.yaw_sigma_rad = sigma_yaw_rad.max(0.0);
        self
    }
}

/// How the belief stays conservative under pose noise (SPEC.md: "what it believes explored it
/// has truly seen").
///
/// With an exact estimate (`pose_sigma_m == 0`) a cell is marked when its centre lies within the
/// view radius of the estimate, as the truth is. With a noisy one the map manager marks from a
/// smoothed position and a shrunken radius:
///
/// - **Smoothed position**: the mean of the last `window` position fixes, each carried forward
///   to now by dead reckoning with the measured body velocity (turned by the heading estimate).
///   Fresh, independent fix errors of standard deviation sigma average down to sigma / sqrt(n)
///   over n fixes; the dead reckoning adds the heading error turning each carried step
///   (independent per tick: a fix carried over steps d_j is off by `yaw_sigma_rad` times
///   sqrt(sum d_j^2), and the mean of the fixes by at most the mean of those).
/// - **Shrunken radius**: the view radius less `z` standard deviations of that error (n and the
///   carried distance as they are on this tick: fewer fixes, a wider margin).
///
/// The smoothed position's radial error exceeds `z` standard deviations with probability
/// exp(-z^2 / 2) (a 2-D Gaussian's Rayleigh tail): 0.2 % at the default z = 3.5. Measured
/// effect: docs/eval/case3.md (true area at each declaration) and docs/measurements.md.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BeliefConfig {
    /// Standard deviation of the pose estimate's position error, per axis, metres (0: the
    /// estimate is exact and the belief marks exactly what the truth marks).
    pub pose_sigma_m: f64,
    /// Standard deviation of the heading estimate's error, radians.
    pub yaw_sigma_rad: f64,
    /// Position fixes averaged (at 20 Hz, 32 fixes are 1.6 s).
    pub window: u32,
    /// Standard deviations of the smoothed position's error kept as margin.
    pub z: f64,
    /// Clock tick of the map manager, seconds (the dead reckoning's step).
    pub dt_s: f64,
    /// Marks as the truth does, from the raw estimate and the full view radius, whatever the
    /// noise: the old, optimistic rule, under which the belief runs ahead of the truth (kept
    /// to measure what the conservative rule costs; `scoutflow run --optimistic-belief`).
    #[serde(default)]
    pub optimistic: bool,
}

impl Default for BeliefConfig {
    fn default() -> Self {
        Self {
            pose_sigma_m: 0.0,
            yaw_sigma_rad: 0.0,
            window: 32,
            z: 3.5,
            dt_s: 0.05,
            optimistic: false,
        }
    }
}

/// The smoothed position the belief marks from, and the margin it keeps ([`BeliefConfig`]).
#[derive(Debug, Clone, Default)]
struct BeliefPose {
    /// Each kept fix less the dead-reckoned displacement up to its tick (world frame).
    fixes: std::collections::VecDeque<[f64; 2]>,
    /// Dead-reckoned displacement since the first tick, world frame, metres.
    carried: [f64; 2],
    /// Length of each dead-reckoned step between consecutive kept fixes, metres (one fewer
    /// than the fixes).
    steps: std::collections::VecDeque<f64>,
    /// Last tick's measured velocity, world frame (by its heading estimate).
    last_vel_world: Option<[f64; 2]>,
}

impl BeliefPose {
    /// Takes this tick's fix and measured velocity; returns where to mark from and the radius.
    fn update(
        &mut self,
        cfg: &BeliefConfig,
        view_radius_m: f64,
        pose: &Pose2,
        vel: &BodyVelocity,
    ) -> (Vec2, f64) {
        let p = pose.position();
        if cfg.pose_sigma_m <= 0.0 || cfg.optimistic {
            return (p, view_radius_m);
        }
        if !(p[0].is_finite() && p[1].is_finite()) {
            // A broken fix: mark nothing this tick and keep the window as it is.
            return (p, -1.0);
        }
        let v_w = pose.rotate_to_world([vel.vx_mps, vel.vy_mps]);
        let v_w = if v_w[0].is_finite() && v_w[1].is_finite() {
            v_w
        } else {
            [0.0, 0.0]
        };
        let mut step_m = 0.0;
        if let Some(prev) = self.last_vel_world {
            let d = [
                0.5 * (prev[0] + v_w[0]) * cfg.dt_s,
                0.5 * (prev[1] + v_w[1]) * cfg.dt_s,
            ];
            self.carried[0] += d[0];
            self.carried[1] += d[1];
            step_m = d[0].hypot(d[1]);
        }
        self.last_vel_world = Some(v_w);
        self.fixes
            .push_back([p[0] - self.carried[0], p[1] - self.carried[1]]);
        // The step that carried the previous fixes to this one (none for the first fix).
        if self.fixes.len() > 1 {
            self.steps.push_back(step_m);
        }
        let window = cfg.window.max(1) as usize;
        while self.fixes.len() > window {
            self.fixes.pop_front();
            self.steps.pop_front();
        }
        let n = self.fixes.len() as f64;
        let (mut sx, mut sy) = (0.0, 0.0);
        for f in &self.fixes {
            sx += f[0];
            sy += f[1];
        }
        // The heading error of each tick turns that tick's dead-reckoned step; the errors are
        // independent, so fix i carries sigma_yaw sqrt(sum of its steps squared), and the mean
        // of the fixes at most the mean of those (Minkowski).
        let mut tail2 = 0.0_f64;
        let mut carry_sum = 0.0;
        for step in self.steps.iter().rev() {
            carry_sum += tail2.sqrt();
            tail2 += step * step;
        }
        // The oldest fix, carried over every step.
        carry_sum += tail2.sqrt();
        let at = [self.carried[0] + sx / n, self.carried[1] + sy / n];
        let sigma_fix = cfg.pose_sigma_m / n.sqrt();
        let sigma_carry = cfg.yaw_sigma_rad * carry_sum / n;
        let margin = cfg.z * sigma_fix.hypot(sigma_carry);
        (at, view_radius_m - margin)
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
    /// The share of a room it searches with other vehicles: (room, region).
    region: Option<(usize, Region)>,
    /// Where the belief marks from under pose noise.
    belief_pose: BeliefPose,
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
            region: None,
            belief_pose: BeliefPose::default(),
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

    /// Searches only `region` of room `room` from now on (its share of a room that several
    /// vehicles search): the search observation's sectors see only the unexplored cells inside
    /// it. The room is still searched when its whole belief reaches the threshold. `None`: the
    /// whole room.
    pub fn set_region(&mut self, region: Option<(usize, Region)>) {
        self.region = region;
    }

    /// The share of a room it searches, if any ([`MapManager::set_region`]).
    pub fn region(&self) -> Option<(usize, Region)> {
        self.region
    }

    /// Where the stalled vehicles it keeps clear of are ([`MapManager::add_blocker`]).
    pub fn blockers(&self) -> &[Vec2] {
        &self.blockers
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
        let (completed, newly_explored) = self.advance(pose, vel);
        MapManagerOutput {
            local: self.local_observation(pose, vel, others),
            completed,
            newly_explored,
        }
    }

    /// The state half of [`on_pose`](Self::on_pose): the belief marked from the pose, the task
    /// moved on; the macro action completed this tick and the cells newly explored. A caller
    /// that needs no observation this tick (a learning env's first tick of its step) skips
    /// [`local_observation`](Self::local_observation), which only reads.
    pub fn advance(&mut self, pose: &Pose2, vel: &BodyVelocity) -> (Option<Completed>, usize) {
        let p = pose.position();
        let (mark_at, mark_radius_m) = self.belief_pose.update(
            &self.config.belief,
            self.world.config().view_radius_m,
            pose,
            vel,
        );
        let newly_explored = match self.fresh.as_mut() {
            None => {
                self.belief
                    .mark_seen_within(&self.world, mark_at, mark_radius_m, &mut |_, _| {})
            }
            Some(fresh) => self.belief.mark_seen_within(
                &self.world,
                mark_at,
                mark_radius_m,
                &mut |room, cell| {
                    if let (Ok(room), Ok(cell)) = (u16::try_from(room), u16::try_from(cell)) {
                        fresh.push(CellId { room, cell });
                    }
                },
            ),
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
        (completed, newly_explored)
    }

    /// The local planner's observation for the current task at `pose` (reads only).
    pub fn local_observation(
        &self,
        pose: &Pose2,
        vel: &BodyVelocity,
        others: &[Vec2],
    ) -> LocalObservation {
        match &self.task {
            Task::Idle => LocalObservation::Hover,
            Task::Search { room } => LocalObservation::Search {
                kind: self.world.map().rooms[*room].kind,
                obs: search_observation_in(
                    &self.world,
                    &self.belief,
                    *room,
                    self.region
                        .as_ref()
                        .filter(|(r, _)| r == room)
                        .map(|(_, g)| g),
                    pose,
                    vel,
                    others,
                ),
            },
            Task::Transit { cells } => LocalObservation::Transit {
                obs: transit_observation(&self.world, cells, pose, vel, others),
            },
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
