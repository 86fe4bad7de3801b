//! The launched swarm's processes: one simulator for every vehicle, one process per vehicle.
//!
//! - The **simulator** process holds the world and every vehicle's body (the Iris swarm
//!   backend). It plays each vehicle's hardware over that vehicle's own iceoryx2 domain: pose
//!   sample and range-sensed neighbours out (`swarm_pose`, `swarm_neighbours`), velocity
//!   command in (`swarm_command`). It steps on the wall clock, `speed` times real time; a
//!   vehicle whose commands stop for a second is landed by its autopilot
//!   ([`scoutflow_simulator::OFFBOARD_LOSS_S`]). It follows the map deltas on Zenoh like a ground
//!   station and ends the mission when every room of the merged map reaches the threshold.
//! - Each **vehicle** process runs that vehicle's on-board operators ([`SwarmVehicle`]: map
//!   manager, global planner with claims, local planner, low-level control, separation) in one
//!   runtime, like a dora runtime node, and talks to the others through its [`SwarmLink`].
//!
//! Realtime, so not deterministic: what a vehicle has heard from the others when it decides
//! depends on the network. The in-process swarm (`scoutflow_runner::swarm`) is the
//! deterministic twin of the same operators.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::Map;
use scoutflow_msg::Pose2;
use scoutflow_runner::{MissionConfig, Sensed, SwarmVehicle, room_distances};
use scoutflow_simulator::{Measurement, SimConfig, Simulator, VehicleStatus};
use scoutflow_transport::{
    LinkRole, MissionCommand, MissionKeys, MissionOrder, NeighbourSample, OnboardNode, PoseSample,
    SWARM_LEASE_MS, SecureLink, VehicleMode, VehicleScope, VelocitySetpoint, WirePublisher,
    WireSubscriber, ZenohMode, ZenohOptions,
};
use scoutflow_vehicle::PoseNoise;
use scoutflow_world::World;
use serde::{Deserialize, Serialize};

use crate::Shutdown;
use crate::ground_map::GroundMap;
use crate::swarm_link::{Inbound, SwarmLink};

/// iceoryx2 topic of the pose samples the simulator sends a vehicle.
pub const TOPIC_POSE: &str = "swarm_pose";
/// iceoryx2 topic of the neighbours the simulator's range sensing sends a vehicle.
pub const TOPIC_NEIGHBOURS: &str = "swarm_neighbours";
/// iceoryx2 topic of the commands a vehicle sends the simulator.
pub const TOPIC_COMMAND: &str = "swarm_command";

/// Ticks a command stays good for: older than this the vehicle counts as silent (1 s).
const COMMAND_FRESH_TICKS: u64 = 20;

/// What every process of one launched swarm shares.
#[derive(Debug, Clone)]
pub struct SwarmRun {
    /// Mission name (keys and iceoryx2 domains).
    pub mission: String,
    /// The map file.
    pub map: PathBuf,
    /// Vehicles.
    pub vehicles: u16,
    /// Seed of the pose noise.
    pub seed: u64,
    /// Noisy pose.
    pub noisy: bool,
    /// Simulated seconds per wall second.
    pub speed: f64,
    /// Mission time limit, simulated seconds.
    pub time_limit_s: f64,
    /// The router to connect to.
    pub connect: String,
    /// Vehicles hover at their starts until a ground station orders the start
    /// ([`MissionOrder::Start`]); without it they start at once.
    pub hold: bool,
    /// The folder of the mission's certificates (docs/security.md): every session is then a
    /// mutual-TLS client of the router (the simulator as `observer`, vehicle i as `uav<i>`).
    pub tls: Option<PathBuf>,
}

