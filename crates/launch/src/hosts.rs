//! The thin `main` of every operator: ports in, operator, ports out.
//!
//! Each host opens the ports its node has in the graph, waits until the consumers of its outputs
//! are connected (so that no sample of the first tick is lost), then loops: receive, call the
//! operator's state machine, send. The operators are the plain structs of `nodes/` (through the
//! shared pieces of `scoutflow_runner::parts`), so a launched mission computes exactly what the
//! in-process runner computes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use scoutflow_global_planner::{GlobalPlanner, GlobalPlannerKind};
use scoutflow_graph::{ClockMode, Graph, NodeConfig, Operator, PoseKind};
use scoutflow_local_planner::LocalInput;
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::CELL_SIZE_M;
use scoutflow_map_manager::{Completed, LocalObservation, MapManager};
use scoutflow_msg::GlobalObservation;
use scoutflow_runner::parts::{MapAction, MapSide, MapSideError, MapTick, MissionSetup, Recorder};
use scoutflow_runner::{Goal, MissionConfig, StuckReason};
use scoutflow_simulator::{SimConfig, Simulator};
use scoutflow_transport::{
    GlobalObsSample, MAX_ROOMS, MapStatusSample, MissionPhase, MissionState, ObservationSample,
    ObservationView, PlanSample, PoseSample, RoomProgress, StateQueryable, VehicleMode,
    VehicleStatus, VelocitySetpoint, WirePublisher, declare_alive,
};
use scoutflow_vehicle::{ModelKind, PoseNoise};

use crate::journal::{Entry as JournalEntry, Journal, journal_path};
use crate::ports::{Input, NodeIo, Output, wait_connected};
use crate::{EXIT_NOT_COMPLETED, Shutdown};

/// How long a node waits at start for the consumers of its outputs.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the clock source waits for an answer to one tick in lockstep mode.
pub const TICK_TIMEOUT: Duration = Duration::from_secs(20);
/// In lockstep, how long the clock source waits for an answer before it sends the tick's pose
/// again: a node restarted mid-tick missed its input, and every node answers a repeated input
/// with the outputs it gave the first time (the restarted one computes them afresh).
pub const TICK_RESEND: Duration = Duration::from_millis(500);
/// How long the map manager waits for a plan before asking again.
pub const PLAN_RETRY: Duration = Duration::from_secs(1);
/// How long the map manager asks for a plan before it gives up.
pub const PLAN_GIVE_UP: Duration = Duration::from_secs(60);
/// Least wall time between two periodic progress messages of a map manager.
pub const PROGRESS_EVERY: Duration = Duration::from_millis(50);
/// The wait of one receive in a node's loop (bounds its reaction to a stop request).
const POLL: Duration = Duration::from_millis(100);

/// The mission of a graph, as the in-process runner would fly it.
pub fn mission_config(graph: &Graph) -> anyhow::Result<MissionConfig> {
    let w = &graph.world;
    let mut cfg = MissionConfig::new(graph.map.clone());
    cfg.start = w.start;
    cfg.model = ModelKind::from_str(&w.model).map_err(|e| anyhow!("world.model: {e}"))?;
    cfg.noise = match w.pose {
        PoseKind::Clean => PoseNoise::none(),
        PoseKind::Noisy => PoseNoise::default(),
    };
    cfg.seed = w.seed;
    cfg.time_limit_s = w.time_limit_s;
    cfg.map_manager.search_threshold = w.threshold;
    cfg.world.view_radius_m = w.view_radius_m;
    cfg.dt_s = graph.clock.dt_s;
    cfg.goal = Goal::SearchAll;
    match graph.nodes.iter().find_map(|n| match &n.config {
        NodeConfig::GlobalPlanner { planner, policy } => Some((planner.clone(), policy.clone())),
        _ => None,
    }) {
        Some((kind, Some(policy))) if kind == "policy" => {
            let name = policy
                .file_stem()
                .map_or("policy".into(), |s| s.to_string_lossy().to_string());
            cfg.global_planner_name = Some(format!("policy:{name}"));
        }
        Some((kind, _)) => {
            cfg.global_planner =
                GlobalPlannerKind::from_str(&kind).map_err(|e| anyhow!("global planner: {e}"))?;
        }
        None => {}
    }
    Ok(cfg)
}

/// The local planner's configuration in the graph: search policies, transit policy, guard.
pub(crate) fn local_planner_config(graph: &Graph) -> (Vec<PathBuf>, Option<PathBuf>, bool) {
    graph
        .nodes
        .iter()
        .find_map(|n| match &n.config {
            NodeConfig::LocalPlanner {
                search_policies,
                transit_policy,
                guard,
            } => Some((search_policies.clone(), transit_policy.clone(), *guard)),
            _ => None,
        })
        .unwrap_or_default()
}

/// What a node process was started with.
#[derive(Debug, Clone)]
pub struct NodeRun {
    /// The validated graph (overrides applied).
    pub graph: Arc<Graph>,
    /// The node to run.
    pub node: String,
    /// Where the run's files go (the simulator's `summary.json`).
    pub run_dir: PathBuf,
    /// Where the simulator writes its trace, overriding the graph's `trace`.
    pub trace: Option<PathBuf>,
    /// The in-memory edges of its process group, when it runs in one.
    pub bus: Option<Arc<crate::ports::MemBus>>,
}

