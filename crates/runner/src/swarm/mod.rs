//! A swarm mission, in process and in lockstep: N vehicles in one world, each with its own map
//! manager, global planner, local planner and low-level control, sharing explored cells and room
//! claims the way the launched swarm does over Zenoh.
//!
//! What each vehicle knows comes only from messages, as it would on a real network:
//! - its own sensors (the simulator's measurement, and the other vehicles it senses within the
//!   hazard-ray range, which a range sensor would see whether or not they still talk);
//! - other vehicles' map deltas ([`MapDelta`]), sent every `share_every_ticks` and received one
//!   tick later, merged as a grow-only set;
//! - other vehicles' room claims ([`RoomClaim`]) and pose broadcasts, received one tick later;
//! - liveliness: a vehicle whose processes die (or that collides) is dropped from every board
//!   `liveliness_timeout_s` later, and its rooms go to others.
//!
//! One seed, one result: every loop runs in vehicle order, nothing draws random numbers but the
//! simulator's pose noise.

use std::io::Write;
use std::sync::Arc;
use std::time::Instant;

use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::Vec2;
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_simulator::{Measurement, SimConfig, Simulator, VehicleStatus};
use scoutflow_world::{Exploration, World};
use serde::Serialize;

use crate::mission::{MissionConfig, RunnerError};
use crate::parts::{mission_bound, room_distances};
use crate::stuck::{RoomLeft, StuckReason, describe_left};

mod vehicle;

pub use vehicle::{ReceiveError, Sensed, SwarmMessage, SwarmVehicle, VehicleStep};

/// The most vehicles one swarm mission flies (vehicle sets are 64-bit masks).
pub const MAX_VEHICLES: usize = 64;

/// One vehicle lost mid-mission: all of its processes die at once (`kill -9`). Its autopilot
/// holds position for [`scoutflow_simulator::OFFBOARD_LOSS_S`] without commands, then lands it
/// ([`scoutflow_simulator::LANDING_S`]); until it is down the others' range sensors see it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Kill {
    /// Which vehicle.
    pub vehicle: usize,
    /// When, simulated seconds.
    pub at_s: f64,
}

/// Everything that defines one swarm mission.
#[derive(Debug, Clone)]
pub struct SwarmConfig {
    /// The mission of each vehicle (map, model, noise, seed, limits, planners, time limit).
    pub mission: MissionConfig,
    /// How many vehicles; vehicle i starts at start pose i of the map.
    pub vehicles: usize,
    /// A vehicle lost mid-mission, if any.
    pub kill: Option<Kill>,
    /// Ticks between two map deltas of one vehicle (10: 2 Hz).
    pub share_every_ticks: u64,
    /// How long after a vehicle dies the others drop its claims, seconds (Zenoh liveliness).
    pub liveliness_timeout_s: f64,
    /// Rounds of a patrol: when every room is searched, every vehicle forgets the map and the
    /// swarm searches again, until this many rounds are done or the time limit comes (1: one
    /// search; `u32::MAX`: patrol until the time limit).
    pub rounds: u32,
}

impl SwarmConfig {
    /// `vehicles` vehicles on the mission `mission`, deltas at 2 Hz, liveliness timeout 1 s.
    pub fn new(mission: MissionConfig, vehicles: usize) -> Self {
        Self {
            mission,
            vehicles,
            kill: None,
            share_every_ticks: 10,
            liveliness_timeout_s: 1.0,
            rounds: 1,
        }
    }
}

/// Why a swarm mission could not run.
#[derive(Debug, thiserror::Error)]
pub enum SwarmError {
    /// The map has fewer start poses than vehicles.
    #[error(
        "map {map:?} has {starts} start poses; a swarm of {vehicles} needs one per vehicle (add `starts:` to the map)"
    )]
    TooFewStarts {
        /// Map name.
        map: String,
        /// Start poses in the map.
        starts: usize,
        /// Vehicles asked for.
        vehicles: usize,
    },
    /// No vehicles, or more than [`MAX_VEHICLES`].
    #[error("a swarm flies 1 to {MAX_VEHICLES} vehicles, not {0}")]
    BadCount(usize),
    /// The killed vehicle does not exist.
    #[error("vehicle {0} cannot be killed: the swarm has vehicles 0 to {1}")]
    NoSuchVehicle(usize, usize),
    /// A mission part refused.
    #[error(transparent)]
    Runner(#[from] RunnerError),
    /// The vehicles of a launched fleet failed to answer (a node gone, a message refused).
    #[error("fleet: {0}")]
    Fleet(String),
    /// The trace could not be written.
    #[error("writing the swarm trace: {0}")]
    Trace(String),
}

/// One vehicle's part of a swarm mission.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleSummary {
    /// Vehicle id.
    pub id: usize,
    /// Rooms it finished searching (reached the threshold in its own belief), in order.
    pub searched: Vec<usize>,
    /// Cells it explored itself (true pose), all modes.
    pub cells_seen: usize,
    /// Where and when it collided (simulated seconds, true position), if it did.
    pub collided: Option<(f64, Vec2)>,
    /// Whether it was killed.
    pub killed: bool,
    /// When it stopped answering (a launched fleet's vehicle whose host or link went away),
    /// simulated seconds; from then on it is lost to the others like a killed one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub silent_at_s: Option<f64>,
    /// Simulated seconds it spent flying with each task in hand: [idle (hovering with nothing
    /// to do), search, transit] (lost or collided: not counted).
    pub task_s: [f64; 3],
    /// Map-delta bytes it sent (postcard frames, without the transport's headers).
    pub delta_bytes: usize,
    /// Map deltas it sent.
    pub deltas: usize,
    /// True positions, every fourth tick.
    #[serde(skip)]
    pub path: Vec<Vec2>,
}

