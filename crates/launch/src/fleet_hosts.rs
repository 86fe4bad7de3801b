//! The launched fleet's nodes (a graph with a `fleet:` section, `dataflow-fleet.yaml`):
//!
//! - the **fleet simulator** ([`fleet_simulator`]) runs the swarm's world, the very
//!   [`run_fleet`] of the in-process swarm runner, with a [`RemoteFleet`] as its vehicles: each
//!   tick it sends every vehicle its [`FleetTick`] and waits for every [`FleetReport`];
//! - each **swarm vehicle** ([`swarm_vehicle`]) runs one [`SwarmVehicle`] (map manager, global
//!   planner with claims, local planner, low-level control, separation: the operators of one
//!   vehicle in one process, like a dora runtime node) and sends the others its tick's swarm
//!   messages as one [`SwarmFrame`]; before it answers tick k it takes the frames of tick k-1
//!   of the vehicles the tick names, in vehicle order, exactly as the in-process runner
//!   delivers them.
//!
//! So a launched fleet in lockstep computes, bit for bit, what `scoutflow run --vehicles N`
//! computes: `tests/fleet_launch.rs` compares their traces byte for byte. Every vehicle greets
//! the others until it has heard each one (Zenoh may drop a put for a subscriber it has not yet
//! learnt of), and the simulator starts the first tick only when every vehicle said it heard
//! all of its peers. Reports (to the simulator, beside the router) are never dropped under
//! congestion (a blocking publisher); ticks and frames, which go to vehicles that may vanish,
//! are dropped rather than wait (Zenoh's router would otherwise stall every route for a dead
//! link's `wait_before_close`, seconds, and close the transports of the living). A vehicle
//! that does not answer a tick within [`SILENT_LOST`] is lost: landed, its rooms to the others.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use scoutflow_graph::{ClockMode, Graph, Node, NodeConfig, Operator};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_runner::{
    Fleet, Flight, Sensed, StuckReason, SwarmConfig, SwarmError, SwarmMessage, SwarmSetup,
    SwarmVehicle, VehicleReport, VehicleTick, run_fleet,
};
use scoutflow_simulator::Measurement;
use scoutflow_transport::fleet::{FleetReport, FleetTick, FlightWire, SwarmFrame, SwarmItem};
use scoutflow_transport::swarm::{MapShape, check_claim, check_delta, check_pose};
use scoutflow_transport::{MissionKeys, WirePublisher, WireSubscriber, ZenohSession};

use crate::Shutdown;
use crate::hosts::{CONNECT_TIMEOUT, TICK_TIMEOUT, mission_config};
use crate::journal::{Entry as JournalEntry, Journal, journal_path};
use crate::ports::{client_options, zenoh_key};
use crate::swarm_link::{item_of, map_shape, message_of};

/// How often a vehicle greets its peers (and tells the simulator it is ready) before the first
/// tick.
const HELLO_EVERY: Duration = Duration::from_millis(200);
/// How long a vehicle waits for a peer's frame, or the simulator for a vehicle's report, before
/// it asks again (Zenoh drops a put under congestion: a fleet of 32 greeting each other lost
/// its first tick).
const ASK_AGAIN: Duration = Duration::from_millis(300);
/// Wall time after which a vehicle that has not answered a tick is lost (its host or its link
/// gone): the world lands it and gives its rooms to the others, as for a killed vehicle.
pub const SILENT_LOST: Duration = Duration::from_secs(5);

/// One vehicle of a fleet graph: its node and its vehicle number.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    /// The swarm-vehicle node.
    pub node: String,
    /// Its machine's vehicle number (its index in the swarm).
    pub vehicle: u16,
}

/// The swarm mission of a fleet graph and its vehicles in vehicle order: every swarm-vehicle
/// node, whose machines' vehicle numbers must be 0 .. N-1.
pub fn fleet_of(graph: &Graph) -> anyhow::Result<(SwarmConfig, Vec<Member>)> {
    let mut members = Vec::new();
    for n in graph.nodes_of(Operator::SwarmVehicle) {
        let v = graph
            .machine(&n.machine)
            .and_then(|m| m.vehicle)
            .ok_or_else(|| anyhow!("node {}: machine {} has no vehicle number", n.id, n.machine))?;
        members.push(Member {
            node: n.id.clone(),
            vehicle: u16::try_from(v).map_err(|_| anyhow!("vehicle number {v} is too large"))?,
        });
    }
    members.sort_by_key(|m| m.vehicle);
    for (i, m) in members.iter().enumerate() {
        if usize::from(m.vehicle) != i {
            bail!(
                "the fleet's swarm-vehicle nodes must run on vehicles 0 to {} (one each); node {} \
                 runs on vehicle {}",
                members.len().saturating_sub(1),
                m.node,
                m.vehicle
            );
        }
    }
    if members.is_empty() {
        bail!("the graph has no swarm-vehicle node");
    }
    let cfg = SwarmConfig::new(mission_config(graph)?, members.len());
    Ok((cfg, members))
}