/// Runs the nodes of process group `group` as threads of this process, their edges to each
/// other in memory; returns when the group's work ends: the exit code of the clock source's
/// thread when the group holds it (the others are then stopped), else 0 when every thread
/// ended cleanly on a stop, 1 when one failed (the others are stopped, so that the launcher
/// restarts the group as a whole).
pub fn run_group(
    graph: &Arc<Graph>,
    group: &str,
    run_dir: &std::path::Path,
    trace: Option<PathBuf>,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let members: Vec<String> = graph
        .nodes
        .iter()
        .filter(|n| n.group.as_deref() == Some(group))
        .map(|n| n.id.clone())
        .collect();
    if members.is_empty() {
        anyhow::bail!("the graph has no process group {group:?}");
    }
    let bus = Arc::new(crate::ports::MemBus::default());
    let clock = &graph.clock.source;
    std::thread::scope(|scope| {
        let threads: Vec<_> = members
            .iter()
            .map(|id| {
                let run = NodeRun {
                    graph: Arc::clone(graph),
                    node: id.clone(),
                    run_dir: run_dir.to_path_buf(),
                    trace: if id == clock { trace.clone() } else { None },
                    bus: Some(Arc::clone(&bus)),
                };
                let stop = shutdown.clone();
                let handle =
                    std::thread::Builder::new()
                        .name(id.clone())
                        .spawn_scoped(scope, move || {
                            let r = run_node(&run, &stop);
                            if let Err(e) = &r {
                                eprintln!("node {}: {e:#}", run.node);
                            }
                            // The clock's end, or a failure, ends the group.
                            if run.node == *clock || r.is_err() {
                                stop.request();
                            }
                            r
                        });
                (id.clone(), handle)
            })
            .collect();
        let mut code = 0;
        for (id, t) in threads {
            let t = t.with_context(|| format!("starting node {id}'s thread"))?;
            match t.join() {
                Ok(Ok(c)) if id == *clock => code = c,
                Ok(Ok(_)) => {}
                Ok(Err(_)) => code = code.max(1),
                Err(_) => {
                    eprintln!("node {id}: its thread panicked");
                    code = code.max(1);
                }
            }
        }
        Ok(code)
    })
}

/// Runs one node until its work ends or a stop is requested; returns the process exit code
/// (0, or [`EXIT_NOT_COMPLETED`] from a clock source whose mission did not complete).
pub fn run_node(run: &NodeRun, shutdown: &Shutdown) -> anyhow::Result<i32> {
    let node = run
        .graph
        .node(&run.node)
        .ok_or_else(|| anyhow!("the graph has no node {:?}", run.node))?
        .clone();
    let cfg = mission_config(&run.graph)?;
    match node.operator {
        Operator::Simulator if mavlink_backend(&run.graph, &node).is_some() => {
            let backend = mavlink_backend(&run.graph, &node)
                .ok_or_else(|| anyhow!("no MAVLink backend on {}", node.machine))?;
            let trace = run.trace.clone().or(match &node.config {
                NodeConfig::Simulator { trace } => trace.clone(),
                _ => None,
            });
            crate::mavlink_host::run(
                &run.graph,
                &node.id,
                &cfg,
                &backend,
                &run.run_dir,
                trace.as_deref(),
                shutdown,
            )
        }
        Operator::Simulator => {
            let trace = run.trace.clone().or(match &node.config {
                NodeConfig::Simulator { trace } => trace.clone(),
                _ => None,
            });
            let io = NodeIo::open_in(Arc::clone(&run.graph), &node.id, false, run.bus.clone())?;
            simulator(&io, &cfg, trace.as_deref(), &run.run_dir, shutdown)
        }
        Operator::MapManager => {
            let io = NodeIo::open_in(Arc::clone(&run.graph), &node.id, true, run.bus.clone())?;
            map_manager(&io, &cfg, &run.run_dir, shutdown).map(|()| 0)
        }
        Operator::GlobalPlanner => {
            let io = NodeIo::open_in(Arc::clone(&run.graph), &node.id, false, run.bus.clone())?;
            global_planner(&io, &cfg, shutdown).map(|()| 0)
        }
        Operator::LocalPlanner => {
            let io = NodeIo::open_in(Arc::clone(&run.graph), &node.id, false, run.bus.clone())?;
            local_planner(&io, &cfg, shutdown).map(|()| 0)
        }
        Operator::LowLevelControl => {
            let io = NodeIo::open_in(Arc::clone(&run.graph), &node.id, false, run.bus.clone())?;
            let (timeout, wall_clock_commands) = match &node.config {
                NodeConfig::LowLevelControl {
                    setpoint_timeout_s,
                    backend,
                } => (
                    *setpoint_timeout_s,
                    *backend == scoutflow_graph::Backend::Simulator,
                ),
                _ => (None, true),
            };
            low_level_control(&io, &cfg, timeout, wall_clock_commands, shutdown).map(|()| 0)
        }
        Operator::FleetSimulator => {
            let trace = crate::fleet_hosts::fleet_trace(&node, run.trace.as_deref());
            crate::fleet_hosts::fleet_simulator(
                &run.graph,
                &node,
                trace.as_deref(),
                &run.run_dir,
                shutdown,
            )
        }
        Operator::SwarmVehicle => crate::fleet_hosts::swarm_vehicle(&run.graph, &node, shutdown),
        Operator::GroundStation => {
            let every = match node.config {
                NodeConfig::GroundStation { print_every_s } => print_every_s,
                _ => 10.0,
            };
            let opts = crate::ports::client_options(&run.graph);
            let session = opts
                .open()
                .with_context(|| format!("joining Zenoh at {:?}", opts.connect))?;
            crate::ground::follow(
                session,
                &opts,
                &run.graph.mission,
                every,
                None,
                shutdown,
                None,
                None,
            )
            .map(|_| 0)
        }
    }
}

fn completed_of(s: &MapStatusSample) -> Option<Completed> {
    match s.completed {
        1 => Some(Completed::Searched(s.completed_room as usize)),
        2 => Some(Completed::Arrived(s.completed_room as usize)),
        _ => None,
    }
}