/// The simulator's report at the end of a launched swarm mission.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SwarmRunReport {
    /// Map name.
    pub map: String,
    /// Vehicles.
    pub vehicles: u16,
    /// Every room of the merged map reached the threshold.
    pub completed: bool,
    /// Simulated time at the end, seconds.
    pub sim_time_s: f64,
    /// Wall time of the mission loop, seconds.
    pub wall_time_s: f64,
    /// Per vehicle: "flying", "collided" or "landed" (its commands stopped).
    pub status: Vec<String>,
    /// Collisions of any kind.
    pub collisions: u32,
    /// Cells in the merged map at the end.
    pub merged_cells: usize,
    /// Swarm messages the simulator's map follower refused.
    pub refused: u64,
    /// Map-delta frame bytes per vehicle per simulated second, as received.
    pub delta_bytes_per_vehicle_s: f64,
    /// Ticks the simulator fell behind the wall clock (stepped late by more than one period).
    pub late_ticks: u64,
    /// Cells the simulator's map had missed (a delta lost on the way) and gathered from the
    /// vehicles' maps after it stopped growing ([`MAP_STALL_RECOVER_S`]).
    pub recovered_cells: usize,
    /// A ground station ordered an abort; the mission ended [`ABORT_END_S`] after it.
    pub aborted: bool,
}

/// Simulated seconds the simulator runs on after an abort order (the vehicles hover), before
/// it ends the mission.
pub const ABORT_END_S: f64 = 2.0;

/// Simulated seconds without a new cell in the simulator's map after which it asks the vehicles
/// for their whole maps. Deltas are sent once and Zenoh drops a put under congestion, so a lost
/// delta would otherwise keep its cells out of the completion check for good while the vehicles,
/// whose own maps have them, hover with nothing left to search.
const MAP_STALL_RECOVER_S: f64 = 5.0;

/// How long the simulator waits for the vehicles' map replies (a tick is 50 ms of sim time).
const MAP_RECOVER_TIMEOUT: Duration = Duration::from_millis(50);

/// Where a vehicle process is in the mission, as the ground station's orders move it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Hovering at the start until a start order.
    Waiting,
    /// Searching.
    Flying,
    /// Hovering after an abort order (a start order resumes).
    Aborted,
}

impl Phase {
    /// The phase after `order`.
    fn after(self, order: MissionOrder) -> Self {
        match order {
            MissionOrder::Start => Self::Flying,
            MissionOrder::Abort => Self::Aborted,
        }
    }
}

/// The orders of one ground station's command key, each acted on once: a command equal to the
/// last one acted on (the station sends its last command again every second) changes nothing.
struct Orders {
    sub: WireSubscriber<MissionCommand>,
    last: Option<MissionCommand>,
}

impl Orders {
    fn declare(session: &zenoh::Session, keys: &MissionKeys) -> anyhow::Result<Self> {
        Ok(Self {
            sub: WireSubscriber::declare(session, &keys.command())?,
            last: None,
        })
    }

    /// The new orders that arrived, oldest first.
    fn poll(&mut self) -> anyhow::Result<Vec<MissionOrder>> {
        let mut new = Vec::new();
        while let Some((_, cmd)) = self.sub.recv_timeout(Duration::ZERO)? {
            if self.last != Some(cmd) {
                self.last = Some(cmd);
                new.push(cmd.order);
            }
        }
        Ok(new)
    }
}

fn mission_of(run: &SwarmRun) -> anyhow::Result<(Map, MissionConfig)> {
    let map = scoutflow_map::load_map(&run.map)?;
    let mut m = MissionConfig::new(map.clone());
    m.seed = run.seed;
    m.noise = PoseNoise::when(run.noisy);
    m.time_limit_s = run.time_limit_s;
    anyhow::ensure!(
        map.starts.len() >= usize::from(run.vehicles),
        "map {:?} has {} start poses; a swarm of {} needs one per vehicle",
        map.name,
        map.starts.len(),
        run.vehicles
    );
    anyhow::ensure!(
        run.speed.is_finite() && run.speed > 0.0,
        "--speed must be positive"
    );
    Ok((map, m))
}

fn client(run: &SwarmRun, role: LinkRole) -> anyhow::Result<zenoh::Session> {
    let options = ZenohOptions {
        mode: ZenohMode::Client,
        connect: vec![run.connect.clone()],
        lease_ms: Some(SWARM_LEASE_MS),
        ..ZenohOptions::default()
    };
    Ok(match &run.tls {
        Some(dir) => SecureLink::in_dir(dir, role).open(&options)?,
        None => options.open()?,
    })
}

