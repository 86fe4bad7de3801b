//! The pieces of one mission that every runner shares.
//!
//! The in-process runner ([`crate::run_mission_with`]) and the node processes of the launched
//! graph (`scoutflow-launch`) run one mission from the same three pieces, so that one seed gives
//! one trace in both:
//!
//! - [`MissionSetup`]: the world, the transit distances, the start and the kinematic bound;
//! - [`MapSide`]: the map manager plus the protocol with the global planner (ask when a macro
//!   action completed, take the answer, give up a room that cannot be reached or finished);
//! - [`Recorder`]: the simulator side's bookkeeping: true coverage over time, the trace, the
//!   summary.
//!
//! Only the wiring differs: in process the global planner is a function call; in the graph it is
//! a round trip over Zenoh and the map manager's answer reaches the simulator over iceoryx2.

use std::io::Write;
use std::sync::Arc;

use scoutflow_map::Vec2;
use scoutflow_map_manager::{Completed, LocalObservation, MapManager, MapManagerConfig, Task};
use scoutflow_msg::{BodyVelocity, GlobalObservation, Pose2};
use scoutflow_simulator::Simulator;
use scoutflow_vehicle::{Limits, ModelKind, top_ground_speed_mps};
use scoutflow_world::{World, bounds};

use crate::mission::{Goal, MissionConfig, MissionSummary, Outcome, RoomSummary, RunnerError};
use crate::stuck::{GiveUps, RoomLeft, StuckReason};
use crate::trace::{TraceHeader, TraceRecord, TraceSample};

/// Everything derived from a [`MissionConfig`] before the first tick.
#[derive(Debug, Clone)]
pub struct MissionSetup {
    /// The world model.
    pub world: Arc<World>,
    /// Transit path lengths between rooms, metres ([`room_distances`]).
    pub dist_m: Vec<Vec<f64>>,
    /// Where the vehicle starts.
    pub start_pose: Pose2,
    /// The room it starts in.
    pub start_room: usize,
    /// Kinematic lower bound of the mission (SPEC.md), seconds.
    pub bound_s: f64,
}

impl MissionSetup {
    /// Builds the world, the distances and the bound of `cfg`.
    pub fn new(cfg: &MissionConfig) -> Result<Self, RunnerError> {
        let (start_pose, start_room) = start_of(cfg)?;
        let world = Arc::new(World::new(cfg.map.clone(), cfg.world));
        let dist_m = room_distances(&world);
        let v_max = top_ground_speed_mps(cfg.model, &cfg.limits);
        let bound_s = match cfg.goal {
            Goal::SearchAll => {
                bounds::mission_bound(&world, cfg.map_manager.search_threshold, v_max, 1).bound_s
            }
            Goal::TransitTo(room) => {
                bounds::transit_bound_s(&world, start_pose.position(), room, v_max)
            }
        };
        Ok(Self {
            world,
            dist_m,
            start_pose,
            start_room,
            bound_s,
        })
    }
}

/// Where the mission starts: the pose, and the room it lies in.
fn start_of(cfg: &MissionConfig) -> Result<(Pose2, usize), RunnerError> {
    let map = &cfg.map;
    let pose = match cfg.start_pose {
        Some(p) => p,
        None => {
            let s = *map
                .starts
                .get(cfg.start)
                .ok_or_else(|| RunnerError::NoSuchStart {
                    map: map.name.clone(),
                    count: map.starts.len(),
                    index: cfg.start,
                })?;
            Pose2::new(s.position[0], s.position[1], s.yaw_rad)
        }
    };
    let room = map
        .room_at(pose.position())
        .ok_or(RunnerError::StartOutside(pose.x_m, pose.y_m))?;
    Ok((pose, room))
}