/// Whether a map status ends the mission (the map manager is done, or stuck).
pub(crate) fn mission_ends(s: &MapStatusSample) -> bool {
    matches!(action_of(s), Some(MapAction::Done | MapAction::Partial))
}

/// The MAVLink backend of the low-level control on `node`'s vehicle, if it has one.
fn mavlink_backend(
    graph: &scoutflow_graph::Graph,
    node: &scoutflow_graph::Node,
) -> Option<crate::mavlink_host::Backend> {
    graph.nodes.iter().find_map(|n| match &n.config {
        NodeConfig::LowLevelControl {
            backend:
                scoutflow_graph::Backend::Mavlink {
                    address,
                    anchor,
                    link,
                },
            ..
        } if n.machine == node.machine => Some(crate::mavlink_host::Backend {
            address: address.clone(),
            anchor: anchor.clone(),
            link: (**link).clone(),
        }),
        _ => None,
    })
}

fn action_of(s: &MapStatusSample) -> Option<MapAction> {
    let r = s.action_room as usize;
    match s.action {
        1 => Some(MapAction::Search(r)),
        2 => Some(MapAction::Move(r)),
        3 => Some(MapAction::Done),
        4 => Some(MapAction::Partial),
        _ => None,
    }
}

fn status_sample(
    t: f64,
    vehicle: u32,
    seq: u64,
    tick: &MapTick,
    mm: &MapManager,
    n_rooms: usize,
    left: &[Option<StuckReason>],
) -> MapStatusSample {
    let mut s = MapStatusSample {
        time_s: t,
        pose_seq: seq,
        vehicle_id: vehicle,
        room: tick.room as u32,
        mode: tick.mode,
        n_rooms: n_rooms as u8,
        ..MapStatusSample::default()
    };
    match tick.completed {
        Some(Completed::Searched(r)) => (s.completed, s.completed_room) = (1, r as u32),
        Some(Completed::Arrived(r)) => (s.completed, s.completed_room) = (2, r as u32),
        None => {}
    }
    match tick.action {
        Some(MapAction::Search(r)) => (s.action, s.action_room) = (1, r as u32),
        Some(MapAction::Move(r)) => (s.action, s.action_room) = (2, r as u32),
        Some(MapAction::Done) => s.action = 3,
        Some(MapAction::Partial) => s.action = 4,
        None => {}
    }
    for (r, slot) in s.belief_explored.iter_mut().enumerate().take(n_rooms) {
        *slot = mm.belief().explored_count(r) as u32;
    }
    for (slot, reason) in s.left.iter_mut().zip(left) {
        *slot = reason.map_or(0, |r| r.code());
    }
    s
}

/// The rooms given up, from a map status (`clearance_m`: the world's transit clearance).
fn left_of(s: &MapStatusSample, clearance_m: f64) -> Vec<Option<StuckReason>> {
    s.left[..usize::from(s.n_rooms).min(MAX_ROOMS)]
        .iter()
        .map(|&c| StuckReason::from_code(c, clearance_m))
        .collect()
}

fn observation_sample(
    t: f64,
    vehicle: u32,
    seq: u64,
    local: &LocalObservation,
) -> ObservationSample {
    match local {
        LocalObservation::Search { kind, obs } => {
            ObservationSample::search(t, vehicle, seq, *kind, obs)
        }
        LocalObservation::Transit { obs } => ObservationSample::transit(t, vehicle, seq, obs),
        LocalObservation::Hover => ObservationSample::hover(t, vehicle, seq),
    }
}

/// The simulator node: the clock source. Writes `summary.json` into `run_dir`.
/// The answer to tick `k` on `input`, sending the tick's pose again (`resend`) each
/// [`TICK_RESEND`] without one, until `deadline`.
fn recv_resending<T: TickAnswer>(
    input: &mut Input<T>,
    deadline: Instant,
    shutdown: &Shutdown,
    k: u64,
    resend: &dyn Fn() -> anyhow::Result<()>,
) -> anyhow::Result<Option<T>> {
    loop {
        let slice = (Instant::now() + TICK_RESEND).min(deadline);
        if let Some(v) = input.recv_until(slice, shutdown, |v| v.tick() == k)? {
            return Ok(Some(v));
        }
        if shutdown.requested() || Instant::now() >= deadline {
            return Ok(None);
        }
        resend()?;
    }
}

/// A sample that answers one lockstep tick.
trait TickAnswer: scoutflow_transport::PortPayload {
    /// The tick it answers.
    fn tick(&self) -> u64;
}

impl TickAnswer for MapStatusSample {
    fn tick(&self) -> u64 {
        self.pose_seq
    }
}

impl TickAnswer for VelocitySetpoint {
    fn tick(&self) -> u64 {
        self.pose_seq
    }
}