/// The result of one swarm mission.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SwarmSummary {
    /// Map name.
    pub map: String,
    /// Vehicles.
    pub vehicles: usize,
    /// Whether pose noise was on.
    pub noisy: bool,
    /// Seed.
    pub seed: u64,
    /// The vehicle lost mid-mission, if any.
    pub kill: Option<Kill>,
    /// Whether the mission met its goal by the truth: every room declared searched (by any
    /// vehicle's belief, in every round asked for) with its true area at or above the
    /// threshold at that declaration.
    pub completed: bool,
    /// Whether the vehicles declared every room searched (their belief), true or not.
    pub declared_complete: bool,
    /// Rounds in which every room was searched (a patrol's; 1 for a completed search). The
    /// per-round figures (times, duplicates, paths) are of the last round.
    pub rounds_completed: u32,
    /// Simulated time at the end, seconds.
    pub sim_time_s: f64,
    /// Wall-clock time, seconds.
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// Collisions with walls or obstacles.
    pub collisions_static: u32,
    /// Vehicles that touched another vehicle.
    pub collisions_vehicle: u32,
    /// Cells explored twice: explorable cells that two or more vehicles covered while searching
    /// (true poses), percent of all explorable cells.
    pub duplicate_pct: f64,
    /// Cells that two or more vehicles saw in any mode (transit and hover included), percent.
    pub seen_twice_pct: f64,
    /// True area of the whole map, percent of explorable cells.
    pub area_pct: f64,
    /// True area of each room at the end (every vehicle's true trajectory), percent.
    pub room_true_pct: Vec<f64>,
    /// When each room was first declared searched (by any vehicle), simulated seconds.
    pub room_searched_at_s: Vec<Option<f64>>,
    /// Each room's true area (all vehicles' true trajectories) at that declaration, percent.
    pub room_true_at_declared_pct: Vec<Option<f64>>,
    /// Kinematic lower bound of one vehicle on this map (SPEC.md), seconds.
    pub single_bound_s: f64,
    /// Kinematic lower bound of this many vehicles on this map (SPEC.md), seconds.
    pub bound_s: f64,
    /// Map-delta bytes per live vehicle per simulated second (postcard frames).
    pub delta_bytes_per_vehicle_s: f64,
    /// Of the cells the killed vehicle shared before it died, how many it shared and how many of
    /// them every surviving vehicle's map holds at the end (`None` with no kill).
    pub killed_cells_kept: Option<(usize, usize)>,
    /// The rooms left unsearched when the swarm could do nothing more, when and why (module
    /// [`crate::stuck`]): the mission was partial. Empty when it completed or ran out of time.
    pub left: Vec<RoomLeft>,
    /// Per-vehicle results.
    pub per_vehicle: Vec<VehicleSummary>,
}

impl SwarmSummary {
    /// One line for a person: map, vehicles, pose, completed or not, time, duplicates,
    /// collisions, what each vehicle searched.
    pub fn line(&self) -> String {
        let who: Vec<String> = self
            .per_vehicle
            .iter()
            .map(|v| {
                let rooms: Vec<String> = v.searched.iter().map(|r| r.to_string()).collect();
                let fate = if v.killed {
                    " killed"
                } else if v.silent_at_s.is_some() {
                    " SILENT"
                } else if v.collided.is_some() {
                    " COLLIDED"
                } else {
                    ""
                };
                format!("uav{}: [{}]{fate}", v.id, rooms.join(" "))
            })
            .collect();
        format!(
            "{} x{} {}: {} in {:.1} s sim ({:.3} s wall, {:.0}x real time; bound {:.1} s, one vehicle's {:.1} s), explored twice {:.1} %, {} collisions ({} vehicle-vehicle), map deltas {:.0} B/s per vehicle; rooms searched {}",
            self.map,
            self.vehicles,
            if self.noisy { "noisy" } else { "clean" },
            if self.completed {
                "completed".to_string()
            } else if !self.left.is_empty() {
                format!("PARTIAL, left {},", describe_left(&self.left))
            } else {
                "NOT completed".to_string()
            },
            self.sim_time_s,
            self.wall_time_s,
            self.realtime_factor,
            self.bound_s,
            self.single_bound_s,
            self.duplicate_pct,
            self.collisions_static + self.collisions_vehicle,
            self.collisions_vehicle,
            self.delta_bytes_per_vehicle_s,
            who.join(", ")
        )
    }
}

/// Simulated seconds in which no flying vehicle has anything it can do (each withdrew from every
/// room) before a swarm mission ends as partial: long enough for a lost vehicle's claims to drop
/// (the liveliness timeout, 1 s) and the others to ask again (every 0.5 s).
pub const NOTHING_TO_DO_S: f64 = 3.0;
const NOTHING_TO_DO_TICKS: u64 = 60;

