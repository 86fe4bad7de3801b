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

use std::sync::Arc;
use std::time::Instant;

use scoutflow_global_planner::{ClaimBoard, GlobalPlanner, NO_ROOM, allocate};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::separation::{Neighbour, SeparationConfig, separate};
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::{CELL_SIZE_M, Vec2};
use scoutflow_map_manager::{Completed, MapManager, Task};
use scoutflow_msg::{BodyVelocity, MapDelta, Pose2, RoomClaim};
use scoutflow_simulator::{SimConfig, Simulator, VehicleStatus};
use scoutflow_world::{Exploration, World};
use serde::Serialize;

use crate::mission::{MissionConfig, RunnerError, local_input};
use crate::parts::{mission_bound_s, room_distances};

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
    /// Whether every room reached the threshold.
    pub completed: bool,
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
    /// When each room was first searched (by any vehicle), simulated seconds.
    pub room_searched_at_s: Vec<Option<f64>>,
    /// Kinematic lower bound of one vehicle on this map (SPEC.md), seconds.
    pub single_bound_s: f64,
    /// Map-delta bytes per live vehicle per simulated second (postcard frames).
    pub delta_bytes_per_vehicle_s: f64,
    /// Of the cells the killed vehicle shared before it died, how many it shared and how many of
    /// them every surviving vehicle's map holds at the end (`None` with no kill).
    pub killed_cells_kept: Option<(usize, usize)>,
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
                } else if v.collided.is_some() {
                    " COLLIDED"
                } else {
                    ""
                };
                format!("uav{}: [{}]{fate}", v.id, rooms.join(" "))
            })
            .collect();
        format!(
            "{} x{} {}: {} in {:.1} s sim ({:.3} s wall, {:.0}x real time; one vehicle's bound {:.1} s), explored twice {:.1} %, {} collisions ({} vehicle-vehicle), map deltas {:.0} B/s per vehicle; rooms searched {}",
            self.map,
            self.vehicles,
            if self.noisy { "noisy" } else { "clean" },
            if self.completed {
                "completed"
            } else {
                "NOT completed"
            },
            self.sim_time_s,
            self.wall_time_s,
            self.realtime_factor,
            self.single_bound_s,
            self.duplicate_pct,
            self.collisions_static + self.collisions_vehicle,
            self.collisions_vehicle,
            self.delta_bytes_per_vehicle_s,
            who.join(", ")
        )
    }
}

struct Stack {
    id: u16,
    alive: bool,
    mm: MapManager,
    gp: GlobalPlanner,
    lp: LocalPlanner,
    llc: LowLevelControl,
    board: ClaimBoard,
    /// The room of the task in hand.
    target: Option<usize>,
    need_action: bool,
    withdrawn: bool,
    /// The task in hand helps another vehicle's room (all rooms were held).
    helping: bool,
    seq: u32,
    /// Others' positions by their last pose broadcast (world frame, their estimate).
    known: Vec<Option<Vec2>>,
    /// Liveliness: when each other vehicle was last heard.
    heard_s: Vec<f64>,
    /// Its last pose estimate (position).
    last_est: Vec2,
}

/// Ticks between two decisions of a vehicle that has nothing to do (0.5 s).
const IDLE_RETRY_TICKS: u64 = 10;

/// Cells a searching vehicle explores per metre another vehicle flies to join it (about 5.7
/// cells/s at v_diag with a 1 m view radius, over 0.71 m/s).
const CELLS_PER_TRANSIT_M: f64 = 8.0;

/// The least share of a room's remaining work (cells) worth flying over to help with.
const MIN_HELP_CELLS: f64 = 30.0;