fn simulator(
    io: &NodeIo,
    cfg: &MissionConfig,
    trace: Option<&Path>,
    run_dir: &Path,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let graph = io.graph();
    let setup = MissionSetup::new(cfg)?;
    let sim_cfg = SimConfig {
        model: cfg.model,
        dt_s: cfg.dt_s,
        noise: cfg.noise,
    };
    let mut sim = Simulator::new(setup.world.clone(), sim_cfg, &[setup.start_pose], cfg.seed);
    let (search, transit, guard) = local_planner_config(graph);
    // The local planner runs in its own node; this copy only names the stack as flown.
    let (mut named, planner_name) =
        crate::policies::planner(&search, transit.as_deref(), cfg.limits)?;
    if guard {
        named.set_guard(Some(scoutflow_local_planner::guard::GuardConfig::default()));
    }
    let planner_name = if guard {
        format!("{planner_name}+guard")
    } else {
        planner_name
    };
    let mut inference_errors = 0u32;
    let pose_out: Output<PoseSample> = io.output("pose")?;
    let mut cmd_in: Input<VelocitySetpoint> = io.input("command")?;
    let mut status_in: Input<MapStatusSample> = io.input("status")?;
    wait_connected(
        &io.node().id,
        &[("pose", &|| pose_out.connected())],
        CONNECT_TIMEOUT,
        shutdown,
    )?;
    // The mission's wall time starts when the loop is connected (start-up is reported apart).
    let wall = Instant::now();
    let mut writer = match trace {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            Some(BufWriter::new(
                File::create(path).with_context(|| format!("creating {}", path.display()))?,
            ))
        }
        None => None,
    };
    let mut rec = Recorder::new(
        cfg,
        &setup,
        &planner_name,
        writer.as_mut().map(|w| w as &mut dyn Write),
    )?;
    let vehicle = io.vehicle().unwrap_or(0);
    let lockstep = graph.clock.mode == ClockMode::Lockstep;
    let clearance_m = cfg.world.transit_clearance_m();
    let dt = Duration::from_secs_f64(cfg.dt_s);
    let start = Instant::now();
    let mut status = MapStatusSample::default();
    let mut command = VelocitySetpoint::default();
    let mut interrupted = false;
    let mut loop_us: Vec<f64> = Vec::new();
    tracing::info!(
        "simulator: {} ({}), {} clock",
        cfg.map.name,
        cfg.model,
        graph.clock.mode
    );
    'mission: loop {
        if shutdown.requested() {
            interrupted = true;
            break;
        }
        if !rec.begin_tick(&sim) {
            break;
        }
        let Some(m) = sim.measure(0) else { break };
        let t = sim.time_s();
        let k = rec.tick();
        let sent = Instant::now();
        let pose_sample = PoseSample::new(t, vehicle, k, m.pose_estimate, m.vel);
        pose_out.send(&pose_sample)?;
        if lockstep {
            let deadline = Instant::now() + TICK_TIMEOUT;
            let resend = || -> anyhow::Result<()> {
                tracing::warn!(
                    "lockstep: no answer to tick {k} in {} ms; sending its pose again",
                    TICK_RESEND.as_millis()
                );
                pose_out.send(&pose_sample)?;
                Ok(())
            };
            let Some(s) = recv_resending(&mut status_in, deadline, shutdown, k, &resend)? else {
                if shutdown.requested() {
                    interrupted = true;
                    break;
                }
                bail!("lockstep: the map manager did not answer tick {k} (t = {t:.2} s)");
            };
            s.check()
                .map_err(|e| anyhow!("map status of tick {k}: {e}"))?;
            status = s;
            if rec.map_events(
                t,
                completed_of(&status),
                action_of(&status),
                &left_of(&status, clearance_m),
            )? {
                break;
            }
            let deadline = Instant::now() + TICK_TIMEOUT;
            let Some(c) = recv_resending(&mut cmd_in, deadline, shutdown, k, &resend)? else {
                if shutdown.requested() {
                    interrupted = true;
                    break;
                }
                bail!("lockstep: low-level control did not answer tick {k} (t = {t:.2} s)");
            };
            loop_us.push(sent.elapsed().as_secs_f64() * 1e6);
            command = c;
            inference_errors = inference_errors.max(c.inference_errors);
        } else {
            // Real time: the tick lasts dt of wall time; take what arrives meanwhile.
            let deadline = start + dt.mul_f64((k + 1) as f64);
            while Instant::now() < deadline {
                let left = deadline.saturating_duration_since(Instant::now());
                if let Some(s) = status_in.recv_timeout(left.min(Duration::from_millis(2)))?
                    && s.check().is_ok()
                {
                    status = s;
                    if rec.map_events(
                        s.time_s,
                        completed_of(&s),
                        action_of(&s),
                        &left_of(&s, clearance_m),
                    )? {
                        break 'mission;
                    }
                }
                while let Some(c) = cmd_in.recv_timeout(Duration::ZERO)? {
                    command = c;
                    inference_errors = inference_errors.max(c.inference_errors);
                }
            }
        }
        rec.sample(
            &sim,
            &m.pose_estimate,
            &command.velocity(),
            status.room as usize,
            status.mode,
        )?;
        let collided = sim.step(&[command.velocity()]);
        if rec.after_step(&sim, &collided)? {
            break;
        }
    }
    rec.set_stack(&named.stack_name(), u64::from(inference_errors));
    let mut summary = rec.finish(&sim, &status.belief())?;
    drop(writer);
    summary.wall_time_s = wall.elapsed().as_secs_f64();
    summary.realtime_factor = summary.sim_time_s / summary.wall_time_s.max(1e-9);
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let path = run_dir.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let stats = LoopStats::of(&mut loop_us, summary.sim_time_s, summary.wall_time_s);
    let path = run_dir.join("loop.json");
    std::fs::write(&path, serde_json::to_string_pretty(&stats)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("{}", summary.line());
    if let (Some(p50), Some(p99)) = (stats.pose_to_command_p50_us, stats.pose_to_command_p99_us) {
        println!(
            "simulator: pose to command through the graph: p50 {p50:.0} us, p99 {p99:.0} us over {} ticks",
            stats.ticks
        );
    }
    if interrupted {
        println!("simulator: interrupted at t = {:.1} s", summary.sim_time_s);
        return Ok(crate::EXIT_INTERRUPTED);
    }
    Ok(if summary.completed {
        0
    } else {
        EXIT_NOT_COMPLETED
    })
}