fn starts_of(map: &Map, n: usize) -> Vec<Pose2> {
    map.starts
        .iter()
        .take(n)
        .map(|s| Pose2::new(s.position[0], s.position[1], s.yaw_rad))
        .collect()
}

/// The simulator process of a launched swarm; returns its report when the mission ends.
pub fn run_swarm_sim(run: &SwarmRun, stop: &Shutdown) -> anyhow::Result<SwarmRunReport> {
    let (map, m) = mission_of(run)?;
    let n = usize::from(run.vehicles);
    let world = Arc::new(World::new(map.clone(), m.world));
    let starts = starts_of(&map, n);
    let mut sim = Simulator::new(
        world.clone(),
        SimConfig {
            model: m.model,
            dt_s: m.dt_s,
            noise: m.noise,
        },
        &starts,
        m.seed,
    );
    let mut ports = Vec::with_capacity(n);
    for i in 0..run.vehicles {
        let scope = VehicleScope::new(&run.mission, u32::from(i))?;
        let node = OnboardNode::create(&scope, "swarm-sim")?;
        let pose = node.publisher_on::<PoseSample>(TOPIC_POSE)?;
        let near = node.publisher_on::<NeighbourSample>(TOPIC_NEIGHBOURS)?;
        let cmd = node.subscriber_on::<VelocitySetpoint>(TOPIC_COMMAND)?;
        ports.push((node, pose, near, cmd));
    }
    let session = client(run, LinkRole::Observer)?;
    let keys = MissionKeys::new(&run.mission)?;
    let mut ground = GroundMap::open(&session, &keys, run.vehicles, &world)?;
    let mut orders = Orders::declare(&session, &keys)?;
    let mut abort_at: Option<f64> = None;
    // Every vehicle listens before the first tick.
    let deadline = Instant::now() + Duration::from_secs(60);
    while ports.iter().any(|p| p.1.subscribers() == 0) {
        anyhow::ensure!(!stop.requested(), "stopped before the start");
        anyhow::ensure!(
            Instant::now() < deadline,
            "not every vehicle connected within 60 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let need: Vec<usize> = (0..map.rooms.len())
        .map(|r| {
            (m.map_manager.search_threshold * world.explorable_count(r) as f64).ceil() as usize
        })
        .collect();
    let period = Duration::from_secs_f64(m.dt_s / run.speed);
    let start = Instant::now();
    let mut tick: u64 = 0;
    let mut collisions = 0u32;
    let mut completed = false;
    let mut late_ticks = 0u64;
    let mut grew_at = 0.0f64;
    let mut recovered_cells = 0usize;
    let range = m.world.search_ray_max_m + 1.0;
    while !stop.requested() && sim.time_s() < m.time_limit_s {
        let truths: Vec<Pose2> = sim.vehicles().iter().map(|v| v.state().pose).collect();
        for (i, p) in ports.iter().enumerate() {
            let Some(meas) = sim.measure(i) else { continue };
            let vid = u32::try_from(i).unwrap_or(u32::MAX);
            p.1.send(PoseSample::new(
                meas.time_s,
                vid,
                tick,
                meas.pose_estimate,
                meas.vel,
            ))?;
            let me = truths[i].position();
            let near: Vec<(u32, [f64; 2])> = sim
                .vehicles()
                .iter()
                .enumerate()
                .filter(|(j, v)| *j != i && v.status().airborne())
                .map(|(j, v)| {
                    let q = v.state().pose.position();
                    (
                        u32::try_from(j).unwrap_or(u32::MAX),
                        [q[0] - me[0], q[1] - me[1]],
                    )
                })
                .filter(|(_, d)| d[0].hypot(d[1]) <= range)
                .collect();
            p.2.send(NeighbourSample::new(tick, &near))?;
        }
        let due = start + period.mul_f64((tick + 1) as f64);
        match due.checked_duration_since(Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            None => {
                if Instant::now().duration_since(due) > period {
                    late_ticks += 1;
                }
            }
        }
        let commands: Vec<Option<scoutflow_msg::BodyVelocity>> = ports
            .iter()
            .map(|p| {
                p.3.latest()
                    .ok()
                    .flatten()
                    .and_then(|c| (c.pose_seq + COMMAND_FRESH_TICKS >= tick).then(|| c.velocity()))
            })
            .collect();
        collisions += u32::try_from(sim.step_with(&commands).len()).unwrap_or(u32::MAX);
        tick += 1;
        if ground.poll()? > 0 {
            grew_at = sim.time_s();
        } else if sim.time_s() - grew_at >= MAP_STALL_RECOVER_S {
            let gathered = ground.recover(&session, MAP_RECOVER_TIMEOUT)?;
            if gathered > 0 {
                tracing::info!(
                    "the simulator's map had not grown for {MAP_STALL_RECOVER_S} s: {gathered} cells gathered from the vehicles' maps"
                );
                recovered_cells += gathered;
            }
            grew_at = sim.time_s();
        }
        for order in orders.poll()? {
            abort_at = match order {
                MissionOrder::Abort => abort_at.or(Some(sim.time_s())),
                MissionOrder::Start => None,
            };
        }
        if abort_at.is_some_and(|t| sim.time_s() >= t + ABORT_END_S) {
            break;
        }
        if need
            .iter()
            .enumerate()
            .all(|(r, &k)| ground.map().room_count(r) >= k)
        {
            completed = true;
            break;
        }
    }
    let status = sim
        .vehicles()
        .iter()
        .map(|v| {
            match v.status() {
                VehicleStatus::Flying => "flying",
                VehicleStatus::Collided { .. } => "collided",
                VehicleStatus::Landing { .. } => "landing",
                VehicleStatus::Landed { .. } => "landed",
            }
            .to_string()
        })
        .collect();
    Ok(SwarmRunReport {
        map: map.name.clone(),
        vehicles: run.vehicles,
        completed,
        sim_time_s: sim.time_s(),
        wall_time_s: start.elapsed().as_secs_f64(),
        status,
        collisions,
        merged_cells: ground.map().count(),
        refused: ground.rejections().total(),
        delta_bytes_per_vehicle_s: ground.delta_bytes() as f64
            / (f64::from(run.vehicles) * sim.time_s()).max(1e-9),
        late_ticks,
        recovered_cells,
        aborted: abort_at.is_some() && !completed,
    })
}

/// One vehicle's process of a launched swarm: runs until stopped.
pub fn run_swarm_vehicle(run: &SwarmRun, id: u16, stop: &Shutdown) -> anyhow::Result<()> {
    let (map, m) = mission_of(run)?;
    let n = usize::from(run.vehicles);
    anyhow::ensure!(id < run.vehicles, "vehicle {id} of a swarm of {n}");
    let world = Arc::new(World::new(map.clone(), m.world));
    let starts = starts_of(&map, n);
    let start_xy: Vec<[f64; 2]> = starts.iter().map(|p| p.position()).collect();
    let me = starts[usize::from(id)];
    let room = map
        .room_at(me.position())
        .context("the vehicle's start pose is in no room")?;
    let mut vehicle = SwarmVehicle::new(
        id,
        world.clone(),
        &m,
        room,
        &start_xy,
        room_distances(&world),
        LocalPlanner::scripted(m.limits),
        10,
    )?;
    let scope = VehicleScope::new(&run.mission, u32::from(id))?;
    let node = OnboardNode::create(&scope, "swarm-vehicle")?;
    let poses = node.subscriber_on::<PoseSample>(TOPIC_POSE)?;
    let near = node.subscriber_on::<NeighbourSample>(TOPIC_NEIGHBOURS)?;
    let commands = node.publisher_on::<VelocitySetpoint>(TOPIC_COMMAND)?;
    let session = client(run, LinkRole::Vehicle(u32::from(id)))?;
    let keys = MissionKeys::new(&run.mission)?;
    let mut link = SwarmLink::open(&session, &keys, id, run.vehicles, &world)?;
    // Progress for any ground station, as the graph's map manager publishes it.
    let status = WirePublisher::<scoutflow_transport::VehicleStatus>::declare(
        &session,
        &keys.status(u32::from(id)),
    )?;
    let cell_area = scoutflow_map::CELL_SIZE_M * scoutflow_map::CELL_SIZE_M;
    let mut orders = Orders::declare(&session, &keys)?;
    let mut phase = if run.hold {
        Phase::Waiting
    } else {
        Phase::Flying
    };
    let mut inbound = Vec::new();
    let mut outbox = Vec::new();
    let (mut skipped_poses, mut reported_behind) = (0u64, 0u64);
    let mut neighbours = NeighbourSample::default();
    while !stop.requested() {
        let Some(mut pose) = poses.recv_timeout(Duration::from_millis(200))? else {
            continue;
        };
        // Behind (a busy machine): act on the newest pose, not on a backlog (counted).
        while let Some(newer) = poses.try_recv()? {
            pose = newer;
            skipped_poses += 1;
        }
        let overflowed: u64 = link.overflowed().iter().sum();
        if skipped_poses + overflowed > reported_behind && pose.seq.is_multiple_of(100) {
            tracing::warn!(
                vehicle = id,
                skipped_poses,
                overflowed,
                "fell behind: acted on the newest pose, dropped the oldest swarm messages"
            );
            reported_behind = skipped_poses + overflowed;
        }
        while let Some(nb) = near.try_recv()? {
            neighbours = nb;
        }
        let sensed: Vec<Sensed> = if neighbours.seq == pose.seq {
            neighbours
                .entries()
                .map(|(v, rel)| Sensed {
                    vehicle: u16::try_from(v).unwrap_or(u16::MAX),
                    rel,
                })
                .collect()
        } else {
            Vec::new()
        };
        inbound.clear();
        link.poll(Duration::ZERO, &mut inbound)?;
        for item in &inbound {
            match item {
                Inbound::Message(msg) => {
                    if let Err(e) = vehicle.receive(msg) {
                        tracing::debug!(error = %e, "swarm message refused");
                    }
                }
                Inbound::Lost(v) => vehicle.lose(*v, None),
                Inbound::Joined(_) => {}
            }
        }
        for order in orders.poll()? {
            let next = phase.after(order);
            if next != phase {
                tracing::info!(vehicle = id, ?order, "mission order");
            }
            phase = next;
        }
        let meas = Measurement {
            time_s: pose.time_s,
            pose_estimate: pose.pose(),
            vel: pose.velocity(),
        };
        outbox.clear();
        let command = if phase == Phase::Flying {
            vehicle.step(pose.seq, &meas, &sensed, &mut outbox)?.command
        } else {
            // Waiting or aborted: hover where it is (zero velocity keeps the autopilot's
            // offboard link alive, so it does not land the vehicle).
            scoutflow_msg::BodyVelocity::default()
        };
        commands.send(VelocitySetpoint::new(
            pose.time_s,
            u32::from(id),
            pose.seq,
            command,
        ))?;
        for msg in &outbox {
            link.send(msg, pose.seq)?;
        }
        if pose.seq.is_multiple_of(10) {
            link.publish_map(vehicle.map_manager())?;
        }
        if pose.seq.is_multiple_of(10) {
            let mode = vehicle.map_manager().task().mode();
            let mut s = crate::hosts::vehicle_status(
                pose.time_s,
                u32::from(id),
                pose.pose(),
                vehicle.map_manager(),
                mode,
                None,
                cell_area,
                if phase == Phase::Flying {
                    vehicle.last_rays()
                } else {
                    &[]
                },
            );
            match phase {
                Phase::Waiting => s.mode = VehicleMode::Waiting,
                Phase::Aborted => s.mode = VehicleMode::Aborted,
                Phase::Flying => {}
            }
            status.send(&s)?;
        }
    }
    Ok(())
}