/// Who makes way for whom, as vehicle `s` sees vehicle `v`: lower ranks first. A vehicle with
/// a room in hand (0) before a helper (1) before one with nothing to do (2); a lost vehicle
/// cannot move, so everyone makes way for it (-1); then the lower id.
fn rank(s: &Stack, v: u16) -> (i8, u16) {
    let class = if s.board.is_lost(v) {
        -1
    } else if v == s.id {
        match (s.target, s.helping) {
            (Some(_), false) => 0,
            (Some(_), true) => 1,
            (None, _) => 2,
        }
    } else if s.board.held_by(v).is_some() {
        0
    } else if s.board.claimants_any(v) {
        1
    } else {
        2
    };
    (class, v)
}

/// The transit distance from `p` to room `r`: 0 inside it, `INFINITY` with no path.
fn eta_m(world: &World, p: Vec2, r: usize) -> f64 {
    if world.map().room_at(p) == Some(r) {
        return 0.0;
    }
    world.transit_path(p, r).map_or(f64::INFINITY, |path| {
        path.len().saturating_sub(1) as f64 * CELL_SIZE_M
    })
}

/// A vehicle's next macro action: a free room by [`allocate`] (or its own global planner when it
/// is the only free vehicle), else help with the held room with the most work left, else
/// withdraw and wait.
fn decide(
    s: &mut Stack,
    world: &World,
    map: &scoutflow_map::Map,
    tick: u64,
    est: &Pose2,
    searched: &[bool],
    in_flight: &mut Vec<(u16, Wire)>,
) -> Result<(), RunnerError> {
    let rooms = searched.len();
    let others = s.board.held_by_others(s.id);
    let open: Vec<usize> = (0..rooms).filter(|&r| !searched[r] && !others[r]).collect();
    let me = s.id;
    let mut helping = false;
    let choice = if !open.is_empty() {
        let free = s.board.free_vehicles();
        if free.len() <= 1 {
            let mut obs = s.mm.global_observation();
            for (r, b) in obs.searched.iter_mut().enumerate() {
                *b = *b || others[r];
            }
            s.gp.decide(&obs)?
        } else {
            let known = &s.known;
            let mut eta = |v: u16, r: usize| {
                let pos = if v == me {
                    Some(est.position())
                } else {
                    known.get(usize::from(v)).copied().flatten()
                };
                pos.map_or(f64::INFINITY, |p| eta_m(world, p, r))
            };
            allocate(me, &free, &open, &mut eta)
        }
    } else {
        // Every unsearched room is held: help where the most work is left per vehicle on it.
        let thr = s.mm.config().search_threshold;
        let belief = s.mm.belief();
        let mut best: Option<(f64, usize)> = None;
        for r in (0..rooms).filter(|&r| !searched[r] && others[r]) {
            let need = (thr * world.explorable_count(r) as f64).ceil();
            let rem = need - belief.explored_count(r) as f64;
            let on_it = s.board.claimants(r).iter().filter(|&&v| v != me).count();
            let eta = eta_m(world, est.position(), r);
            let value = (rem - CELLS_PER_TRANSIT_M * eta) / (on_it.max(1) as f64);
            if value >= MIN_HELP_CELLS && best.is_none_or(|(b, _)| value > b) {
                best = Some((value, r));
            }
        }
        helping = best.is_some();
        best.map(|(_, r)| r)
    };
    let _ = map;
    match choice {
        Some(r) => match s.mm.on_global_action(r, est) {
            Ok(()) => {
                let cost_m = if s.mm.global_observation().location == r {
                    0.0
                } else {
                    eta_m(world, est.position(), r).min(1e6)
                };
                let claim = RoomClaim {
                    stamp_tick: tick,
                    cost_dm: (cost_m * 10.0).round().clamp(0.0, 4e9) as u32,
                    vehicle: me,
                    room: u16::try_from(r).unwrap_or(NO_ROOM),
                };
                let _ = s.board.offer(claim);
                in_flight.push((me, Wire::Claim(claim)));
                s.target = Some(r);
                s.need_action = false;
                s.withdrawn = false;
                s.helping = helping;
            }
            Err(_) => s.need_action = true,
        },
        None => {
            if !s.withdrawn {
                let claim = RoomClaim {
                    stamp_tick: tick,
                    cost_dm: 0,
                    vehicle: me,
                    room: NO_ROOM,
                };
                let _ = s.board.offer(claim);
                in_flight.push((me, Wire::Claim(claim)));
                s.withdrawn = true;
            }
            s.helping = false;
            s.need_action = false;
        }
    }
    Ok(())
}