/// Timing of the loop as the clock source saw it (lockstep: from sending pose k to receiving
/// command k, through every node of the loop).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct LoopStats {
    /// Ticks measured.
    pub ticks: usize,
    /// Median pose-to-command time, microseconds.
    pub pose_to_command_p50_us: Option<f64>,
    /// 99th percentile, microseconds.
    pub pose_to_command_p99_us: Option<f64>,
    /// Largest, microseconds.
    pub pose_to_command_max_us: Option<f64>,
    /// Simulated seconds per wall second of the mission loop (start-up excluded).
    pub sim_per_wall: f64,
    /// Peak resident memory of the clock source's process at the end, kibibytes.
    pub peak_rss_kib: Option<u64>,
}

impl LoopStats {
    fn of(us: &mut [f64], sim_s: f64, wall_s: f64) -> Self {
        us.sort_by(f64::total_cmp);
        let q = |f: f64| -> Option<f64> {
            if us.is_empty() {
                return None;
            }
            let i = ((us.len() - 1) as f64 * f).round() as usize;
            us.get(i).copied()
        };
        Self {
            ticks: us.len(),
            pose_to_command_p50_us: q(0.5),
            pose_to_command_p99_us: q(0.99),
            pose_to_command_max_us: us.last().copied(),
            sim_per_wall: sim_s / wall_s.max(1e-9),
            peak_rss_kib: crate::supervisor::peak_rss_kib(std::process::id()),
        }
    }
}