/// A point of each room to measure transit distances from: the free cell centre nearest the
/// room's centre (free: clearance of body radius plus transit margin).
fn anchors(world: &World) -> Vec<Vec2> {
    let cfg = world.config();
    let need = cfg.transit_clearance_m();
    (0..world.map().rooms.len())
        .map(|r| {
            let c = world.map().rooms[r].center();
            let d = |p: Vec2| (p[0] - c[0]).hypot(p[1] - c[1]);
            world
                .cells(r)
                .iter()
                .filter(|cell| cell.explorable && world.clearance_m(cell.center) >= need)
                .map(|cell| cell.center)
                .min_by(|a, b| d(*a).total_cmp(&d(*b)))
                .unwrap_or(c)
        })
        .collect()
}

/// Transit path lengths between rooms, metres: `d[i][j]` is the length of the transit path the
/// map manager would lay from room i's anchor to room j (`INFINITY` where none exists).
pub fn room_distances(world: &World) -> Vec<Vec<f64>> {
    let a = anchors(world);
    let n = a.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| match (i == j, world.transit_route(a[i], j)) {
                    (true, _) => 0.0,
                    (false, Ok(route)) => route.length_m,
                    (false, Err(_)) => f64::INFINITY,
                })
                .collect()
        })
        .collect()
}

/// The kinematic lower bound of SPEC.md for `vehicles` vehicles of `model` searching every room
/// of `world` to `threshold` ([`bounds::mission_bound`] at the model's top ground speed).
pub fn mission_bound(
    world: &World,
    threshold: f64,
    model: ModelKind,
    limits: &Limits,
    vehicles: usize,
) -> bounds::MissionBound {
    bounds::mission_bound(
        world,
        threshold,
        top_ground_speed_mps(model, limits),
        vehicles,
    )
}

/// What the map side did about the global plan this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapAction {
    /// Started searching this room (the vehicle is in it).
    Search(usize),
    /// Started moving to this room.
    Move(usize),
    /// Mission complete: nothing left to do.
    Done,
    /// Nothing it can do is left, yet rooms are unsearched: each was given up, for the reason
    /// [`MapSide::left`] holds.
    Partial,
}

impl MapAction {
    /// The trace's name and room of this action.
    pub fn event(&self) -> (&'static str, Option<usize>) {
        match *self {
            MapAction::Search(r) => ("search", Some(r)),
            MapAction::Move(r) => ("move", Some(r)),
            MapAction::Done => ("done", None),
            MapAction::Partial => ("partial", None),
        }
    }

    /// Whether the mission ends with this action.
    pub fn ends(&self) -> bool {
        matches!(self, MapAction::Done | MapAction::Partial)
    }
}

/// One tick of the map side.
#[derive(Debug, Clone, PartialEq)]
pub struct MapTick {
    /// The local planner's input for this tick (made before the plan of this tick was taken).
    pub local: LocalObservation,
    /// The macro action that completed this tick.
    pub completed: Option<Completed>,
    /// What was done about the plan this tick.
    pub action: Option<MapAction>,
    /// The room of the task in hand after this tick (location when idle).
    pub room: usize,
    /// The task in hand: 0 idle, 1 search, 2 transit.
    pub mode: u8,
}

/// Why the map side stopped a mission.
#[derive(Debug, thiserror::Error)]
pub enum MapSideError<E: std::error::Error + 'static> {
    /// The global planner failed.
    #[error("global planner: {0}")]
    Planner(#[source] E),
    /// The global planner asked for a room the map does not have.
    #[error("map manager: {0}")]
    Transit(String),
}

/// The map manager with its side of the global-planner protocol, and the rooms it gave up
/// ([`GiveUps`]: module [`crate::stuck`]).
#[derive(Debug, Clone)]
pub struct MapSide {
    mm: MapManager,
    goal: Goal,
    need_action: bool,
    give_ups: GiveUps,
}

impl MapSide {
    /// The map side of a vehicle starting in `start_room`.
    pub fn new(world: Arc<World>, config: MapManagerConfig, start_room: usize, goal: Goal) -> Self {
        let rooms = world.map().rooms.len();
        Self {
            mm: MapManager::new(world, config, start_room),
            goal,
            need_action: true,
            give_ups: GiveUps::new(rooms),
        }
    }

