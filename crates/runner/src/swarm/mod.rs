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

use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::Vec2;
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_simulator::{SimConfig, Simulator, VehicleStatus};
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
    let start_xy: Vec<Vec2> = starts.iter().map(|p| p.position()).collect();
    let mut stacks = Vec::with_capacity(n);
    for (i, &room) in start_rooms.iter().enumerate() {
        stacks.push(SwarmVehicle::new(
            u16::try_from(i).unwrap_or(u16::MAX),
            world.clone(),
            m,
            room,
            &start_xy,
            dist_m.clone(),
            make_lp(),
            cfg.share_every_ticks,
        )?);
    }
    let mut alive = vec![true; n];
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
    let mut sim = Simulator::new(world.clone(), sim_cfg, &starts, m.seed);
    let mut per_vehicle: Vec<VehicleSummary> = (0..n)
        .map(|id| VehicleSummary {
            id,
            searched: Vec::new(),
            cells_seen: 0,
            collided: None,
            killed: false,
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
    let mut in_flight: Vec<(u16, SwarmMessage)> = Vec::new();
    let mut lost_at_s: Vec<Option<f64>> = vec![None; n];
    let (mut collisions_static, mut collisions_vehicle) = (0u32, 0u32);
    let mut tick: u64 = 0;
    let mut completed = false;
    let mut killed_shared: Vec<scoutflow_msg::CellId> = Vec::new();
    let mut outbox: Vec<SwarmMessage> = Vec::new();
    let mut rounds_completed = 0u32;
    let ticks_per_s = (1.0 / m.dt_s).round().max(1.0) as u64;
    // Ticks in a row in which no flying vehicle had anything it could do.
    let mut nothing_to_do_ticks = 0u64;
    let mut left: Vec<RoomLeft> = Vec::new();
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
            in_flight.clear();
            for (i, s) in stacks.iter_mut().enumerate() {
                if alive[i] {
                    s.new_round();
                }
            }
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
        if flying.iter().all(|&i| stacks[i].has_nothing_to_do()) {
            nothing_to_do_ticks += 1;
        } else {
            nothing_to_do_ticks = 0;
        }
        if flying.is_empty() || nothing_to_do_ticks >= NOTHING_TO_DO_TICKS {
            for (r, at) in room_searched_at_s.iter().enumerate() {
                if at.is_some() {
                    continue;
                }
                let reason = flying.iter().find_map(|&i| stacks[i].left()[r]).unwrap_or(
                    if flying.is_empty() {
                        StuckReason::NoVehicle
                    } else {
                        StuckReason::PlannerGaveUp
                    },
                );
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
        // Deliver last tick's messages. The emulated network carries only well-formed
        // messages; the launched swarm counts and drops the others at decode.
        for (from, msg) in std::mem::take(&mut in_flight) {
            for (i, s) in stacks.iter_mut().enumerate() {
                if alive[i] && s.id() != from {
                    let _ = s.receive(&msg);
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
                // A collided body stays where it stopped (a killed vehicle's autopilot lands
                // it, out of everyone's way); the others sense it there, in their own frame.
                let stalled = matches!(sim.vehicles()[v].status(), VehicleStatus::Collided { .. });
                for (i, s) in stacks.iter_mut().enumerate() {
                    if !alive[i] || i == v {
                        continue;
                    }
                    let at = stalled.then(|| {
                        let me = sim.vehicles()[i].state().pose.position();
                        let est = s.last_estimate();
                        [est[0] + body[0] - me[0], est[1] + body[1] - me[1]]
                    });
                    s.lose(vid, at);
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
            if !alive[i] {
                continue;
            }
            if !matches!(sim.vehicles()[i].status(), VehicleStatus::Flying) {
                // A collided vehicle's stack still talks (it hovers on the floor, no command
                // moves it), so the simulator does not land it.
                commands[i] = Some(BodyVelocity::default());
                continue;
            }
            let Some(meas) = sim.measure(i) else { continue };
            // Range sensing of the other bodies in the flight plane.
            let me_true = truths[i].position();
            let range = m.world.search_ray_max_m + 1.0;
            let sensed: Vec<Sensed> = truths
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i && airborne[*j])
                .map(|(j, p)| {
                    let q = p.position();
                    Sensed {
                        vehicle: u16::try_from(j).unwrap_or(u16::MAX),
                        rel: [q[0] - me_true[0], q[1] - me_true[1]],
                    }
                })
                .filter(|s| s.rel[0].hypot(s.rel[1]) <= range)
                .collect();
            let s = &mut stacks[i];
            outbox.clear();
            let step = s.step(tick, &meas, &sensed, &mut outbox)?;
            if let Some(r) = step.searched {
                per_vehicle[i].searched.push(r);
            }
            let searched = s.map_manager().global_observation().searched;
            for (r, at) in room_searched_at_s.iter_mut().enumerate() {
                if searched[r] && at.is_none() {
                    *at = Some(t);
                    room_true_at_declared_pct[r] = Some(100.0 * sim.truth().area_fraction(r));
                }
            }
            commands[i] = Some(step.command);
            let mode = usize::from(s.map_manager().task().mode()).min(2);
            per_vehicle[i].task_s[mode] += m.dt_s;
            for msg in outbox.drain(..) {
                if let SwarmMessage::Delta(d) = &msg {
                    if cfg.kill.is_some_and(|k| k.vehicle == i) {
                        killed_shared.extend_from_slice(&d.cells);
                    }
                    per_vehicle[i].delta_bytes += postcard::to_allocvec(d).map_or(0, |b| b.len());
                    per_vehicle[i].deltas += 1;
                }
                in_flight.push((s.id(), msg));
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
            let searching = alive[i]
                && matches!(
                    stacks[i].map_manager().task(),
                    scoutflow_map_manager::Task::Search { .. }
                );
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
                        || s.map_manager()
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
        killed_cells_kept,
        left,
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