/// Runs one swarm mission with `make_lp()` as every vehicle's local planner.
pub fn run_swarm(
    cfg: &SwarmConfig,
    make_lp: &dyn Fn() -> LocalPlanner,
) -> Result<SwarmSummary, SwarmError> {
    run_swarm_observed(cfg, make_lp, &mut |_| {})
}

/// [`run_swarm`], calling `every_second` with the simulated time once per simulated second (a
/// soak test reads the process's memory there).
pub fn run_swarm_observed(
    cfg: &SwarmConfig,
    make_lp: &dyn Fn() -> LocalPlanner,
    every_second: &mut dyn FnMut(f64),
) -> Result<SwarmSummary, SwarmError> {
    run_swarm_traced(cfg, make_lp, None, every_second)
}

/// [`run_swarm_observed`], writing the mission's trace ([`run_fleet`]) to `trace` when given.
pub fn run_swarm_traced(
    cfg: &SwarmConfig,
    make_lp: &dyn Fn() -> LocalPlanner,
    trace: Option<&mut dyn Write>,
    every_second: &mut dyn FnMut(f64),
) -> Result<SwarmSummary, SwarmError> {
    let setup = SwarmSetup::new(cfg)?;
    let mut fleet = LocalFleet::new(&setup, cfg, make_lp)?;
    let mut summary = run_fleet(cfg, &setup, &mut fleet, trace, every_second)?;
    summary.killed_cells_kept = cfg.kill.map(|k| fleet.killed_cells_kept(k.vehicle));
    Ok(summary)
}

/// What a swarm mission's vehicles and its world share before the first tick: the world, each
/// vehicle's start pose and room, the room distances. The in-process runner and the launched
/// fleet's nodes build it alike, so that every vehicle starts the same in both.
#[derive(Debug, Clone)]
pub struct SwarmSetup {
    /// The world (map and world model).
    pub world: Arc<World>,
    /// Each vehicle's start pose (start pose i of the map).
    pub starts: Vec<Pose2>,
    /// The room each vehicle starts in.
    pub start_rooms: Vec<usize>,
    /// Distances between rooms, metres ([`room_distances`]).
    pub dist_m: Vec<Vec<f64>>,
}

impl SwarmSetup {
    /// The setup of `cfg`, or why it cannot fly (vehicle count, start poses, kill).
    pub fn new(cfg: &SwarmConfig) -> Result<Self, SwarmError> {
        let n = cfg.vehicles;
        let m = &cfg.mission;
        if n == 0 || n > MAX_VEHICLES {
            return Err(SwarmError::BadCount(n));
        }
        if m.map.starts.len() < n {
            return Err(SwarmError::TooFewStarts {
                map: m.map.name.clone(),
                starts: m.map.starts.len(),
                vehicles: n,
            });
        }
        if let Some(k) = cfg.kill
            && k.vehicle >= n
        {
            return Err(SwarmError::NoSuchVehicle(k.vehicle, n - 1));
        }
        let world = Arc::new(World::new(m.map.clone(), m.world));
        let dist_m = room_distances(&world);
        let mut starts = Vec::with_capacity(n);
        let mut start_rooms = Vec::with_capacity(n);
        for s in m.map.starts.iter().take(n) {
            let pose = Pose2::new(s.position[0], s.position[1], s.yaw_rad);
            let room = m
                .map
                .room_at(pose.position())
                .ok_or(RunnerError::StartOutside(pose.x_m, pose.y_m))?;
            starts.push(pose);
            start_rooms.push(room);
        }
        Ok(Self {
            world,
            starts,
            start_rooms,
            dist_m,
        })
    }

    /// Vehicle `i`'s on-board operators, `lp` its local planner.
    pub fn vehicle(
        &self,
        cfg: &SwarmConfig,
        i: usize,
        lp: LocalPlanner,
    ) -> Result<SwarmVehicle, SwarmError> {
        let start_xy: Vec<Vec2> = self.starts.iter().map(|p| p.position()).collect();
        let room = *self.start_rooms.get(i).ok_or(SwarmError::NoSuchVehicle(
            i,
            self.starts.len().saturating_sub(1),
        ))?;
        Ok(SwarmVehicle::new(
            u16::try_from(i).unwrap_or(u16::MAX),
            self.world.clone(),
            &cfg.mission,
            room,
            &start_xy,
            self.dist_m.clone(),
            lp,
            cfg.share_every_ticks,
        )?)
    }
}

/// What the swarm's world hands one vehicle at one tick: the fleet protocol between the world
/// ([`run_fleet`]) and the vehicles ([`Fleet`]). A vehicle applies it in this order: it takes the
/// messages the others sent the tick before, drops the lost vehicles, then flies the tick (or
/// hovers, with nothing measured).
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleTick {
    /// The vehicle.
    pub vehicle: u16,
    /// The mission tick.
    pub tick: u64,
    /// Bit j: vehicle j flew the tick before, and its messages of that tick are delivered now,
    /// in vehicle order (never the vehicle's own bit).
    pub deliver_from: u64,
    /// Vehicles lost (their liveliness timed out), in vehicle order, with where each one's body
    /// stays in the flight plane (this vehicle's frame) when it does.
    pub lose: Vec<(u16, Option<Vec2>)>,
    /// The tick's flight: the measurement and the vehicles its range sensor sees; `None` when
    /// the vehicle is down (collided): it answers and hovers.
    pub fly: Option<Flight>,
}