/// A message on the emulated network, delivered the tick after it was sent.
enum Wire {
    Delta(MapDelta),
    Claim(RoomClaim),
    Pose(u16, Vec2),
}

/// Runs one swarm mission with `make_lp()` as every vehicle's local planner.
pub fn run_swarm(
    cfg: &SwarmConfig,
    make_lp: &dyn Fn() -> LocalPlanner,
) -> Result<SwarmSummary, SwarmError> {
    let wall = Instant::now();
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
    let rooms = m.map.rooms.len();
    let dist_m = room_distances(&world);
    let mut starts = Vec::with_capacity(n);
    let mut stacks = Vec::with_capacity(n);
    for (i, s) in m.map.starts.iter().take(n).enumerate() {
        let pose = Pose2::new(s.position[0], s.position[1], s.yaw_rad);
        let room = m
            .map
            .room_at(pose.position())
            .ok_or(RunnerError::StartOutside(pose.x_m, pose.y_m))?;
        starts.push(pose);
        let mut mm = MapManager::new(world.clone(), m.map_manager, room);
        mm.share_explored();
        stacks.push(Stack {
            id: u16::try_from(i).unwrap_or(u16::MAX),
            alive: true,
            mm,
            gp: GlobalPlanner::new(m.global_planner, dist_m.clone()).map_err(RunnerError::from)?,
            lp: make_lp(),
            llc: LowLevelControl::new(LowLevelConfig {
                limits: m.limits,
                ..LowLevelConfig::default()
            }),
            board: ClaimBoard::new(rooms, n),
            target: None,
            need_action: true,
            withdrawn: false,
            helping: false,
            seq: 0,
            known: starts.iter().map(|p: &Pose2| Some(p.position())).collect(),
            heard_s: vec![0.0; n],
            last_est: pose.position(),
        });
    }
    for s in &mut stacks {
        s.known = starts.iter().map(|p| Some(p.position())).collect();
    }
    let start_room = m.map.room_at(starts[0].position()).unwrap_or(0);
    let single_bound_s = mission_bound_s(
        &world,
        &dist_m,
        start_room,
        m.map_manager.search_threshold,
        &m.limits,
    );
    let sim_cfg = SimConfig {
        model: m.model,
        dt_s: m.dt_s,
        noise: m.noise,
    };
    let mut sim = Simulator::new(world.clone(), sim_cfg, &starts, m.seed);
    let mut per_vehicle: Vec<VehicleSummary> = (0..n)
        .map(|id| VehicleSummary {
            id,
            searched: Vec::new(),
            cells_seen: 0,
            collided: None,
            killed: false,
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
    let mut in_flight: Vec<(u16, Wire)> = Vec::new();
    let mut lost_at_s: Vec<Option<f64>> = vec![None; n];
    let (mut collisions_static, mut collisions_vehicle) = (0u32, 0u32);
    let mut tick: u64 = 0;
    let mut completed = false;
    let mut killed_shared: Vec<scoutflow_msg::CellId> = Vec::new();
    let separation = SeparationConfig::default();
    let mut static_rays = [0.0f32; 36];
    loop {
        let t = sim.time_s();
        if room_searched_at_s.iter().all(Option::is_some) {
            completed = true;
            break;
        }
        if t >= m.time_limit_s || stacks.iter().all(|s| !s.alive) {
            break;
        }
        if let Some(k) = cfg.kill
            && t >= k.at_s
            && stacks[k.vehicle].alive
        {
            stacks[k.vehicle].alive = false;
            per_vehicle[k.vehicle].killed = true;
            lost_at_s[k.vehicle] = Some(t);
        }
        // Deliver last tick's messages.
        for (from, msg) in std::mem::take(&mut in_flight) {
            for s in stacks.iter_mut().filter(|s| s.alive && s.id != from) {
                s.heard_s[usize::from(from)] = t;
                match &msg {
                    Wire::Delta(d) => {
                        // The emulated network carries only well-formed deltas; the launched
                        // swarm counts and drops the others at decode.
                        let _ = s.mm.merge(&d.cells);
                    }
                    Wire::Claim(c) => {
                        let _ = s.board.offer(*c);
                    }
                    Wire::Pose(v, p) => s.known[usize::from(*v)] = Some(*p),
                }
            }
        }
        // Liveliness: drop the vehicles unheard for the timeout.
        for (v, lost) in lost_at_s.iter().enumerate() {
            if let Some(at) = *lost
                && t - at >= cfg.liveliness_timeout_s
            {
                let vid = u16::try_from(v).unwrap_or(u16::MAX);
                let body = sim.vehicles()[v].state().pose.position();
                for (i, s) in stacks.iter_mut().enumerate() {
                    if !s.alive || i == v || s.board.is_lost(vid) {
                        continue;
                    }
                    s.board.lose(vid);
                    s.known[v] = None;
                    // A collided body stays where it stopped: lay transits around it (a killed
                    // vehicle's autopilot lands it, out of everyone's way). The others sense it
                    // there (range sensor), so they place it in their own frame.
                    if !matches!(sim.vehicles()[v].status(), VehicleStatus::Collided { .. }) {
                        continue;
                    }
                    let me = sim.vehicles()[i].state().pose.position();
                    let est = s.last_est;
                    let seen = [est[0] + body[0] - me[0], est[1] + body[1] - me[1]];
                    if s.mm.add_blocker(seen)
                        && let Some(r) = s.target
                    {
                        let pose = Pose2::new(est[0], est[1], 0.0);
                        if s.mm.on_global_action(r, &pose).is_err() {
                            s.need_action = true;
                        }
                    }
                }
            }
        }
        let truths: Vec<Pose2> = sim.vehicles().iter().map(|v| v.state().pose).collect();
        let airborne: Vec<bool> = sim
            .vehicles()
            .iter()
            .map(|v| v.status().airborne())
            .collect();
        let mut commands: Vec<Option<BodyVelocity>> = vec![None; n];
        for i in 0..n {
            let flying = matches!(sim.vehicles()[i].status(), VehicleStatus::Flying);
            if !stacks[i].alive {
                continue;
            }
            if !flying {
                // A collided vehicle's stack still talks (it hovers on the floor, no command
                // moves it), so the simulator does not land it.
                commands[i] = Some(BodyVelocity::default());
                continue;
            }
            let Some(meas) = sim.measure(i) else { continue };
            let est = meas.pose_estimate;
            // Range sensing of the other bodies, placed in this vehicle's (estimated) frame.
            let me_true = truths[i].position();
            let range = m.world.search_ray_max_m;
            let near: Vec<(u16, [f64; 2])> = truths
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i && airborne[*j])
                .map(|(j, p)| {
                    let q = p.position();
                    (
                        u16::try_from(j).unwrap_or(u16::MAX),
                        [q[0] - me_true[0], q[1] - me_true[1]],
                    )
                })
                .filter(|(_, d)| d[0].hypot(d[1]) <= range + 1.0)
                .collect();
            let sensed: Vec<Vec2> = near
                .iter()
                .map(|(_, d)| [est.x_m + d[0], est.y_m + d[1]])
                .collect();
            let s = &mut stacks[i];
            s.last_est = est.position();
            let out = s.mm.on_pose(&est, &meas.vel, &sensed);
            match out.completed {
                Some(Completed::Searched(r)) => {
                    per_vehicle[i].searched.push(r);
                    s.need_action = true;
                    s.target = None;
                }
                Some(Completed::Arrived(_)) => s.need_action = true,
                None => {}
            }
            // Outbid for the room in hand, or the room searched by the swarm meanwhile.
            if let Some(r) = s.target {
                let outbid = !s.helping && s.board.holder(r).is_some_and(|h| h != s.id);
                let done = s.mm.global_observation().searched[r];
                if outbid || done {
                    s.mm.cancel_task();
                    s.target = None;
                    s.need_action = true;
                }
            }
            let searched = s.mm.global_observation().searched;
            for (r, at) in room_searched_at_s.iter_mut().enumerate() {
                if searched[r] && at.is_none() {
                    *at = Some(t);
                }
            }
            let idle = matches!(s.mm.task(), Task::Idle);
            if s.need_action || (idle && s.withdrawn && tick.is_multiple_of(IDLE_RETRY_TICKS)) {
                decide(s, &world, &m.map, tick, &est, &searched, &mut in_flight)?;
            }
            if tick.is_multiple_of(2) {
                let sp =
                    s.lp.step(&local_input(&out.local))
                        .map_err(RunnerError::from)?;
                s.llc.on_setpoint(t, sp);
            }
            let my_rank = rank(s, s.id);
            let neighbours: Vec<Neighbour> = near
                .iter()
                .map(|&(j, rel)| Neighbour {
                    rel,
                    outranks_me: rank(s, j) < my_rank,
                })
                .collect();
            world.hazard_rays(&est, &[], m.world.transit_ray_max_m, &mut static_rays);
            commands[i] = Some(separate(
                &separation,
                est.yaw_rad,
                s.llc.command(t).setpoint,
                &neighbours,
                &static_rays,
            ));
            in_flight.push((s.id, Wire::Pose(s.id, est.position())));
            if tick.is_multiple_of(cfg.share_every_ticks.max(1)) {
                let cells = s.mm.take_fresh();
                if cfg.kill.is_some_and(|k| k.vehicle == i) {
                    killed_shared.extend_from_slice(&cells);
                }
                let delta = MapDelta {
                    vehicle: s.id,
                    seq: s.seq,
                    cells,
                };
                s.seq = s.seq.wrapping_add(1);
                per_vehicle[i].delta_bytes += postcard::to_allocvec(&delta).map_or(0, |b| b.len());
                per_vehicle[i].deltas += 1;
                in_flight.push((s.id, Wire::Delta(delta)));
            }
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
        }
        // Who covered what, from the true poses.
        for (i, v) in sim.vehicles().iter().enumerate() {
            let p = v.state().pose.position();
            let searching = stacks[i].alive && matches!(stacks[i].mm.task(), Task::Search { .. });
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
    let killed_cells_kept = cfg.kill.map(|k| {
        let kept = killed_shared
            .iter()
            .filter(|c| {
                stacks.iter().enumerate().all(|(i, s)| {
                    i == k.vehicle
                        || s.mm
                            .belief()
                            .is_explored(usize::from(c.room), usize::from(c.cell))
                })
            })
            .count();
        (killed_shared.len(), kept)
    });
    let bytes: usize = per_vehicle.iter().map(|v| v.delta_bytes).sum();
    Ok(SwarmSummary {
        map: m.map.name.clone(),
        vehicles: n,
        noisy: m.noise.sigma_xy_m > 0.0 || m.noise.sigma_yaw_rad > 0.0,
        seed: m.seed,
        kill: cfg.kill,
        completed,
        sim_time_s,
        wall_time_s,
        realtime_factor: sim_time_s / wall_time_s.max(1e-9),
        collisions_static,
        collisions_vehicle,
        duplicate_pct: pct(&search_mask),
        seen_twice_pct: pct(&seen_mask),
        area_pct: 100.0 * truth_explored as f64 / explorable.max(1) as f64,
        room_searched_at_s,
        single_bound_s,
        delta_bytes_per_vehicle_s: bytes as f64 / live_vehicle_s.max(1e-9),
        killed_cells_kept,
        per_vehicle,
    })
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