/// A fingerprint of what every vehicle of a fleet must agree on with the simulator: the map,
/// the vehicle model, the pose noise (it sets the conservative belief), the world model, the
/// limits, the map manager's and the global planner's settings, the tick (FNV-1a of their
/// `Debug` text; the seed and the time limit are the simulator's alone). A vehicle launched
/// with other overrides than the ground's (`--pose noisy` on one host only) is refused by name.
pub fn fingerprint(cfg: &SwarmConfig, clock: ClockMode) -> u64 {
    let m = &cfg.mission;
    let text = format!(
        "{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{}|{clock}",
        m.map,
        m.model,
        m.noise,
        m.world,
        m.limits,
        m.map_manager,
        m.global_planner,
        m.dt_s,
        m.goal,
        cfg.share_every_ticks
    );
    text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn tick_key(mission: &str, simulator: &str, vehicle_node: &str) -> String {
    format!("{}/{vehicle_node}", zenoh_key(mission, simulator, "tick"))
}

fn open_session(graph: &Graph) -> anyhow::Result<ZenohSession> {
    let opts = client_options(graph);
    opts.open()
        .with_context(|| format!("joining Zenoh at {:?}", opts.connect))
}

fn tick_to_wire(t: &VehicleTick) -> FleetTick {
    FleetTick {
        vehicle: t.vehicle,
        tick: t.tick,
        deliver_from: t.deliver_from,
        lose: t.lose.clone(),
        fly: t.fly.as_ref().map(|f| FlightWire {
            time_s: f.meas.time_s,
            pose: [
                f.meas.pose_estimate.x_m,
                f.meas.pose_estimate.y_m,
                f.meas.pose_estimate.yaw_rad,
            ],
            vel: [
                f.meas.vel.vx_mps,
                f.meas.vel.vy_mps,
                f.meas.vel.yaw_rate_radps,
            ],
            sensed: f.sensed.iter().map(|s| (s.vehicle, s.rel)).collect(),
        }),
        end: None,
    }
}

fn tick_from_wire(t: &FleetTick) -> VehicleTick {
    VehicleTick {
        vehicle: t.vehicle,
        tick: t.tick,
        deliver_from: t.deliver_from,
        lose: t.lose.clone(),
        fly: t.fly.as_ref().map(|f| Flight {
            meas: Measurement {
                time_s: f.time_s,
                pose_estimate: Pose2::new(f.pose[0], f.pose[1], f.pose[2]),
                vel: BodyVelocity::new(f.vel[0], f.vel[1], f.vel[2]),
            },
            sensed: f
                .sensed
                .iter()
                .map(|&(vehicle, rel)| Sensed { vehicle, rel })
                .collect(),
        }),
    }
}

fn report_to_wire(vehicle: u16, tick: u64, r: &VehicleReport) -> FleetReport {
    FleetReport {
        vehicle,
        tick,
        flew: r.flew,
        command: [r.command.vx_mps, r.command.vy_mps, r.command.yaw_rate_radps],
        searched_now: r.searched_now.and_then(|x| u16::try_from(x).ok()),
        searched: r.searched.clone(),
        mode: r.mode,
        nothing_to_do: r.nothing_to_do,
        left: r.left.iter().map(|l| l.map_or(0, |s| s.code())).collect(),
        delta_bytes: u32::try_from(r.delta_bytes).unwrap_or(u32::MAX),
        deltas: u16::try_from(r.deltas).unwrap_or(u16::MAX),
        config: 0,
    }
}

fn report_from_wire(r: &FleetReport, rooms: usize, clearance_m: f64) -> VehicleReport {
    let mut searched = r.searched.clone();
    searched.resize(rooms, false);
    VehicleReport {
        flew: r.flew,
        command: BodyVelocity::new(r.command[0], r.command[1], r.command[2]),
        searched_now: r.searched_now.map(usize::from).filter(|&x| x < rooms),
        searched,
        mode: r.mode,
        nothing_to_do: r.nothing_to_do,
        left: (0..rooms)
            .map(|i| {
                r.left
                    .get(i)
                    .and_then(|&c| StuckReason::from_code(c, clearance_m))
            })
            .collect(),
        delta_bytes: r.delta_bytes as usize,
        deltas: usize::from(r.deltas),
    }
}

/// The vehicles of a launched fleet, as [`run_fleet`] sees them: nodes reached over Zenoh.
pub struct RemoteFleet<'a> {
    members: Vec<Member>,
    ticks: Vec<WirePublisher<FleetTick>>,
    reports: WireSubscriber<FleetReport>,
    report_keys: Vec<String>,
    rooms: usize,
    clearance_m: f64,
    shutdown: &'a Shutdown,
}