/// One vehicle's sensors at one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// Its measurement (pose estimate, velocity).
    pub meas: Measurement,
    /// The other vehicles its range sensor sees.
    pub sensed: Vec<Sensed>,
}

/// What one vehicle answers a [`VehicleTick`] with: its command and what the world records of
/// it (the launched fleet's simulator knows the vehicles only from these).
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleReport {
    /// Whether it flew the tick (a [`VehicleTick::fly`] was given).
    pub flew: bool,
    /// Its command (zero when it did not fly).
    pub command: BodyVelocity,
    /// The room it finished searching this tick, if any.
    pub searched_now: Option<usize>,
    /// Per room, whether its belief counts the room searched (by it or the swarm).
    pub searched: Vec<bool>,
    /// Its task's mode: 0 idle, 1 search, 2 transit.
    pub mode: u8,
    /// It has nothing it can do ([`SwarmVehicle::has_nothing_to_do`]).
    pub nothing_to_do: bool,
    /// Per room, why it gave the room up ([`SwarmVehicle::left`]).
    pub left: Vec<Option<StuckReason>>,
    /// Bytes of the map delta it sent this tick (postcard), 0 with none.
    pub delta_bytes: usize,
    /// Map deltas it sent this tick.
    pub deltas: usize,
}

impl VehicleReport {
    /// The report of `v` after a tick (`step`: what it flew, if it flew).
    pub fn of(
        v: &SwarmVehicle,
        step: Option<&VehicleStep>,
        delta_bytes: usize,
        deltas: usize,
    ) -> Self {
        let mm = v.map_manager();
        Self {
            flew: step.is_some(),
            command: step.map_or(BodyVelocity::default(), |s| s.command),
            searched_now: step.and_then(|s| s.searched),
            searched: mm.global_observation().searched.to_vec(),
            mode: mm.task().mode(),
            nothing_to_do: v.has_nothing_to_do(),
            left: v.left().to_vec(),
            delta_bytes,
            deltas,
        }
    }
}

/// The vehicles of a swarm mission, as the world sees them: in process ([`LocalFleet`]) or
/// nodes of a launched graph.
pub trait Fleet {
    /// One tick: each entry of `ticks` to its vehicle (in vehicle order, the vehicles alive);
    /// their reports, in the same order: `None` for a vehicle that stopped answering (gone for
    /// good: the world treats it as lost from this tick).
    fn tick(&mut self, ticks: &[VehicleTick]) -> Result<Vec<Option<VehicleReport>>, SwarmError>;
    /// A new round of a patrol: each vehicle alive forgets its map; the messages of the last
    /// round are not delivered.
    fn new_round(&mut self, alive: &[bool]) -> Result<(), SwarmError>;
}

/// The in-process fleet: every vehicle's [`SwarmVehicle`] in this thread, their messages
/// delivered the tick after they were sent.
pub struct LocalFleet {
    stacks: Vec<SwarmVehicle>,
    /// Each vehicle's messages of the last tick.
    sent: Vec<Vec<SwarmMessage>>,
    outbox: Vec<SwarmMessage>,
    /// The cells the killed vehicle shared (it is `killed`).
    killed: Option<usize>,
    killed_shared: Vec<scoutflow_msg::CellId>,
}

impl LocalFleet {
    /// The vehicles of `cfg`, `make_lp()` each one's local planner.
    pub fn new(
        setup: &SwarmSetup,
        cfg: &SwarmConfig,
        make_lp: &dyn Fn() -> LocalPlanner,
    ) -> Result<Self, SwarmError> {
        let stacks = (0..cfg.vehicles)
            .map(|i| setup.vehicle(cfg, i, make_lp()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            sent: vec![Vec::new(); stacks.len()],
            stacks,
            outbox: Vec::new(),
            killed: cfg.kill.map(|k| k.vehicle),
            killed_shared: Vec::new(),
        })
    }

    /// The vehicles.
    pub fn vehicles(&self) -> &[SwarmVehicle] {
        &self.stacks
    }

    /// Of the cells vehicle `killed` shared, how many it shared and how many every other
    /// vehicle's map holds now.
    pub fn killed_cells_kept(&self, killed: usize) -> (usize, usize) {
        let kept = self
            .killed_shared
            .iter()
            .filter(|c| {
                self.stacks.iter().enumerate().all(|(i, s)| {
                    i == killed
                        || s.map_manager()
                            .belief()
                            .is_explored(usize::from(c.room), usize::from(c.cell))
                })
            })
            .count();
        (self.killed_shared.len(), kept)
    }
}