    /// The map manager.
    pub fn map_manager(&self) -> &MapManager {
        &self.mm
    }

    /// Per room, why it was given up (`None`: it was not).
    pub fn left(&self) -> &[Option<StuckReason>] {
        self.give_ups.left()
    }

    /// One tick: marks the belief from the pose estimate, makes the local observation, and when a
    /// macro action is due asks `decide` (the global planner) for the next room. A room that
    /// cannot be reached or finished is given up at once ([`MapSide::left`]) and the planner is
    /// asked again, shown that room as done; when nothing is left that it can do, the action is
    /// [`MapAction::Partial`].
    pub fn on_pose<E: std::error::Error + 'static>(
        &mut self,
        est: &Pose2,
        vel: &BodyVelocity,
        decide: &mut dyn FnMut(&GlobalObservation) -> Result<Option<usize>, E>,
    ) -> Result<MapTick, MapSideError<E>> {
        let out = self.mm.on_pose(est, vel, &[]);
        let mut action = None;
        match out.completed {
            Some(Completed::Searched(_)) => self.need_action = true,
            Some(Completed::Arrived(r)) => {
                self.need_action = true;
                if self.goal == Goal::TransitTo(r) {
                    action = Some(MapAction::Done);
                    self.need_action = false;
                }
            }
            None => {}
        }
        if action.is_none()
            && let Some((room, reason)) = self.give_ups.watch(&self.mm, &out)
        {
            self.give_ups.stalled(room, reason);
            self.mm.cancel_task();
            self.need_action = true;
        }
        if self.need_action && action.is_none() {
            action = self.next_action(est, decide)?;
        }
        let (room, mode) = match self.mm.task() {
            Task::Idle => (self.mm.global_observation().location, 0),
            Task::Search { room } => (*room, 1),
            Task::Transit { cells } => (cells.target_room(), 2),
        };
        Ok(MapTick {
            local: out.local,
            completed: out.completed,
            action,
            room,
            mode,
        })
    }

    /// Asks for the next room until one can be taken, none is left (done or partial), or a
    /// transit must wait for the next tick.
    fn next_action<E: std::error::Error + 'static>(
        &mut self,
        est: &Pose2,
        decide: &mut dyn FnMut(&GlobalObservation) -> Result<Option<usize>, E>,
    ) -> Result<Option<MapAction>, MapSideError<E>> {
        let truth = self.mm.global_observation();
        if self.goal == Goal::SearchAll {
            let world = self.mm.world().clone();
            self.give_ups
                .check_reach(&world, est.position(), truth.location, &truth.searched);
        }
        // Each pass either takes an action, waits, or gives one more room up.
        for _ in 0..=truth.searched.len() {
            let obs = self.mm.global_observation();
            let unsearched: Vec<bool> = obs.searched.iter().map(|s| !s).collect();
            self.give_ups.retry_when_nothing_else(&unsearched);
            let decision = match self.goal {
                Goal::SearchAll => {
                    let mut shown = obs.clone();
                    self.give_ups.mask(&mut shown);
                    if shown.searched.iter().all(|&s| s) {
                        None
                    } else {
                        decide(&shown).map_err(MapSideError::Planner)?
                    }
                }
                Goal::TransitTo(r) if self.give_ups.is_left(r) => None,
                Goal::TransitTo(r) => Some(r),
            };
            let Some(r) = decision else {
                self.need_action = false;
                if self.goal == Goal::SearchAll && obs.searched.iter().all(|&s| s) {
                    return Ok(Some(MapAction::Done));
                }
                // Rooms still open that the planner did not choose: given up too (a room given up
                // before keeps its first reason).
                for r in (0..obs.searched.len()).filter(|&r| !obs.searched[r]) {
                    self.give_ups.give_up(r, StuckReason::PlannerGaveUp);
                }
                return Ok(Some(MapAction::Partial));
            };
            match self.mm.on_global_action(r, est) {
                Ok(()) => {
                    self.need_action = false;
                    self.give_ups.on_action_taken();
                    return Ok(Some(if r == self.mm.global_observation().location {
                        MapAction::Search(r)
                    } else {
                        MapAction::Move(r)
                    }));
                }
                Err(e) => {
                    match self
                        .give_ups
                        .on_transit_error(&self.mm, est.position(), r, &e)
                        .map_err(MapSideError::Transit)?
                    {
                        Some(reason) => {
                            self.give_ups.give_up(r, reason);
                        }
                        None => return Ok(None),
                    }
                }
            }
        }
        Ok(None)
    }
}