/// Why the map manager got no plan.
#[derive(Debug, thiserror::Error)]
enum PlanError {
    #[error("the map has more rooms than a launched graph carries ({MAX_ROOMS})")]
    TooManyRooms,
    #[error("no plan came for request {0} within {1:.0} s")]
    NoPlan(u64, f64),
    #[error("stopped while waiting for a plan")]
    Stopped,
    #[error("{0}")]
    Transport(String),
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn vehicle_status(
    t: f64,
    vehicle: u32,
    est: scoutflow_msg::Pose2,
    mm: &MapManager,
    mode: u8,
    ended: Option<MapAction>,
    cell_area: f64,
    rays_m: &[f32],
) -> VehicleStatus {
    let obs = mm.global_observation();
    let world_rooms = obs.searched.len();
    VehicleStatus {
        vehicle_id: vehicle,
        time_s: t,
        pose: est,
        mode: match (ended, mode) {
            (Some(MapAction::Done | MapAction::Partial), _) => VehicleMode::Done,
            (_, 1) => VehicleMode::Searching,
            (_, 2) => VehicleMode::Transit,
            _ => VehicleMode::Idle,
        },
        room: Some(obs.location as u32),
        rooms: (0..world_rooms)
            .map(|r| RoomProgress {
                room: r as u32,
                explored_m2: mm.belief().explored_count(r) as f64 * cell_area,
                total_m2: (mm.belief().explored_count(r) + mm.belief().unexplored_count(r)) as f64
                    * cell_area,
                searched: obs.searched[r],
            })
            .collect(),
        rays_m: rays_m.to_vec(),
    }
}

/// The map manager node: pose in; observation, status and progress out; asks the global
/// planner over its `global`/`plan` ports.
fn map_manager(
    io: &NodeIo,
    cfg: &MissionConfig,
    run_dir: &Path,
    shutdown: &Shutdown,
) -> anyhow::Result<()> {
    let setup = MissionSetup::new(cfg)?;
    let n_rooms = cfg.map.rooms.len();
    let vehicle = io.vehicle().unwrap_or(0);
    let mut side = MapSide::new(
        setup.world.clone(),
        cfg.map_manager_config(),
        setup.start_room,
        Goal::SearchAll,
    );
    let mut pose_in: Input<PoseSample> = io.input("pose")?;
    let mut plan_in: Input<PlanSample> = io.input("plan")?;
    let obs_out: Output<ObservationSample> = io.output("observation")?;
    let global_out: Output<GlobalObsSample> = io.output("global")?;
    let status_out: Output<MapStatusSample> = io.output("status")?;
    let keys = io.keys()?;
    let session = io
        .session()
        .ok_or_else(|| anyhow!("map manager without a Zenoh session"))?;
    let progress = if io.node().outputs.iter().any(|o| o == "progress") {
        Some(WirePublisher::<VehicleStatus>::declare(
            session,
            &keys.status(vehicle),
        )?)
    } else {
        None
    };
    let mut state = MissionState {
        mission: io.graph().mission.clone(),
        time_s: 0.0,
        phase: MissionPhase::Starting,
        searched: vec![false; n_rooms],
        vehicles: vec![vehicle],
    };
    let queryable = StateQueryable::declare(session, &keys.state(), state.clone())?;
    let _alive = declare_alive(session, &keys, vehicle)?;
    wait_connected(
        &io.node().id,
        &[
            ("observation", &|| obs_out.connected()),
            ("global", &|| global_out.connected()),
            ("status", &|| status_out.connected()),
        ],
        CONNECT_TIMEOUT,
        shutdown,
    )?;
    let mut seq = 0u64;
    let mut ended = None;
    // Periodic progress: once a simulated second, and at most every PROGRESS_EVERY of wall time
    // (in lockstep a simulated second can last 1 ms; events always go out at once).
    let mut last_progress: Option<Instant> = None;
    // The last tick's outputs: a pose sent again (a node downstream restarted) gets them again.
    let mut answered: Option<(u64, ObservationSample, MapStatusSample)> = None;
    // The journal of its inputs: a restarted map manager replays it, without sending anything,
    // to be where it was (crate::journal); then it goes on live.
    let (mut journal, journaled) = Journal::open(&journal_path(run_dir, &io.node().id))?;
    let mut replay: std::collections::VecDeque<PoseSample> = journaled
        .iter()
        .filter_map(|e| match e {
            JournalEntry::Pose(p) => Some(*p),
            JournalEntry::Plan(_) => None,
        })
        .collect();
    let mut plans: std::collections::VecDeque<Option<usize>> = journaled
        .iter()
        .filter_map(|e| match e {
            JournalEntry::Plan(p) => Some(p.map(|r| r as usize)),
            JournalEntry::Pose(_) => None,
        })
        .collect();
    let recovering = !replay.is_empty();
    if recovering {
        tracing::info!(
            "map manager: restarted; replaying {} ticks and {} plans from its journal",
            replay.len(),
            plans.len()
        );
    }
    while !shutdown.requested() {
        let (pose, live) = match replay.pop_front() {
            Some(p) => (p, false),
            None => match pose_in.recv_timeout(POLL)? {
                Some(p) => (p, true),
                None => continue,
            },
        };
        let (k, t) = (pose.seq, pose.time_s);
        if live
            && let Some((seq, obs, status)) = &answered
            && *seq == k
        {
            obs_out.send(obs)?;
            status_out.send(status)?;
            continue;
        }
        if live {
            journal.append(&JournalEntry::Pose(pose))?;
        }
        let mut decide = |obs: &GlobalObservation| -> Result<Option<usize>, PlanError> {
            seq += 1;
            if let Some(d) = plans.pop_front() {
                return Ok(d);
            }
            let req = GlobalObsSample::new(seq, t, vehicle, obs).ok_or(PlanError::TooManyRooms)?;
            let give_up = Instant::now() + PLAN_GIVE_UP;
            loop {
                global_out
                    .send(&req)
                    .map_err(|e| PlanError::Transport(e.to_string()))?;
                let got = plan_in
                    .recv_until(Instant::now() + PLAN_RETRY, shutdown, |p| {
                        p.seq == seq && p.vehicle_id == vehicle
                    })
                    .map_err(|e| PlanError::Transport(e.to_string()))?;
                if let Some(plan) = got {
                    let d = plan
                        .decision(n_rooms)
                        .map_err(|e| PlanError::Transport(format!("bad plan: {e}")))?;
                    journal
                        .append(&JournalEntry::Plan(d.map(|r| r as u32)))
                        .map_err(|e| PlanError::Transport(format!("journal: {e:#}")))?;
                    return Ok(d);
                }
                if shutdown.requested() {
                    return Err(PlanError::Stopped);
                }
                if Instant::now() >= give_up {
                    return Err(PlanError::NoPlan(seq, PLAN_GIVE_UP.as_secs_f64()));
                }
                tracing::warn!("no plan for request {seq} within 1 s; asking again");
            }
        };
        let tick = match side.on_pose(&pose.pose(), &pose.velocity(), &mut decide) {
            Ok(tick) => tick,
            Err(MapSideError::Planner(PlanError::Stopped)) => break,
            Err(e) => return Err(e.into()),
        };
        let obs = observation_sample(t, vehicle, k, &tick.local);
        let status = status_sample(
            t,
            vehicle,
            k,
            &tick,
            side.map_manager(),
            n_rooms,
            side.left(),
        );
        if live {
            obs_out.send(&obs)?;
            status_out.send(&status)?;
        }
        answered = Some((k, obs, status));
        if recovering && !live && replay.is_empty() {
            tracing::info!("map manager: recovered to tick {k} (t = {t:.2} s)");
        }
        if tick.action == Some(MapAction::Partial) {
            for (r, why) in side.left().iter().enumerate() {
                if let Some(why) = why {
                    tracing::warn!("uav{vehicle}: room {:?} left: {why}", cfg.map.rooms[r].id);
                }
            }
        }
        if tick.action.is_some_and(|a| a.ends()) {
            ended = tick.action;
        }
        let event = tick.completed.is_some() || tick.action.is_some();
        let due =
            k.is_multiple_of(20) && last_progress.is_none_or(|w| w.elapsed() >= PROGRESS_EVERY);
        if live && (event || due) {
            last_progress = Some(Instant::now());
            if let Some(p) = &progress {
                p.send(&vehicle_status(
                    t,
                    vehicle,
                    pose.pose(),
                    side.map_manager(),
                    tick.mode,
                    ended,
                    CELL_SIZE_M * CELL_SIZE_M,
                    tick.local.hazard_rays(),
                ))?;
            }
            state.time_s = t;
            state.searched = side.map_manager().global_observation().searched;
            state.phase = match ended {
                Some(MapAction::Done) => MissionPhase::Completed,
                Some(_) => MissionPhase::Failed,
                None => MissionPhase::Running,
            };
            queryable.set(state.clone())?;
        }
    }
    Ok(())
}

/// The global planner of a node: the exact or greedy solver, or a learned policy.
enum Decider {
    Solver(GlobalPlanner),
    Policy {
        policy: Box<scoutflow_policy::OnnxGlobalPolicy>,
        env: Box<scoutflow_env::GlobalEnv>,
    },
}

impl Decider {
    fn new(
        graph: &Graph,
        node: &scoutflow_graph::Node,
        cfg: &MissionConfig,
    ) -> anyhow::Result<Self> {
        if let NodeConfig::GlobalPlanner {
            planner,
            policy: Some(path),
        } = &node.config
            && planner == "policy"
        {
            let policy = scoutflow_policy::OnnxGlobalPolicy::load(path)
                .with_context(|| format!("global policy {}", path.display()))?;
            let rooms = graph.map.rooms.len();
            if policy.n_rooms() != rooms {
                bail!(
                    "global policy {} chooses among {} rooms, but map {} has {rooms}",
                    path.display(),
                    policy.n_rooms(),
                    graph.map.name
                );
            }
            // The location encoding (index or one-hot) is the one whose observation of this
            // map has the policy's input size.
            let want = policy.policy().input_size();
            let Some(location) = scoutflow_env::LocationEncoding::for_obs_len(rooms, want) else {
                let index = scoutflow_env::upper_triangle_len(rooms) + 1 + rooms;
                bail!(
                    "global policy {} takes {want} observation values; the global observation of map {} has {index} (location as an index) or {} (one-hot)",
                    path.display(),
                    graph.map.name,
                    index + rooms - 1
                );
            };
            let cfg = scoutflow_env::GlobalConfig {
                location,
                ..Default::default()
            };
            let env = scoutflow_env::GlobalEnv::from_map(graph.map.clone(), cfg)?;
            tracing::info!("global planner: policy {}", path.display());
            return Ok(Self::Policy {
                policy: Box::new(policy),
                env: Box::new(env),
            });
        }
        let setup = MissionSetup::new(cfg)?;
        Ok(Self::Solver(GlobalPlanner::new(
            cfg.global_planner,
            setup.dist_m,
        )?))
    }