impl Fleet for LocalFleet {
    fn tick(&mut self, ticks: &[VehicleTick]) -> Result<Vec<Option<VehicleReport>>, SwarmError> {
        let mut next: Vec<Vec<SwarmMessage>> = vec![Vec::new(); self.stacks.len()];
        let mut reports = Vec::with_capacity(ticks.len());
        for t in ticks {
            let i = usize::from(t.vehicle);
            let s = &mut self.stacks[i];
            // The emulated network carries only well-formed messages; the launched fleet
            // checks them on arrival.
            for (j, msgs) in self.sent.iter().enumerate() {
                if t.deliver_from & (1u64 << j) != 0 {
                    for msg in msgs {
                        let _ = s.receive(msg);
                    }
                }
            }
            for &(v, at) in &t.lose {
                s.lose(v, at);
            }
            let Some(f) = &t.fly else {
                reports.push(Some(VehicleReport::of(s, None, 0, 0)));
                continue;
            };
            self.outbox.clear();
            let step = s.step(t.tick, &f.meas, &f.sensed, &mut self.outbox)?;
            let (mut bytes, mut deltas) = (0, 0);
            for msg in &self.outbox {
                if let SwarmMessage::Delta(d) = msg {
                    if self.killed == Some(i) {
                        self.killed_shared.extend_from_slice(&d.cells);
                    }
                    bytes += postcard::to_allocvec(d).map_or(0, |b| b.len());
                    deltas += 1;
                }
            }
            reports.push(Some(VehicleReport::of(s, Some(&step), bytes, deltas)));
            next[i] = std::mem::take(&mut self.outbox);
        }
        self.sent = next;
        Ok(reports)
    }

    fn new_round(&mut self, alive: &[bool]) -> Result<(), SwarmError> {
        self.sent.iter_mut().for_each(Vec::clear);
        for (s, _) in self.stacks.iter_mut().zip(alive).filter(|(_, a)| **a) {
            s.new_round();
        }
        Ok(())
    }
}

/// A trace line's number: f64 as JSON (shortest round trip), non-finite as null.
fn trace_line(
    trace: &mut Option<&mut dyn Write>,
    value: &serde_json::Value,
) -> Result<(), SwarmError> {
    if let Some(w) = trace.as_mut() {
        serde_json::to_writer(&mut **w, value).map_err(|e| SwarmError::Trace(e.to_string()))?;
        w.write_all(b"\n")
            .map_err(|e| SwarmError::Trace(e.to_string()))?;
    }
    Ok(())
}