fn pose_array(p: &Pose2) -> [f64; 3] {
    [p.x_m, p.y_m, p.yaw_rad]
}

/// The simulator side's bookkeeping of one mission: true coverage over time, the trace and the
/// summary. Call [`Recorder::begin_tick`] before each tick, [`Recorder::map_events`] with the map
/// side's answer, [`Recorder::sample`] before the simulator steps, [`Recorder::after_step`] after.
pub struct Recorder<'a> {
    out: Option<&'a mut dyn Write>,
    summary: MissionSummary,
    explorable: Vec<usize>,
    total_explorable: f64,
    ticks_per_s: u64,
    max_ticks: u64,
    tick: u64,
    /// Search threshold (true area fraction a declared room must have).
    threshold: f64,
    /// True area fraction per room at the start of this tick.
    truth_now: Vec<f64>,
    goal: Goal,
}

impl std::fmt::Debug for Recorder<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("tick", &self.tick)
            .field("tracing", &self.out.is_some())
            .finish_non_exhaustive()
    }
}

impl<'a> Recorder<'a> {
    /// Starts the record of a mission and writes the trace header.
    pub fn new(
        cfg: &MissionConfig,
        setup: &MissionSetup,
        planner_name: &str,
        trace: Option<&'a mut dyn Write>,
    ) -> Result<Self, RunnerError> {
        let map = &cfg.map;
        let noisy = cfg.noise.sigma_xy_m > 0.0 || cfg.noise.sigma_yaw_rad > 0.0;
        let global_name = match (cfg.goal, &cfg.global_planner_name) {
            (Goal::SearchAll, Some(name)) => name.clone(),
            (Goal::SearchAll, None) => format!("{:?}", cfg.global_planner).to_lowercase(),
            (Goal::TransitTo(_), _) => "none".to_string(),
        };
        let n_rooms = map.rooms.len();
        let explorable: Vec<usize> = (0..n_rooms)
            .map(|r| setup.world.explorable_count(r))
            .collect();
        let total_explorable = explorable.iter().sum::<usize>().max(1) as f64;
        let summary = MissionSummary {
            map: map.name.clone(),
            model: cfg.model.to_string(),
            noisy,
            seed: cfg.seed,
            planner: planner_name.to_string(),
            global_planner: global_name.clone(),
            stack: format!("{planner_name} global={global_name}"),
            inference_errors: 0,
            completed: false,
            outcome: Outcome::Running,
            sim_time_s: 0.0,
            wall_time_s: 0.0,
            realtime_factor: 0.0,
            collisions: 0,
            bound_s: setup.bound_s,
            rooms: (0..n_rooms)
                .map(|r| RoomSummary {
                    id: map.rooms[r].id.clone(),
                    index: r,
                    kind: map.rooms[r].kind.as_str().to_string(),
                    area_pct: 0.0,
                    belief_area_pct: 0.0,
                    searched_at_s: None,
                    true_area_at_declared_pct: None,
                    searched: false,
                    time_to_90_s: None,
                })
                .collect(),
            left: Vec::new(),
            area_timeline: Vec::new(),
            path: Vec::new(),
        };
        let mut rec = Self {
            out: trace,
            summary,
            explorable,
            total_explorable,
            ticks_per_s: (1.0 / cfg.dt_s).round().max(1.0) as u64,
            max_ticks: (cfg.time_limit_s / cfg.dt_s).round() as u64,
            tick: 0,
            threshold: cfg.map_manager.search_threshold,
            truth_now: vec![0.0; n_rooms],
            goal: cfg.goal,
        };
        rec.write(&TraceRecord::Header(TraceHeader {
            version: 1,
            map: map.name.clone(),
            model: cfg.model.to_string(),
            noisy,
            seed: cfg.seed,
            planner: planner_name.to_string(),
            global_planner: global_name,
            dt_s: cfg.dt_s,
            view_radius_m: cfg.world.view_radius_m,
            body_radius_m: cfg.world.body_radius_m,
            search_threshold: cfg.map_manager.search_threshold,
        }))?;
        Ok(rec)
    }