impl Fleet for RemoteFleet<'_> {
    fn tick(&mut self, ticks: &[VehicleTick]) -> Result<Vec<Option<VehicleReport>>, SwarmError> {
        let fail = |e: anyhow::Error| SwarmError::Fleet(format!("{e:#}"));
        let Some(first) = ticks.first() else {
            return Ok(Vec::new());
        };
        let tick = first.tick;
        // Where each vehicle's report goes in the answer.
        let mut slot: Vec<Option<usize>> = vec![None; self.members.len()];
        for (k, t) in ticks.iter().enumerate() {
            let v = usize::from(t.vehicle);
            self.ticks
                .get(v)
                .ok_or_else(|| SwarmError::Fleet(format!("no vehicle {v}")))?
                .send(&tick_to_wire(t))
                .map_err(|e| fail(e.into()))?;
            slot[v] = Some(k);
        }
        let mut got: Vec<Option<VehicleReport>> = vec![None; ticks.len()];
        let mut missing = ticks.len();
        // The first tick plans every vehicle's first transit: it may take long on a loaded
        // machine, so it gets the patience of the start-up.
        let patience = if tick == 0 {
            CONNECT_TIMEOUT
        } else {
            SILENT_LOST
        };
        let deadline = Instant::now() + patience;
        let mut asked = Instant::now();
        while missing > 0 {
            // A tick or its answer lost on the way: send the tick again to the silent.
            if asked.elapsed() >= ASK_AGAIN {
                asked = Instant::now();
                for (t, g) in ticks.iter().zip(&got) {
                    if g.is_none()
                        && let Some(p) = self.ticks.get(usize::from(t.vehicle))
                    {
                        p.send(&tick_to_wire(t)).map_err(|e| fail(e.into()))?;
                    }
                }
            }
            if self.shutdown.requested() {
                return Err(SwarmError::Fleet("stop requested".into()));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                let names: Vec<&str> = ticks
                    .iter()
                    .zip(&got)
                    .filter(|(_, g)| g.is_none())
                    .map(|(t, _)| self.members[usize::from(t.vehicle)].node.as_str())
                    .collect();
                eprintln!(
                    "fleet: no answer to tick {tick} from {} within {} s: lost (landed; its rooms \
                     go to the others)",
                    names.join(", "),
                    patience.as_secs()
                );
                break;
            }
            let Some((key, r)) = self
                .reports
                .recv_timeout(left.min(ASK_AGAIN))
                .map_err(|e| fail(e.into()))?
            else {
                continue;
            };
            let v = usize::from(r.vehicle);
            if r.tick != tick || self.report_keys.get(v) != Some(&key) {
                continue; // a greeting, a late answer, or a report on another's key
            }
            if let Some(k) = slot[v]
                && got[k].is_none()
            {
                got[k] = Some(report_from_wire(&r, self.rooms, self.clearance_m));
                missing -= 1;
            }
        }
        Ok(got)
    }

    fn new_round(&mut self, _alive: &[bool]) -> Result<(), SwarmError> {
        Err(SwarmError::Fleet(
            "a launched fleet flies one round (a patrol runs in process: scoutflow run)".into(),
        ))
    }
}

/// The vehicles of a launched fleet on the wall clock: each tick goes out to every vehicle and
/// lasts `dt` of wall time; each vehicle flies its newest answer (an answer that comes late is
/// flown from when it comes, its events counted then); a vehicle unheard for
/// [`scoutflow_simulator::OFFBOARD_LOSS_S`] is held by its autopilot (no velocity), one unheard
/// for [`SILENT_LOST`] is lost. Nothing waits for anything: what a vehicle has heard when it decides depends on the
/// network, as in `scoutflow swarm`.
pub struct RealtimeFleet<'a> {
    remote: RemoteFleet<'a>,
    dt: Duration,
    start: Option<Instant>,
    /// Per vehicle: its newest answer, the tick it answered, when it was heard, the rooms it
    /// reported searched not yet passed on, its map-delta bytes and deltas not yet counted.
    last: Vec<Option<VehicleReport>>,
    newest: Vec<Option<u64>>,
    heard: Vec<Instant>,
    searched: Vec<std::collections::VecDeque<usize>>,
    shared: Vec<(usize, usize)>,
    /// Ticks flown; ticks that began after their wall-clock slot had ended; answers not there
    /// by the end of their tick.
    ticks_flown: u64,
    late: u64,
    stale: u64,
    /// The first tick it flies (after a replay, the tick reached): the wall clock starts there.
    first_tick: u64,
}

impl<'a> RealtimeFleet<'a> {
    fn new(remote: RemoteFleet<'a>, dt: Duration) -> Self {
        let n = remote.members.len();
        Self {
            remote,
            dt,
            start: None,
            last: vec![None; n],
            newest: vec![None; n],
            heard: vec![Instant::now(); n],
            searched: vec![std::collections::VecDeque::new(); n],
            shared: vec![(0, 0); n],
            ticks_flown: 0,
            late: 0,
            stale: 0,
            first_tick: 0,
        }
    }

    /// Takes one answer from `key`.
    fn take(&mut self, key: &str, r: &FleetReport) {
        let v = usize::from(r.vehicle);
        if r.tick == SwarmFrame::HELLO
            || self.remote.report_keys.get(v).map(String::as_str) != Some(key)
        {
            return;
        }
        if self.newest[v].is_some_and(|t| r.tick <= t) {
            return; // an answer already taken, sent again
        }
        self.newest[v] = Some(r.tick);
        self.heard[v] = Instant::now();
        let rep = report_from_wire(r, self.remote.rooms, self.remote.clearance_m);
        if let Some(room) = rep.searched_now {
            self.searched[v].push_back(room);
        }
        self.shared[v].0 += rep.delta_bytes;
        self.shared[v].1 += rep.deltas;
        self.last[v] = Some(rep);
    }
}