/// Runs the world of one swarm mission with `fleet` as its vehicles: the simulator (every body,
/// noise, collisions, true coverage), the vehicles' liveliness, their range sensing and the
/// accounting of the summary. Each tick it hands each vehicle alive a [`VehicleTick`], steps
/// the bodies with the commands of the reports and records what the truth says.
///
/// `trace`, when given, gets JSON Lines: a header, one line per tick (`k` tick, `t` time after
/// the step, `p` each vehicle's true `[x, y, yaw]`), an event line per declaration (`searched`)
/// and collision, and the summary at the end without its wall-clock figures. No wall-clock
/// figure is written, so one seed gives one trace, in process or launched.
pub fn run_fleet(
    cfg: &SwarmConfig,
    setup: &SwarmSetup,
    fleet: &mut dyn Fleet,
    mut trace: Option<&mut dyn Write>,
    every_second: &mut dyn FnMut(f64),
) -> Result<SwarmSummary, SwarmError> {
    let wall = Instant::now();
    let n = cfg.vehicles;
    let m = &cfg.mission;
    let world = setup.world.clone();
    let rooms = m.map.rooms.len();
    let single_bound_s = mission_bound(
        &world,
        m.map_manager.search_threshold,
        m.model,
        &m.limits,
        1,
    )
    .bound_s;
    let bound_s = mission_bound(
        &world,
        m.map_manager.search_threshold,
        m.model,
        &m.limits,
        n,
    )
    .bound_s;
    let sim_cfg = SimConfig {
        model: m.model,
        dt_s: m.dt_s,
        noise: m.noise,
    };
    let noisy = m.noise.sigma_xy_m > 0.0 || m.noise.sigma_yaw_rad > 0.0;
    trace_line(
        &mut trace,
        &serde_json::json!({"swarm": {"map": m.map.name, "vehicles": n, "noisy": noisy,
            "seed": m.seed, "dt_s": m.dt_s, "kill": cfg.kill}}),
    )?;
    let mut sim = Simulator::new(world.clone(), sim_cfg, &setup.starts, m.seed);
    let mut per_vehicle: Vec<VehicleSummary> = (0..n)
        .map(|id| VehicleSummary {
            id,
            searched: Vec::new(),
            cells_seen: 0,
            collided: None,
            killed: false,
            silent_at_s: None,
            task_s: [0.0; 3],
            delta_bytes: 0,
            deltas: 0,
            path: Vec::new(),
        })
        .collect();
    // Per cell, the vehicles that covered it (bit i: vehicle i) while searching and at all.
    let mut search_mask: Vec<Vec<u64>> =
        (0..rooms).map(|r| vec![0; world.cells(r).len()]).collect();
    let mut seen_mask = search_mask.clone();
    let mut own_all: Vec<Exploration> = (0..n).map(|_| Exploration::new(&world)).collect();
    let mut own_search = own_all.clone();
    let mut room_searched_at_s: Vec<Option<f64>> = vec![None; rooms];
    let mut room_true_at_declared_pct: Vec<Option<f64>> = vec![None; rooms];
    let threshold = m.map_manager.search_threshold;
    let mut truth_short = false;
    let mut alive = vec![true; n];
    let mut lost_at_s: Vec<Option<f64>> = vec![None; n];
    let (mut collisions_static, mut collisions_vehicle) = (0u32, 0u32);
    let mut tick: u64 = 0;
    let mut completed = false;
    let mut rounds_completed = 0u32;
    let ticks_per_s = (1.0 / m.dt_s).round().max(1.0) as u64;
    // Ticks in a row in which no flying vehicle had anything it could do.
    let mut nothing_to_do_ticks = 0u64;
    let mut left: Vec<RoomLeft> = Vec::new();
    // What the world knows of each vehicle: its last report's state, where it last believed
    // it was (the measurement it last flew with), its task's mode, and who flew last tick.
    let mut nothing_to_do = vec![false; n];
    let mut gave_up: Vec<Vec<Option<StuckReason>>> = vec![vec![None; rooms]; n];
    let mut last_est: Vec<Vec2> = setup.starts.iter().map(|p| p.position()).collect();
    let mut mode = vec![0u8; n];
    let mut flew_last: u64 = 0;
    let mut ticks: Vec<VehicleTick> = Vec::with_capacity(n);
    loop {
        let t = sim.time_s();
        if tick.is_multiple_of(ticks_per_s) {
            every_second(t);
        }
        if room_searched_at_s.iter().all(Option::is_some) {
            truth_short |= room_true_at_declared_pct
                .iter()
                .any(|p| p.is_none_or(|p| p < 100.0 * threshold));
            rounds_completed += 1;
            if rounds_completed >= cfg.rounds.max(1) {
                completed = true;
                break;
            }
            // A new round of the patrol: the messages of the last one are not delivered.
            flew_last = 0;
            fleet.new_round(&alive)?;
            room_searched_at_s.fill(None);
            room_true_at_declared_pct.fill(None);
            for v in per_vehicle.iter_mut() {
                v.path.clear();
                v.searched.clear();
            }
            for masks in [&mut search_mask, &mut seen_mask] {
                masks.iter_mut().for_each(|r| r.fill(0));
            }
            for e in own_all.iter_mut().chain(own_search.iter_mut()) {
                *e = Exploration::new(&world);
            }
        }
        if t >= m.time_limit_s {
            break;
        }
        // No silent stall: every vehicle lost, or none of the flying ones with anything it can
        // do for NOTHING_TO_DO_S, ends the mission as partial, naming each room left and why.
        let flying: Vec<usize> = (0..n)
            .filter(|&i| alive[i] && matches!(sim.vehicles()[i].status(), VehicleStatus::Flying))
            .collect();
        if flying.iter().all(|&i| nothing_to_do[i]) {
            nothing_to_do_ticks += 1;
        } else {
            nothing_to_do_ticks = 0;
        }
        if flying.is_empty() || nothing_to_do_ticks >= NOTHING_TO_DO_TICKS {
            for (r, at) in room_searched_at_s.iter().enumerate() {
                if at.is_some() {
                    continue;
                }
                let reason =
                    flying
                        .iter()
                        .find_map(|&i| gave_up[i][r])
                        .unwrap_or(if flying.is_empty() {
                            StuckReason::NoVehicle
                        } else {
                            StuckReason::PlannerGaveUp
                        });
                left.push(RoomLeft::new(&m.map.rooms[r].id, r, t, reason));
            }
            break;
        }
        if let Some(k) = cfg.kill
            && t >= k.at_s
            && alive[k.vehicle]
        {
            alive[k.vehicle] = false;
            per_vehicle[k.vehicle].killed = true;
            lost_at_s[k.vehicle] = Some(t);
        }
        // Liveliness: the vehicles unheard for the timeout are lost to the others.
        let mut lost_now: Vec<(usize, Vec2, bool)> = Vec::new();
        for (v, lost) in lost_at_s.iter().enumerate() {
            if let Some(at) = *lost
                && t - at >= cfg.liveliness_timeout_s
            {
                let body = sim.vehicles()[v].state().pose.position();
                // A collided body stays where it stopped (a killed vehicle's autopilot lands
                // it, out of everyone's way); the others sense it there, in their own frame.
                let stalled = matches!(sim.vehicles()[v].status(), VehicleStatus::Collided { .. });
                lost_now.push((v, body, stalled));
            }
        }
        let truths: Vec<Pose2> = sim.vehicles().iter().map(|v| v.state().pose).collect();
        let airborne: Vec<bool> = sim
            .vehicles()
            .iter()
            .map(|v| v.status().airborne())
            .collect();
        ticks.clear();
        for i in 0..n {
            if !alive[i] {
                continue;
            }
            let me = truths[i].position();
            let lose = lost_now
                .iter()
                .filter(|(v, _, _)| *v != i)
                .map(|&(v, body, stalled)| {
                    let at = stalled.then(|| {
                        let est = last_est[i];
                        [est[0] + body[0] - me[0], est[1] + body[1] - me[1]]
                    });
                    (u16::try_from(v).unwrap_or(u16::MAX), at)
                })
                .collect();
            let fly = if matches!(sim.vehicles()[i].status(), VehicleStatus::Flying) {
                // A collided vehicle's stack still talks (it hovers on the floor, no command
                // moves it), so the simulator does not land it.
                let Some(meas) = sim.measure(i) else { continue };
                // Range sensing of the other bodies in the flight plane.
                let range = m.world.search_ray_max_m + 1.0;
                let sensed: Vec<Sensed> = truths
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i && airborne[*j])
                    .map(|(j, p)| {
                        let q = p.position();
                        Sensed {
                            vehicle: u16::try_from(j).unwrap_or(u16::MAX),
                            rel: [q[0] - me[0], q[1] - me[1]],
                        }
                    })
                    .filter(|s| s.rel[0].hypot(s.rel[1]) <= range)
                    .collect();
                Some(Flight { meas, sensed })
            } else {
                None
            };
            ticks.push(VehicleTick {
                vehicle: u16::try_from(i).unwrap_or(u16::MAX),
                tick,
                deliver_from: flew_last & !(1u64 << i),
                lose,
                fly,
            });
        }
        let reports = fleet.tick(&ticks)?;
        if reports.len() != ticks.len() {
            return Err(SwarmError::Fleet(format!(
                "{} reports for {} vehicles",
                reports.len(),
                ticks.len()
            )));
        }
        let mut commands: Vec<Option<BodyVelocity>> = vec![None; n];
        flew_last = 0;
        for (vt, r) in ticks.iter().zip(&reports) {
            let i = usize::from(vt.vehicle);
            let Some(r) = r else {
                // Gone: no command (its autopilot holds, then lands it), lost to the others.
                alive[i] = false;
                per_vehicle[i].silent_at_s = Some(t);
                if lost_at_s[i].is_none() {
                    lost_at_s[i] = Some(t);
                }
                trace_line(
                    &mut trace,
                    &serde_json::json!({"t": t, "event": "silent", "vehicle": i}),
                )?;
                continue;
            };
            mode[i] = r.mode;
            commands[i] = Some(r.command);
            let Some(f) = &vt.fly else { continue };
            flew_last |= 1u64 << i;
            last_est[i] = f.meas.pose_estimate.position();
            nothing_to_do[i] = r.nothing_to_do;
            gave_up[i].clone_from(&r.left);
            gave_up[i].resize(rooms, None);
            if let Some(room) = r.searched_now {
                per_vehicle[i].searched.push(room);
                trace_line(
                    &mut trace,
                    &serde_json::json!({"t": t, "event": "searched", "vehicle": i, "room": room}),
                )?;
            }
            for (room, at) in room_searched_at_s.iter_mut().enumerate() {
                if r.searched.get(room).copied().unwrap_or(false) && at.is_none() {
                    *at = Some(t);
                    room_true_at_declared_pct[room] = Some(100.0 * sim.truth().area_fraction(room));
                }
            }
            per_vehicle[i].task_s[usize::from(r.mode).min(2)] += m.dt_s;
            per_vehicle[i].delta_bytes += r.delta_bytes;
            per_vehicle[i].deltas += r.deltas;
        }
        let collided = sim.step_with(&commands);
        tick += 1;
        for &i in &collided {
            let p = sim.vehicles()[i].state().pose.position();
            let near_other = sim.vehicles().iter().enumerate().any(|(j, v)| {
                let q = v.state().pose.position();
                j != i
                    && v.status().airborne()
                    && (p[0] - q[0]).hypot(p[1] - q[1]) <= 2.0 * m.world.body_radius_m + 1e-9
            });
            if near_other {
                collisions_vehicle += 1;
            } else {
                collisions_static += 1;
            }
            per_vehicle[i].collided = Some((sim.time_s(), p));
            if lost_at_s[i].is_none() {
                lost_at_s[i] = Some(sim.time_s());
            }
            trace_line(
                &mut trace,
                &serde_json::json!({"t": sim.time_s(), "event": "collided", "vehicle": i,
                    "x": p[0], "y": p[1], "vehicle_vehicle": near_other}),
            )?;
        }
        if trace.is_some() {
            let p: Vec<[f64; 3]> = sim
                .vehicles()
                .iter()
                .map(|v| {
                    let s = v.state().pose;
                    [s.x_m, s.y_m, s.yaw_rad]
                })
                .collect();
            trace_line(
                &mut trace,
                &serde_json::json!({"k": tick, "t": sim.time_s(), "p": p}),
            )?;
        }
        // Who covered what, from the true poses.
        for (i, v) in sim.vehicles().iter().enumerate() {
            let p = v.state().pose.position();
            let searching = alive[i] && mode[i] == 1;
            let bit = 1u64 << i;
            let am = &mut seen_mask;
            per_vehicle[i].cells_seen += own_all[i].mark_seen_with(&world, p, &mut |r, c| {
                am[r][c] |= bit;
            });
            if searching {
                let sm = &mut search_mask;
                own_search[i].mark_seen_with(&world, p, &mut |r, c| sm[r][c] |= bit);
            }
            if tick.is_multiple_of(4) {
                per_vehicle[i].path.push(p);
            }
        }
    }
    let explorable: usize = (0..rooms).map(|r| world.explorable_count(r)).sum();
    let pct = |masks: &[Vec<u64>]| {
        let twice = masks
            .iter()
            .flatten()
            .filter(|b| b.count_ones() >= 2)
            .count();
        100.0 * twice as f64 / explorable.max(1) as f64
    };
    let truth_explored: usize = (0..rooms).map(|r| sim.truth().explored_count(r)).sum();
    let sim_time_s = sim.time_s();
    let wall_time_s = wall.elapsed().as_secs_f64();
    let live_vehicle_s: f64 = (0..n)
        .map(|v| lost_at_s[v].unwrap_or(sim_time_s).min(sim_time_s))
        .sum();
    let bytes: usize = per_vehicle.iter().map(|v| v.delta_bytes).sum();
    let summary = SwarmSummary {
        map: m.map.name.clone(),
        vehicles: n,
        noisy,
        seed: m.seed,
        kill: cfg.kill,
        completed: completed && !truth_short,
        declared_complete: completed,
        rounds_completed,
        sim_time_s,
        wall_time_s,
        realtime_factor: sim_time_s / wall_time_s.max(1e-9),
        collisions_static,
        collisions_vehicle,
        duplicate_pct: pct(&search_mask),
        seen_twice_pct: pct(&seen_mask),
        area_pct: 100.0 * truth_explored as f64 / explorable.max(1) as f64,
        room_true_pct: (0..rooms)
            .map(|r| 100.0 * sim.truth().area_fraction(r))
            .collect(),
        room_searched_at_s,
        room_true_at_declared_pct,
        single_bound_s,
        bound_s,
        delta_bytes_per_vehicle_s: bytes as f64 / live_vehicle_s.max(1e-9),
        killed_cells_kept: None,
        left,
        per_vehicle,
    };
    if trace.is_some() {
        let mut v = serde_json::to_value(&summary).map_err(|e| SwarmError::Trace(e.to_string()))?;
        if let Some(o) = v.as_object_mut() {
            o.remove("wall_time_s");
            o.remove("realtime_factor");
        }
        trace_line(&mut trace, &serde_json::json!({ "summary": v }))?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoutflow_vehicle::PoseNoise;

    fn cfg(map: &str, vehicles: usize, seed: u64) -> SwarmConfig {
        let path = format!("{}/../../maps/{map}.yaml", env!("CARGO_MANIFEST_DIR"));
        let map = scoutflow_map::load_map(std::path::Path::new(&path)).unwrap();
        let mut m = MissionConfig::new(map);
        m.noise = PoseNoise::default();
        m.seed = seed;
        m.time_limit_s = 400.0;
        SwarmConfig::new(m, vehicles)
    }

    fn fly(c: &SwarmConfig) -> SwarmSummary {
        let limits = c.mission.limits;
        run_swarm(c, &|| LocalPlanner::scripted(limits)).unwrap()
    }

    #[test]
    fn four_vehicles_share_the_four_rooms_and_finish_sooner() {
        let one = fly(&cfg("case3-four-rooms", 1, 11));
        let four = fly(&cfg("case3-four-rooms", 4, 11));
        assert!(one.completed && four.completed);
        assert_eq!(four.collisions_static + four.collisions_vehicle, 0);
        assert!(
            four.sim_time_s * 2.5 < one.sim_time_s,
            "{} s with four vs {} s with one",
            four.sim_time_s,
            one.sim_time_s
        );
        // Every room searched by someone, and no vehicle idle all mission.
        let searched: usize = four.per_vehicle.iter().map(|v| v.searched.len()).sum();
        assert!(searched >= 4);
        assert!(four.duplicate_pct <= 10.0, "{}", four.duplicate_pct);
        assert!(four.delta_bytes_per_vehicle_s > 0.0);
    }

    #[test]
    fn same_seed_same_swarm_mission() {
        let c = cfg("case3-hall", 3, 4);
        let (a, b) = (fly(&c), fly(&c));
        assert_eq!(a.sim_time_s, b.sim_time_s);
        assert_eq!(a.room_searched_at_s, b.room_searched_at_s);
        for (x, y) in a.per_vehicle.iter().zip(&b.per_vehicle) {
            assert_eq!(x.path, y.path);
        }
    }

    #[test]
    fn a_killed_vehicle_loses_its_room_but_not_its_cells() {
        let mut c = cfg("case3-four-rooms", 4, 12);
        c.kill = Some(Kill {
            vehicle: 1,
            at_s: 25.0,
        });
        let s = fly(&c);
        assert!(s.completed, "the others finish every room");
        assert!(s.per_vehicle[1].killed);
        let (shared, kept) = s.killed_cells_kept.unwrap();
        assert!(shared > 20, "it had shared {shared} cells");
        assert_eq!(kept, shared, "every shared cell stays in every map");
        assert_eq!(s.collisions_static + s.collisions_vehicle, 0);
    }

    #[test]
    fn bad_swarms_are_refused() {
        let c = cfg("case1-empty", 2, 0);
        let limits = c.mission.limits;
        let err = run_swarm(&c, &|| LocalPlanner::scripted(limits)).unwrap_err();
        assert!(err.to_string().contains("start poses"), "{err}");
        let mut c = cfg("case3-four-rooms", 2, 0);
        c.kill = Some(Kill {
            vehicle: 2,
            at_s: 1.0,
        });
        assert!(matches!(
            run_swarm(&c, &|| LocalPlanner::scripted(limits)),
            Err(SwarmError::NoSuchVehicle(2, 1))
        ));
    }
}