    fn write(&mut self, rec: &TraceRecord) -> std::io::Result<()> {
        if let Some(w) = self.out.as_mut() {
            serde_json::to_writer(&mut **w, rec)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// Writes one event record.
    pub fn event(&mut self, t: f64, what: &str, room: Option<usize>) -> std::io::Result<()> {
        self.write(&TraceRecord::Event {
            t,
            what: what.to_string(),
            room,
            reason: None,
        })
    }

    /// Records the rooms given up so far (`left[r]`: why room r was, if it was): a `stuck`
    /// event with its reason for each room not recorded before, and the summary's `left`.
    pub fn rooms_left(&mut self, t: f64, left: &[Option<StuckReason>]) -> std::io::Result<()> {
        for (r, reason) in left.iter().enumerate() {
            let Some(reason) = reason else { continue };
            if self.summary.left.iter().any(|l| l.index == r) {
                continue;
            }
            let Some(room) = self.summary.rooms.get(r) else {
                continue;
            };
            let l = RoomLeft::new(&room.id, r, t, *reason);
            self.write(&TraceRecord::Event {
                t,
                what: "stuck".to_string(),
                room: Some(r),
                reason: Some(l.why.clone()),
            })?;
            self.summary.left.push(l);
        }
        Ok(())
    }

    /// Ticks recorded so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Bookkeeping at the start of a tick (true coverage, path); `false` when the time limit
    /// is reached and the mission must stop.
    pub fn begin_tick(&mut self, sim: &Simulator) -> bool {
        let t = sim.time_s();
        let truth = sim.truth();
        for (r, room) in self.summary.rooms.iter_mut().enumerate() {
            let f = truth.area_fraction(r);
            if room.time_to_90_s.is_none() && f >= 0.9 {
                room.time_to_90_s = Some(t);
            }
            if let Some(now) = self.truth_now.get_mut(r) {
                *now = f;
            }
        }
        if self.tick.is_multiple_of(self.ticks_per_s) {
            let explored: usize = (0..self.explorable.len())
                .map(|r| truth.explored_count(r))
                .sum();
            self.summary
                .area_timeline
                .push([t, 100.0 * explored as f64 / self.total_explorable]);
        }
        if let Some(v) = sim.vehicles().first() {
            self.summary.path.push(v.state().pose.position());
        }
        self.tick < self.max_ticks
    }

    /// Records what the map side reported at time `t`: the completed macro action, then what was
    /// done about the plan, and the rooms given up so far (`left`, as [`MapSide::left`]).
    /// Returns `true` when the mission ends here.
    pub fn map_events(
        &mut self,
        t: f64,
        completed: Option<Completed>,
        action: Option<MapAction>,
        left: &[Option<StuckReason>],
    ) -> std::io::Result<bool> {
        match completed {
            Some(Completed::Searched(r)) => {
                let truth = self.truth_now.get(r).copied().unwrap_or(0.0);
                if let Some(room) = self.summary.rooms.get_mut(r) {
                    room.searched_at_s = Some(t);
                    room.true_area_at_declared_pct = Some(100.0 * truth);
                    room.searched = truth >= self.threshold;
                }
                self.event(t, "searched", Some(r))?;
            }
            Some(Completed::Arrived(r)) => self.event(t, "arrived", Some(r))?,
            None => {}
        }
        self.rooms_left(t, left)?;
        if let Some(a) = action {
            let (what, room) = a.event();
            self.event(t, what, room)?;
            if a.ends() {
                self.summary.outcome = match (a, self.goal) {
                    (MapAction::Done, Goal::TransitTo(_)) => Outcome::Completed,
                    (MapAction::Done, Goal::SearchAll) => {
                        if self.summary.rooms.iter().all(|r| r.searched) {
                            Outcome::Completed
                        } else {
                            Outcome::DeclaredShort
                        }
                    }
                    _ => Outcome::Partial,
                };
                self.summary.completed = self.summary.outcome == Outcome::Completed;
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Writes the tick's sample: true state of vehicle 0, its pose estimate, the commanded
    /// setpoint, and the map side's room and mode.
    pub fn sample(
        &mut self,
        sim: &Simulator,
        est: &Pose2,
        setpoint: &BodyVelocity,
        room: usize,
        mode: u8,
    ) -> std::io::Result<()> {
        let Some(v) = sim.vehicles().first() else {
            return Ok(());
        };
        let truth = v.state();
        let rec = TraceRecord::Sample(TraceSample {
            t: sim.time_s(),
            pose: pose_array(&truth.pose),
            est: pose_array(est),
            vel: truth.vel.to_array(),
            sp: setpoint.to_array(),
            room,
            mode,
        });
        self.write(&rec)
    }

    /// Records the simulator's step; `true` when a collision ends the mission.
    pub fn after_step(&mut self, sim: &Simulator, collided: &[usize]) -> std::io::Result<bool> {
        self.tick += 1;
        if collided.is_empty() {
            return Ok(false);
        }
        self.summary.collisions += collided.len() as u32;
        self.summary.outcome = Outcome::Collided;
        self.summary.completed = false;
        let Some(v) = sim.vehicles().first() else {
            return Ok(true);
        };
        let at = v.state().pose.position();
        let room = sim.world().map().room_at(at);
        self.event(sim.time_s(), "collision", room)?;
        self.summary.path.push(at);
        Ok(true)
    }

    /// Names the whole stack as flown (`LocalPlanner::stack_name`; the global planner is added
    /// here) and the local planner's inference errors, for the summary. A mission with any
    /// inference error counts as failed.
    pub fn set_stack(&mut self, local_stack: &str, inference_errors: u64) {
        self.summary.stack = format!("{local_stack} global={}", self.summary.global_planner);
        self.summary.inference_errors = inference_errors;
    }

    /// Ends the record: per-room true and believed area (`belief_explored[r]`: cells the map
    /// manager believes explored in room r), the summary record of the trace, and the summary.
    pub fn finish(
        mut self,
        sim: &Simulator,
        belief_explored: &[usize],
    ) -> Result<MissionSummary, RunnerError> {
        self.summary.sim_time_s = sim.time_s();
        if self.summary.outcome == Outcome::Running && self.tick >= self.max_ticks {
            self.summary.outcome = Outcome::TimeLimit;
        }
        if self.summary.inference_errors > 0 {
            self.summary.outcome = Outcome::InferenceErrors;
            self.summary.completed = false;
        }
        for (r, room) in self.summary.rooms.iter_mut().enumerate() {
            room.area_pct = 100.0 * sim.truth().area_fraction(r);
            let explorable = self.explorable.get(r).copied().unwrap_or(0);
            let believed = belief_explored.get(r).copied().unwrap_or(0);
            room.belief_area_pct = 100.0
                * if explorable == 0 {
                    1.0
                } else {
                    believed as f64 / explorable as f64
                };
        }
        // The trace holds no wall-clock figure, so that it is the same on every run.
        let mut value = serde_json::to_value(&self.summary).map_err(std::io::Error::other)?;
        if let Some(obj) = value.as_object_mut() {
            obj.remove("wall_time_s");
            obj.remove("realtime_factor");
        }
        self.write(&TraceRecord::Summary(value))?;
        if let Some(w) = self.out.as_mut() {
            w.flush()?;
        }
        Ok(self.summary)
    }
}