impl Fleet for RealtimeFleet<'_> {
    fn tick(&mut self, ticks: &[VehicleTick]) -> Result<Vec<Option<VehicleReport>>, SwarmError> {
        let fail = |e: anyhow::Error| SwarmError::Fleet(format!("{e:#}"));
        let Some(first) = ticks.first() else {
            return Ok(Vec::new());
        };
        let tick = first.tick;
        let first_tick = self.first_tick;
        let start = *self.start.get_or_insert_with(Instant::now);
        let slot = |k: u64| start + self.dt.mul_f64(k.saturating_sub(first_tick) as f64);
        if Instant::now() > slot(tick + 1) {
            self.late += 1;
        }
        self.ticks_flown += 1;
        for t in ticks {
            let v = usize::from(t.vehicle);
            self.remote
                .ticks
                .get(v)
                .ok_or_else(|| SwarmError::Fleet(format!("no vehicle {v}")))?
                .send(&tick_to_wire(t))
                .map_err(|e| fail(e.into()))?;
        }
        let deadline = slot(tick + 1);
        loop {
            if self.remote.shutdown.requested() {
                return Err(SwarmError::Fleet("stop requested".into()));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            let got = self
                .remote
                .reports
                .recv_timeout(left.min(Duration::from_millis(2)))
                .map_err(|e| fail(e.into()))?;
            if let Some((key, r)) = got {
                self.take(&key, &r);
            } else if left.is_zero() {
                break;
            }
        }
        let rooms = self.remote.rooms;
        let mut out = Vec::with_capacity(ticks.len());
        for t in ticks {
            let v = usize::from(t.vehicle);
            // The first answer plans the vehicle's first transit: it gets the patience of the
            // start-up, as in lockstep.
            let patience = if self.newest[v].is_none() {
                CONNECT_TIMEOUT
            } else {
                SILENT_LOST
            };
            if self.heard[v].elapsed() >= patience {
                eprintln!(
                    "fleet: nothing from {} for {} s (tick {tick}): lost (landed; its rooms go \
                     to the others)",
                    self.remote.members[v].node,
                    patience.as_secs()
                );
                out.push(None);
                continue;
            }
            if self.newest[v] != Some(tick) {
                self.stale += 1;
            }
            let (bytes, deltas) = std::mem::take(&mut self.shared[v]);
            // Its autopilot holds a vehicle whose commands stopped (PX4's offboard loss).
            let held =
                self.heard[v].elapsed().as_secs_f64() >= scoutflow_simulator::OFFBOARD_LOSS_S;
            let report = match &self.last[v] {
                Some(last) => VehicleReport {
                    searched_now: self.searched[v].pop_front(),
                    delta_bytes: bytes,
                    deltas,
                    command: if held {
                        BodyVelocity::new(0.0, 0.0, 0.0)
                    } else {
                        last.command
                    },
                    ..last.clone()
                },
                // Not heard yet: it hovers.
                None => VehicleReport {
                    flew: false,
                    command: BodyVelocity::new(0.0, 0.0, 0.0),
                    searched_now: None,
                    searched: vec![false; rooms],
                    mode: 0,
                    nothing_to_do: false,
                    left: vec![None; rooms],
                    delta_bytes: 0,
                    deltas: 0,
                },
            };
            out.push(Some(report));
        }
        Ok(out)
    }

    fn new_round(&mut self, _alive: &[bool]) -> Result<(), SwarmError> {
        Err(SwarmError::Fleet(
            "a launched fleet flies one round (a patrol runs in process: scoutflow run)".into(),
        ))
    }
}

/// A fleet whose answers are journaled (`RUN/journal/NODE.bin`, one entry a tick): a restarted
/// fleet simulator flies the journaled ticks again with these answers, sending nothing (the
/// same seed, so the same world, record and trace), then goes on live with `inner`.
pub struct JournaledFleet<'a> {
    inner: &'a mut dyn Fleet,
    journal: Journal,
    replay: std::collections::VecDeque<Vec<Option<FleetReport>>>,
    rooms: usize,
    clearance_m: f64,
}

impl Fleet for JournaledFleet<'_> {
    fn tick(&mut self, ticks: &[VehicleTick]) -> Result<Vec<Option<VehicleReport>>, SwarmError> {
        if let Some(reports) = self.replay.pop_front() {
            if self.replay.is_empty() {
                let tick = ticks.first().map_or(0, |t| t.tick);
                eprintln!("fleet: recovered to tick {tick} from the journal; live from the next");
            }
            return Ok(reports
                .iter()
                .map(|r| {
                    r.as_ref()
                        .map(|r| report_from_wire(r, self.rooms, self.clearance_m))
                })
                .collect());
        }
        let reports = self.inner.tick(ticks)?;
        let wire = ticks
            .iter()
            .zip(&reports)
            .map(|(t, r)| r.as_ref().map(|r| report_to_wire(t.vehicle, t.tick, r)))
            .collect();
        self.journal
            .append(&JournalEntry::Reports(wire))
            .map_err(|e| SwarmError::Fleet(format!("journal: {e:#}")))?;
        Ok(reports)
    }

    fn new_round(&mut self, alive: &[bool]) -> Result<(), SwarmError> {
        self.inner.new_round(alive)
    }
}