    fn decide(&mut self, obs: &GlobalObservation) -> anyhow::Result<Option<usize>> {
        match self {
            Self::Solver(gp) => Ok(gp.decide(obs)?),
            Self::Policy { policy, env } => {
                if obs.searched.iter().all(|&s| s) {
                    return Ok(None);
                }
                env.set_state(obs.location, &obs.searched)?;
                let mut mask = vec![false; obs.searched.len()];
                scoutflow_env::Env::action_mask_into(env.as_ref(), &mut mask);
                let choice =
                    policy.decide_masked(scoutflow_env::Env::observation(env.as_ref()), &mask);
                choice.map(Some).ok_or_else(|| {
                    anyhow!(
                        "global policy: {}",
                        policy.last_error().unwrap_or("no room allowed")
                    )
                })
            }
        }
    }
}

/// The global planner node: answers every global observation with a plan.
fn global_planner(io: &NodeIo, cfg: &MissionConfig, shutdown: &Shutdown) -> anyhow::Result<()> {
    let mut gp = Decider::new(io.graph(), io.node(), cfg)?;
    let mut global_in: Input<GlobalObsSample> = io.input("global")?;
    let plan_out: Output<PlanSample> = io.output("plan")?;
    wait_connected(
        &io.node().id,
        &[("plan", &|| plan_out.connected())],
        CONNECT_TIMEOUT,
        shutdown,
    )?;
    while !shutdown.requested() {
        let Some(req) = global_in.recv_timeout(POLL)? else {
            continue;
        };
        let obs = match req.observation() {
            Ok(obs) => obs,
            Err(e) => {
                tracing::warn!("dropped a global observation that fails its checks: {e}");
                continue;
            }
        };
        if obs.searched.len() != cfg.map.rooms.len() {
            tracing::warn!(
                "dropped a global observation of {} rooms (the map has {})",
                obs.searched.len(),
                cfg.map.rooms.len()
            );
            continue;
        }
        let decision = gp.decide(&obs)?;
        tracing::info!(
            "plan {} for uav{}: {}",
            req.seq,
            req.vehicle_id,
            decision.map_or("finish".to_string(), |r| format!("room {r}"))
        );
        plan_out.send(&PlanSample::new(req.seq, req.vehicle_id, decision))?;
    }
    Ok(())
}

/// The local planner node: observation in, velocity setpoint out, acting every second tick.
fn local_planner(io: &NodeIo, cfg: &MissionConfig, shutdown: &Shutdown) -> anyhow::Result<()> {
    let (search, transit, guard) = local_planner_config(io.graph());
    let (mut lp, name) = crate::policies::planner(&search, transit.as_deref(), cfg.limits)?;
    if guard {
        lp.set_guard(Some(scoutflow_local_planner::guard::GuardConfig::default()));
    }
    tracing::info!(
        "local planner: {name}{}",
        if guard {
            " (collision prevention on)"
        } else {
            ""
        }
    );
    let vehicle = io.vehicle().unwrap_or(0);
    let mut obs_in: Input<ObservationSample> = io.input("observation")?;
    let sp_out: Output<VelocitySetpoint> = io.output("setpoint")?;
    wait_connected(
        &io.node().id,
        &[("setpoint", &|| sp_out.connected())],
        CONNECT_TIMEOUT,
        shutdown,
    )?;
    let mut bad = 0u64;
    // The last answer: an observation sent again gets it again (its planner does not step twice).
    let mut answered: Option<VelocitySetpoint> = None;
    while !shutdown.requested() {
        let Some(obs) = obs_in.recv_timeout(POLL)? else {
            continue;
        };
        if let Some(sp) = answered.filter(|sp| sp.pose_seq == obs.pose_seq) {
            sp_out.send(&sp)?;
            continue;
        }
        let view = match obs.view() {
            Ok(v) => v,
            Err(e) => {
                bad += 1;
                tracing::warn!("dropped an observation that fails its checks ({e}); {bad} so far");
                continue;
            }
        };
        let input = match &view {
            ObservationView::Search { kind, obs } => LocalInput::Search { kind: *kind, obs },
            ObservationView::Transit { obs } => LocalInput::Transit { obs },
            ObservationView::Hover => LocalInput::Hover,
        };
        let mut sp = if obs.pose_seq.is_multiple_of(2) {
            VelocitySetpoint::new(obs.time_s, vehicle, obs.pose_seq, lp.step(&input)?)
        } else {
            VelocitySetpoint::new(obs.time_s, vehicle, obs.pose_seq, lp.setpoint())
        };
        sp.fresh = u32::from(obs.pose_seq.is_multiple_of(2));
        sp.inference_errors = u32::try_from(lp.inference_errors()).unwrap_or(u32::MAX);
        sp_out.send(&sp)?;
        answered = Some(sp);
    }
    Ok(())
}

/// The low-level-control node (simulator backend): limits and the setpoint-timeout failsafe.
/// `wall_clock_commands`: in realtime, also command when no setpoint came for a tick (the
/// simulator backend, whose failsafe is this operator's); the MAVLink backend gets only what
/// answers a setpoint, so its own failsafe sees the planner stop.
fn low_level_control(
    io: &NodeIo,
    cfg: &MissionConfig,
    timeout_s: Option<f64>,
    wall_clock_commands: bool,
    shutdown: &Shutdown,
) -> anyhow::Result<()> {
    let mut config = LowLevelConfig {
        limits: cfg.limits,
        ..LowLevelConfig::default()
    };
    if let Some(t) = timeout_s {
        config.setpoint_timeout_s = t;
    }
    let mut llc = LowLevelControl::new(config);
    let vehicle = io.vehicle().unwrap_or(0);
    let mut sp_in: Input<VelocitySetpoint> = io.input("setpoint")?;
    let cmd_out: Output<VelocitySetpoint> = io.output("command")?;
    wait_connected(
        &io.node().id,
        &[("command", &|| cmd_out.connected())],
        CONNECT_TIMEOUT,
        shutdown,
    )?;
    let lockstep = io.graph().clock.mode == ClockMode::Lockstep;
    let dt = Duration::from_secs_f64(cfg.dt_s);
    let (mut last_t, mut last_seq, mut last_wall) = (0.0, 0u64, Instant::now());
    let mut errors = 0u32;
    let mut answered: Option<VelocitySetpoint> = None;
    while !shutdown.requested() {
        let got = sp_in.recv_timeout(if lockstep { POLL } else { dt })?;
        match got {
            Some(sp) => {
                if lockstep && let Some(c) = answered.filter(|c| c.pose_seq == sp.pose_seq) {
                    // A setpoint sent again: the same command again.
                    cmd_out.send(&c)?;
                    continue;
                }
                if sp.fresh != 0 {
                    llc.on_setpoint(sp.time_s, sp.velocity());
                }
                (last_t, last_seq, last_wall) = (sp.time_s, sp.pose_seq, Instant::now());
                errors = errors.max(sp.inference_errors);
                let cmd = llc.command(sp.time_s);
                let mut out = VelocitySetpoint::new(sp.time_s, vehicle, sp.pose_seq, cmd.setpoint);
                out.inference_errors = errors;
                cmd_out.send(&out)?;
                answered = Some(out);
            }
            None if !lockstep && wall_clock_commands => {
                // No setpoint for a tick: command on the wall clock; the failsafe decides.
                let t = last_t + last_wall.elapsed().as_secs_f64();
                let cmd = llc.command(t);
                let mut out = VelocitySetpoint::new(t, vehicle, last_seq, cmd.setpoint);
                out.inference_errors = errors;
                cmd_out.send(&out)?;
            }
            None => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_graph_and_the_payloads_agree_on_the_room_capacity() {
        assert_eq!(scoutflow_graph::MAX_ROOMS, MAX_ROOMS);
    }

    #[test]
    fn a_map_tick_survives_the_status_payload() {
        let map = scoutflow_map::load_map(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../maps/case3-four-rooms.yaml"
        )))
        .unwrap();
        let world = Arc::new(scoutflow_world::World::new(map, Default::default()));
        let mm = MapManager::new(world, Default::default(), 0);
        for (completed, action) in [
            (None, None),
            (Some(Completed::Searched(2)), Some(MapAction::Move(3))),
            (Some(Completed::Arrived(3)), Some(MapAction::Search(3))),
            (Some(Completed::Searched(1)), Some(MapAction::Done)),
            (None, Some(MapAction::Partial)),
        ] {
            let tick = MapTick {
                local: LocalObservation::Hover,
                completed,
                action,
                room: 3,
                mode: 2,
            };
            let left = [
                None,
                Some(StuckReason::NoPath { clearance_m: 0.4 }),
                None,
                None,
            ];
            let s = status_sample(1.5, 0, 30, &tick, &mm, 4, &left);
            s.check().unwrap();
            assert_eq!(left_of(&s, 0.4), left);
            assert_eq!(completed_of(&s), completed);
            assert_eq!(action_of(&s), action);
            assert_eq!((s.room, s.mode, s.pose_seq), (3, 2, 30));
            assert_eq!(s.belief().len(), 4);
        }
    }

    #[test]
    fn loop_percentiles_are_read_from_the_sorted_samples() {
        let mut us: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = LoopStats::of(&mut us, 10.0, 0.5);
        assert_eq!(s.ticks, 100);
        assert_eq!(s.pose_to_command_p50_us, Some(51.0));
        assert_eq!(s.pose_to_command_p99_us, Some(99.0));
        assert_eq!(s.pose_to_command_max_us, Some(100.0));
        assert_eq!(s.sim_per_wall, 20.0);
        assert_eq!(
            LoopStats::of(&mut [], 1.0, 1.0).pose_to_command_p50_us,
            None
        );
    }

    #[test]
    fn the_mission_of_the_demo_graph_is_the_default_mission() {
        let graph = scoutflow_graph::load_graph(
            Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../dataflow.yaml")),
            &Default::default(),
        )
        .unwrap();
        let cfg = mission_config(&graph).unwrap();
        let default = MissionConfig::new(graph.map.clone());
        assert_eq!(cfg.model, default.model);
        assert_eq!(cfg.seed, default.seed);
        assert_eq!(cfg.dt_s, default.dt_s);
        assert_eq!(cfg.time_limit_s, default.time_limit_s);
        assert_eq!(cfg.global_planner, default.global_planner);
        assert_eq!(cfg.world.view_radius_m, default.world.view_radius_m);
        assert_eq!(
            cfg.map_manager.search_threshold,
            default.map_manager.search_threshold
        );
    }
}