/// The fleet simulator node: the clock source of a fleet graph. Writes `summary.json` (a
/// `SwarmSummary`) into `run_dir` and the trace to `trace`; exit code 0 when the mission
/// completed, [`crate::EXIT_NOT_COMPLETED`] when not.
pub fn fleet_simulator(
    graph: &Graph,
    node: &Node,
    trace: Option<&Path>,
    run_dir: &Path,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let (cfg, members) = fleet_of(graph)?;
    let setup = SwarmSetup::new(&cfg)?;
    let mission = &graph.mission;
    let session = open_session(graph)?;
    let n = members.len();
    let ticks = members
        .iter()
        .map(|m| WirePublisher::declare(&session, &tick_key(mission, &node.id, &m.node)))
        .collect::<Result<Vec<_>, _>>()?;
    let reports = WireSubscriber::<FleetReport>::declare_with_capacity(
        &session,
        &zenoh_key(mission, "*", "report"),
        8 * n + 64,
    )?;
    let report_keys: Vec<String> = members
        .iter()
        .map(|m| zenoh_key(mission, &m.node, "report"))
        .collect();
    // Start when every vehicle hears all its peers and this node's ticks reach every vehicle.
    let realtime = graph.clock.mode == ClockMode::Realtime;
    let mine = fingerprint(&cfg, graph.clock.mode);
    // A restarted simulator: the fleet is assembled, mid-mission; it replays its journal.
    let (journal, journaled) = Journal::open(&journal_path(run_dir, &node.id))?;
    let replay: std::collections::VecDeque<Vec<Option<FleetReport>>> = journaled
        .into_iter()
        .filter_map(|e| match e {
            JournalEntry::Reports(r) => Some(r),
            _ => None,
        })
        .collect();
    let resumed = replay.len() as u64;
    if resumed > 0 {
        eprintln!("fleet: restarted; replaying {resumed} ticks from the journal");
    }
    // Vehicles greet only before tick 0: a restarted simulator waits for its ticks' subscribers.
    let mut ready = vec![resumed > 0; n];
    let deadline = Instant::now() + CONNECT_TIMEOUT;
    let mut said = Instant::now();
    loop {
        if shutdown.requested() {
            return Ok(crate::EXIT_INTERRUPTED);
        }
        while let Some((key, r)) = reports.recv_timeout(Duration::ZERO)? {
            let v = usize::from(r.vehicle);
            if r.tick == SwarmFrame::HELLO && report_keys.get(v) == Some(&key) {
                if r.config != mine {
                    bail!(
                        "{} flies another mission than this simulator (its settings' fingerprint \
                         {:016x}, here {mine:016x}): launch every host with the same graph and \
                         the same --pose, --map, --vehicles and --clock",
                        members[v].node,
                        r.config
                    );
                }
                ready[v] = true;
            }
        }
        let mut reached = true;
        for p in &ticks {
            reached &= p.has_subscribers()?;
        }
        if reached && ready.iter().all(|r| *r) {
            break;
        }
        let waiting: Vec<&str> = members
            .iter()
            .zip(&ready)
            .filter(|(_, r)| !**r)
            .map(|(m, _)| m.node.as_str())
            .collect();
        if Instant::now() >= deadline {
            bail!(
                "the fleet did not assemble within {} s: waiting for {} (is each vehicle's \
                 launch running and connected to {}?)",
                CONNECT_TIMEOUT.as_secs(),
                if waiting.is_empty() {
                    "the ticks' subscribers".to_string()
                } else {
                    waiting.join(", ")
                },
                graph.network.listen
            );
        }
        if said.elapsed() >= Duration::from_secs(5) {
            said = Instant::now();
            eprintln!("fleet: waiting for {}", waiting.join(", "));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    eprintln!("fleet: {n} vehicles ready; tick 0");
    let remote = RemoteFleet {
        members,
        ticks,
        reports,
        report_keys,
        rooms: graph.map.rooms.len(),
        clearance_m: cfg.mission.world.transit_clearance_m(),
        shutdown,
    };
    let mut lockstep_fleet = None;
    let mut realtime_fleet = None;
    if realtime {
        let mut r = RealtimeFleet::new(remote, Duration::from_secs_f64(cfg.mission.dt_s));
        // After a replay the wall clock goes on from the tick reached.
        r.first_tick = resumed;
        realtime_fleet = Some(r);
    } else {
        lockstep_fleet = Some(remote);
    }
    let inner: &mut dyn Fleet = match (&mut realtime_fleet, &mut lockstep_fleet) {
        (Some(r), _) => r,
        (None, Some(l)) => l,
        (None, None) => bail!("the fleet has no clock"),
    };
    let mut fleet = JournaledFleet {
        inner,
        journal,
        replay,
        rooms: graph.map.rooms.len(),
        clearance_m: cfg.mission.world.transit_clearance_m(),
    };
    let mut writer = crate::operators::create_trace(trace)?;
    let result = run_fleet(
        &cfg,
        &setup,
        &mut fleet,
        writer.as_mut().map(|w| w as &mut dyn Write),
        &mut |_| {},
    );
    drop(fleet);
    let completed = result.as_ref().is_ok_and(|s| s.completed);
    let (publishers, clock) = if let Some(r) = &realtime_fleet {
        let clock = serde_json::json!({
            "ticks": r.ticks_flown,
            "late_ticks": r.late,
            "stale_answers": r.stale,
        });
        eprintln!(
            "fleet: realtime: {} of {} ticks began late; {} answers were not there by their \
             tick's end (the vehicle's last one flown)",
            r.late, r.ticks_flown, r.stale
        );
        (&r.remote.ticks, Some(clock))
    } else if let Some(l) = &lockstep_fleet {
        (&l.ticks, None)
    } else {
        bail!("the fleet has no clock")
    };
    // The end, three times (a put may be dropped; a vehicle ends at the first it gets).
    for _ in 0..3 {
        for p in publishers {
            let _ = p.send(&FleetTick {
                vehicle: 0,
                tick: u64::MAX,
                deliver_from: 0,
                lose: Vec::new(),
                fly: None,
                end: Some(completed),
            });
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut summary = result?;
    if realtime && resumed > 0 {
        // The replayed ticks lasted dt each on the wall clock before the restart.
        summary.wall_time_s += resumed as f64 * cfg.mission.dt_s;
        summary.realtime_factor = summary.sim_time_s / summary.wall_time_s.max(1e-9);
    }
    if let Some(mut w) = writer {
        w.flush().context("writing the trace")?;
    }
    let path = run_dir.join("summary.json");
    let mut value = serde_json::to_value(&summary)?;
    if let (Some(clock), Some(obj)) = (clock, value.as_object_mut()) {
        obj.insert("realtime".into(), clock);
    }
    std::fs::write(&path, serde_json::to_string_pretty(&value)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("{}", summary.line());
    Ok(if summary.completed {
        0
    } else {
        crate::EXIT_NOT_COMPLETED
    })
}

/// What a vehicle keeps of the others' frames until it needs them: by (tick, sender).
struct Inbox {
    me: u16,
    frames: BTreeMap<(u64, u16), Vec<SwarmItem>>,
    heard: u64,
    refused: u64,
    /// The ticks whose frame a peer asked this vehicle for again.
    asked: Vec<u64>,
}

impl Inbox {
    /// Takes one frame from `key`; refused ones (wrong key, bad content) are counted.
    fn take(
        &mut self,
        key: &str,
        frame: SwarmFrame,
        peer_keys: &[(u16, String)],
        shape: &MapShape,
        size: u16,
    ) {
        let Some(&(v, _)) = peer_keys.iter().find(|(_, k)| k == key) else {
            return; // its own, or not a peer's
        };
        if frame.vehicle != v {
            self.refused += 1;
            return;
        }
        self.heard |= 1u64 << v;
        if !frame.ask.is_empty() {
            if frame.ask.contains(&self.me) && !self.asked.contains(&frame.tick) {
                self.asked.push(frame.tick);
            }
            return;
        }
        if frame.tick == SwarmFrame::HELLO {
            return;
        }
        let vk = u32::from(v);
        let mut msgs = Vec::with_capacity(frame.items.len());
        for item in frame.items {
            let ok = match &item {
                SwarmItem::Delta(d) => check_delta(d, vk, shape, size).is_ok(),
                SwarmItem::Claim(c) => check_claim(c, vk, shape.rooms(), size).is_ok(),
                SwarmItem::Pose(p) => check_pose(p, vk, size).is_ok(),
            };
            if !ok {
                self.refused += 1;
                continue;
            }
            msgs.push(item);
        }
        self.frames.insert((frame.tick, v), msgs);
    }
}

/// A swarm-vehicle node: one vehicle of a fleet graph, until the simulator ends the mission
/// (exit 0 when it completed, [`crate::EXIT_NOT_COMPLETED`] when not) or a stop is requested.
pub fn swarm_vehicle(
    graph: &Graph,
    node: &Node,
    run_dir: &Path,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let (cfg, members) = fleet_of(graph)?;
    let me = members
        .iter()
        .find(|m| m.node == node.id)
        .ok_or_else(|| anyhow!("node {} is not a swarm vehicle", node.id))?
        .vehicle;
    let size = u16::try_from(members.len()).unwrap_or(u16::MAX);
    let setup = SwarmSetup::new(&cfg)?;
    let mut vehicle: SwarmVehicle = setup.vehicle(
        &cfg,
        usize::from(me),
        LocalPlanner::scripted(cfg.mission.limits),
    )?;
    let shape = map_shape(&setup.world);
    // The transit planner's lattice and its way into every room from the start, made now, not
    // in the first tick (32 processes each making theirs on two cores took longer than a tick
    // may). A cache: nothing it computes depends on when.
    let from = setup.starts[usize::from(me)].position();
    for r in 0..graph.map.rooms.len() {
        let _ = setup.world.transit_reaches(from, r);
    }
    let mission = &graph.mission;
    let simulator = graph
        .edge_into(&node.id, "tick")
        .map(|e| e.from_node)
        .ok_or_else(|| anyhow!("node {} has no tick input", node.id))?;
    // The peers this vehicle hears: the sources of its `peers` input.
    let mut peer_keys: Vec<(u16, String)> = Vec::new();
    for e in graph.edges_into(&node.id, "peers") {
        let m = members
            .iter()
            .find(|m| m.node == e.from_node)
            .ok_or_else(|| {
                anyhow!(
                    "peers of {}: {} is not a swarm vehicle",
                    node.id,
                    e.from_node
                )
            })?;
        peer_keys.push((m.vehicle, zenoh_key(mission, &m.node, &e.output)));
    }
    let peers: u64 = peer_keys.iter().fold(0, |a, (v, _)| a | (1u64 << v));
    // In realtime nothing waits: a tick delivers whatever frames have come.
    let realtime = graph.clock.mode == ClockMode::Realtime;
    let session = open_session(graph)?;
    let ticks =
        WireSubscriber::<FleetTick>::declare(&session, &tick_key(mission, &simulator, &node.id))?;
    let frames = WireSubscriber::<SwarmFrame>::declare_with_capacity(
        &session,
        &zenoh_key(mission, "*", "swarm"),
        8 * members.len() + 64,
    )?;
    let report = WirePublisher::<FleetReport>::declare_blocking(
        &session,
        &zenoh_key(mission, &node.id, "report"),
    )?;
    let frame_out =
        WirePublisher::<SwarmFrame>::declare(&session, &zenoh_key(mission, &node.id, "swarm"))?;
    let keys = MissionKeys::new(mission)?;
    let status = WirePublisher::<scoutflow_transport::VehicleStatus>::declare(
        &session,
        &keys.status(u32::from(me)),
    )?;
    let cell_area = scoutflow_map::CELL_SIZE_M * scoutflow_map::CELL_SIZE_M;
    let mut inbox = Inbox {
        me,
        frames: BTreeMap::new(),
        heard: 0,
        refused: 0,
        asked: Vec::new(),
    };
    // Its last frames, for a peer that asks again.
    let mut sent: std::collections::VecDeque<SwarmFrame> = std::collections::VecDeque::new();
    let drain =
        |inbox: &mut Inbox, sent: &std::collections::VecDeque<SwarmFrame>| -> anyhow::Result<()> {
            while let Some((key, f)) = frames.recv_timeout(Duration::ZERO)? {
                inbox.take(&key, f, &peer_keys, &shape, size);
            }
            for k in std::mem::take(&mut inbox.asked) {
                if let Some(f) = sent.iter().find(|f| f.tick == k) {
                    frame_out.send(f)?;
                }
            }
            Ok(())
        };
    // A restarted vehicle flies its journaled ticks again, sending nothing, to be where it was
    // (belief, task, claims, its own last frames), then answers the tick it is asked again.
    let (mut journal, journaled) = Journal::open(&journal_path(run_dir, &node.id))?;
    let flown: Vec<(FleetTick, Vec<SwarmItem>)> = journaled
        .into_iter()
        .filter_map(|e| match e {
            JournalEntry::Flown(t, items) => Some((t, items)),
            _ => None,
        })
        .collect();
    let mut outbox: Vec<SwarmMessage> = Vec::new();
    let mut resume: Option<(u64, FleetReport)> = None;
    if !flown.is_empty() {
        eprintln!(
            "{}: restarted; replaying {} ticks from its journal",
            node.id,
            flown.len()
        );
        for (wire, items) in &flown {
            let t = tick_from_wire(wire);
            let (answer, frame) = fly(&mut vehicle, me, &t, items, &mut outbox)?;
            if let Some(frame) = frame {
                sent.push_back(frame);
                if sent.len() > 4 {
                    sent.pop_front();
                }
            }
            resume = Some((t.tick, report_to_wire(me, t.tick, &answer)));
        }
        if let Some((k, _)) = &resume {
            eprintln!("{}: recovered to tick {k}", node.id);
        }
    }
    // Greet the peers until the first tick; say ready once every peer was heard (a restarted
    // vehicle joins a fleet in flight: no greeting).
    let hello = SwarmFrame {
        vehicle: me,
        tick: SwarmFrame::HELLO,
        items: Vec::new(),
        ask: Vec::new(),
    };
    let deadline = Instant::now() + CONNECT_TIMEOUT;
    let mut last_hello = Instant::now() - HELLO_EVERY;
    let mut next: Option<FleetTick> = None;
    while resume.is_none() && next.is_none() {
        if shutdown.requested() {
            return Ok(crate::EXIT_INTERRUPTED);
        }
        if last_hello.elapsed() >= HELLO_EVERY {
            last_hello = Instant::now();
            frame_out.send(&hello)?;
            if inbox.heard & peers == peers && report.has_subscribers()? {
                report.send(&FleetReport {
                    vehicle: me,
                    tick: SwarmFrame::HELLO,
                    flew: false,
                    command: [0.0; 3],
                    searched_now: None,
                    searched: Vec::new(),
                    mode: 0,
                    nothing_to_do: false,
                    left: Vec::new(),
                    delta_bytes: 0,
                    deltas: 0,
                    config: fingerprint(&cfg, graph.clock.mode),
                })?;
            }
        }
        drain(&mut inbox, &sent)?;
        if let Some((_, t)) = ticks.recv_timeout(Duration::from_millis(10))? {
            next = Some(t);
            break;
        }
        if Instant::now() >= deadline {
            let unheard: Vec<String> = peer_keys
                .iter()
                .filter(|(v, _)| inbox.heard & (1u64 << v) == 0)
                .map(|(v, _)| format!("vehicle {v}"))
                .collect();
            bail!(
                "{}: no first tick within {} s (unheard peers: {})",
                node.id,
                CONNECT_TIMEOUT.as_secs(),
                if unheard.is_empty() {
                    "none".to_string()
                } else {
                    unheard.join(", ")
                }
            );
        }
    }
    loop {
        let (tick_now, answered) = match resume.take() {
            Some(r) => r,
            None => {
                let Some(next) = next.take() else {
                    bail!("{}: no tick to fly", node.id);
                };
                if let Some(completed) = next.end {
                    if inbox.refused > 0 {
                        eprintln!("{}: {} swarm messages refused", node.id, inbox.refused);
                    }
                    return Ok(if completed {
                        0
                    } else {
                        crate::EXIT_NOT_COMPLETED
                    });
                }
                let t = tick_from_wire(&next);
                if t.vehicle != me {
                    bail!(
                        "{}: a tick for vehicle {} came on its key",
                        node.id,
                        t.vehicle
                    );
                }
                if t.deliver_from & !peers != 0 {
                    bail!(
                        "{}: tick {} delivers frames of vehicles {:#b}, which are not its peers in the graph",
                        node.id,
                        t.tick,
                        t.deliver_from & !peers
                    );
                }
                // The frames of the tick before, from the vehicles the tick names, in vehicle
                // order (realtime: every frame come so far of the ticks before, by tick, then
                // sender).
                let want = t.tick.wrapping_sub(1);
                let wait_until = Instant::now() + TICK_TIMEOUT;
                let mut asked = Instant::now();
                let mut items: Vec<SwarmItem> = Vec::new();
                if realtime {
                    drain(&mut inbox, &sent)?;
                    for frame in inbox.frames.range(..(t.tick, 0)).map(|(_, m)| m) {
                        items.extend(frame.iter().cloned());
                    }
                }
                loop {
                    if realtime {
                        break;
                    }
                    drain(&mut inbox, &sent)?;
                    let missing: Vec<u16> = (0..size)
                        .filter(|v| t.deliver_from & (1u64 << v) != 0)
                        .filter(|v| !inbox.frames.contains_key(&(want, *v)))
                        .collect();
                    if missing.is_empty() {
                        break;
                    }
                    // A frame lost on the way: ask its senders for it again.
                    if asked.elapsed() >= ASK_AGAIN {
                        asked = Instant::now();
                        frame_out.send(&SwarmFrame {
                            vehicle: me,
                            tick: want,
                            items: Vec::new(),
                            ask: missing.clone(),
                        })?;
                    }
                    if shutdown.requested() {
                        return Ok(crate::EXIT_INTERRUPTED);
                    }
                    if Instant::now() >= wait_until {
                        bail!(
                            "{}: the frames of tick {want} from vehicles {missing:?} did not come within {} s",
                            node.id,
                            TICK_TIMEOUT.as_secs()
                        );
                    }
                    std::thread::sleep(Duration::from_micros(50));
                }
                for v in (0..size).filter(|v| !realtime && t.deliver_from & (1u64 << v) != 0) {
                    if let Some(frame) = inbox.frames.get(&(want, v)) {
                        items.extend(frame.iter().cloned());
                    }
                }
                // Keep what came for this tick and later (a faster peer's frame of this tick).
                inbox.frames.retain(|(k, _), _| *k >= t.tick);
                // Journaled before it is flown: a vehicle killed mid-tick flies it again.
                journal.append(&JournalEntry::Flown(next.clone(), items.clone()))?;
                let (answer, frame) = fly(&mut vehicle, me, &t, &items, &mut outbox)?;
                if let Some(frame) = frame {
                    frame_out.send(&frame)?;
                    sent.push_back(frame);
                    if sent.len() > 4 {
                        sent.pop_front();
                    }
                }
                if let Some(f) = &t.fly
                    && t.tick.is_multiple_of(10)
                {
                    let s = crate::hosts::vehicle_status(
                        f.meas.time_s,
                        u32::from(me),
                        f.meas.pose_estimate,
                        vehicle.map_manager(),
                        vehicle.map_manager().task().mode(),
                        None,
                        cell_area,
                        vehicle.last_rays(),
                    );
                    status.send(&s)?;
                }
                let answered = report_to_wire(me, t.tick, &answer);
                report.send(&answered)?;
                (t.tick, answered)
            }
        };
        let wait_until = Instant::now() + TICK_TIMEOUT;
        next = Some(loop {
            if shutdown.requested() {
                return Ok(crate::EXIT_INTERRUPTED);
            }
            if let Some((_, mut again)) = ticks.recv_timeout(Duration::from_millis(1))? {
                if realtime {
                    // Behind the clock: the newest tick come (an end is never passed over).
                    while again.end.is_none()
                        && let Some((_, newer)) = ticks.recv_timeout(Duration::ZERO)?
                    {
                        again = newer;
                    }
                    if again.tick == tick_now && again.end.is_none() {
                        continue;
                    }
                }
                if again.tick != tick_now || again.end.is_some() {
                    break again;
                }
                // The same tick again: its answer (or the tick) was lost; answer again, and
                // send the tick's frame again for a peer that may lack it.
                report.send(&answered)?;
                if let Some(f) = sent.iter().find(|f| f.tick == tick_now) {
                    frame_out.send(f)?;
                }
            }
            drain(&mut inbox, &sent)?;
            if Instant::now() >= wait_until {
                // Out of the mission (the simulator gone, or it lost this vehicle: a cut link,
                // a restart too late): a restart would not bring it back.
                eprintln!(
                    "{}: no tick after tick {tick_now} within {} s (the fleet simulator gone, or \
                     this vehicle lost to it); it leaves the mission",
                    node.id,
                    TICK_TIMEOUT.as_secs()
                );
                return Ok(crate::EXIT_NOT_COMPLETED);
            }
        });
    }
}

/// Flies tick `t` on `vehicle` (number `me`): takes the peers' swarm `items` in order, drops the
/// vehicles lost, steps; returns its report and, when it flew, the frame of what it sends the
/// others.
fn fly(
    vehicle: &mut SwarmVehicle,
    me: u16,
    t: &VehicleTick,
    items: &[SwarmItem],
    outbox: &mut Vec<SwarmMessage>,
) -> anyhow::Result<(VehicleReport, Option<SwarmFrame>)> {
    for item in items {
        if let Err(e) = vehicle.receive(&message_of(item.clone())) {
            tracing::debug!(error = %e, "swarm message refused");
        }
    }
    for &(v, at) in &t.lose {
        vehicle.lose(v, at);
    }
    let Some(f) = &t.fly else {
        return Ok((VehicleReport::of(vehicle, None, 0, 0), None));
    };
    outbox.clear();
    let step = vehicle.step(t.tick, &f.meas, &f.sensed, outbox)?;
    let (mut bytes, mut deltas) = (0, 0);
    for msg in outbox.iter() {
        if let SwarmMessage::Delta(d) = msg {
            bytes += postcard::to_allocvec(d).map_or(0, |b| b.len());
            deltas += 1;
        }
    }
    let frame = SwarmFrame {
        vehicle: me,
        tick: t.tick,
        items: outbox.iter().map(|m| item_of(m, t.tick)).collect(),
        ask: Vec::new(),
    };
    Ok((
        VehicleReport::of(vehicle, Some(&step), bytes, deltas),
        Some(frame),
    ))
}

/// The trace path of a fleet simulator node: the launcher's `--trace`, else its config's.
pub fn fleet_trace(node: &Node, over: Option<&Path>) -> Option<std::path::PathBuf> {
    over.map(Path::to_path_buf).or(match &node.config {
        NodeConfig::FleetSimulator { trace } => trace.clone(),
        _ => None,
    })
}
