//! The thin `main` of every operator: ports in, operator, ports out.
//!
//! Each host opens the ports its node has in the graph, waits until the consumers of its outputs
//! are connected (so that no sample of the first tick is lost), then loops: receive, call the
//! operator's state machine, send (the on-board operators as the step machines of
//! [`crate::operators`], which a process group calls in turn on one thread). The operators are the plain structs of `nodes/` (through the
//! shared pieces of `scoutflow_runner::parts`), so a launched mission computes exactly what the
//! in-process runner computes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, anyhow};
use scoutflow_global_planner::GlobalPlannerKind;
use scoutflow_graph::{Graph, NodeConfig, Operator, PoseKind};
use scoutflow_map_manager::{Completed, LocalObservation, MapManager};
use scoutflow_runner::parts::{MapAction, MapTick};
use scoutflow_runner::{Goal, MissionConfig, StuckReason};
use scoutflow_transport::{
    MAX_ROOMS, MapStatusSample, ObservationSample, RoomProgress, VehicleMode, VehicleStatus,
};
use scoutflow_vehicle::{ModelKind, PoseNoise};

use crate::Shutdown;
use crate::ports::NodeIo;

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
    /// A ground station's live view over Foxglove's protocol, served here (`launch --foxglove`).
    pub foxglove: Option<(std::net::IpAddr, u16)>,
}

/// Runs the nodes of process group `group` in this process, their edges to each other in
/// memory: the steppable operators (map manager, planners, low-level control) together on one
/// thread ([`crate::operators::run_steps`]), every other node (the clock source, the ground
/// station) on a thread of its own. Returns when the group's work ends: the exit code of the
/// clock source's thread when the group holds it (the others are then stopped), else 0 when
/// every thread ended cleanly on a stop, 1 when one failed (the others are stopped, so that the
/// launcher restarts the group as a whole).
pub fn run_group(
    graph: &Arc<Graph>,
    group: &str,
    run_dir: &std::path::Path,
    trace: Option<PathBuf>,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let members: Vec<&scoutflow_graph::Node> = graph
        .nodes
        .iter()
        .filter(|n| n.group.as_deref() == Some(group))
        .collect();
    if members.is_empty() {
        anyhow::bail!("the graph has no process group {group:?}");
    }
    let bus = Arc::new(crate::ports::MemBus::default());
    let clock = &graph.clock.source;
    let run_of = |id: &str| NodeRun {
        graph: Arc::clone(graph),
        node: id.to_string(),
        run_dir: run_dir.to_path_buf(),
        trace: if id == clock { trace.clone() } else { None },
        bus: Some(Arc::clone(&bus)),
        foxglove: None,
    };
    let (steps, own): (Vec<_>, Vec<_>) = members
        .into_iter()
        .partition(|n| crate::operators::steppable(graph, n));
    let cfg = mission_config(graph)?;
    std::thread::scope(|scope| {
        let mut threads = Vec::new();
        for node in own {
            let run = run_of(&node.id);
            let stop = shutdown.clone();
            let handle = std::thread::Builder::new()
                .name(node.id.clone())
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
            threads.push((node.id.clone(), node.id == *clock, handle));
        }
        if !steps.is_empty() {
            let runs: Vec<(NodeRun, scoutflow_graph::Node)> = steps
                .iter()
                .map(|n| (run_of(&n.id), (*n).clone()))
                .collect();
            let names: Vec<&str> = steps.iter().map(|n| n.id.as_str()).collect();
            let holds_clock = steps.iter().any(|n| n.id == *clock);
            let stop = shutdown.clone();
            let cfg = &cfg;
            let handle = std::thread::Builder::new()
                .name(format!("{group}-steps"))
                .spawn_scoped(scope, move || {
                    let r = (|| -> anyhow::Result<i32> {
                        let mut traces = Vec::with_capacity(runs.len());
                        for (run, node) in &runs {
                            traces.push(crate::operators::create_trace(
                                sim_trace(run, node).as_deref(),
                            )?);
                        }
                        let mut ops = Vec::with_capacity(runs.len());
                        for ((run, node), trace) in runs.iter().zip(traces.iter_mut()) {
                            ops.push(
                                open_step(run, node, cfg, trace.as_mut(), &stop)
                                    .with_context(|| format!("node {}", node.id))?,
                            );
                        }
                        let codes = crate::operators::run_steps(&mut ops, &stop)?;
                        // The clock's code, when the thread holds the clock.
                        Ok(runs
                            .iter()
                            .zip(codes)
                            .find(|((_, n), _)| n.id == *clock)
                            .map_or(0, |(_, c)| c))
                    })();
                    // The clock's end, or a failure, ends the group.
                    if let Err(e) = &r {
                        eprintln!("{e:#}");
                    }
                    if r.is_err() || holds_clock {
                        stop.request();
                    }
                    r
                });
            threads.push((names.join(", "), holds_clock, handle));
        }
        let mut code = 0;
        for (id, holds_clock, t) in threads {
            let t = t.with_context(|| format!("starting the thread of {id}"))?;
            match t.join() {
                Ok(Ok(c)) if holds_clock => code = c,
                Ok(Ok(_)) => {}
                Ok(Err(_)) => code = code.max(1),
                Err(_) => {
                    eprintln!("{id}: its thread panicked");
                    code = code.max(1);
                }
            }
        }
        Ok(code)
    })
}

/// Opens a steppable node's operator (see [`crate::operators`]); a simulator writes its trace
/// to `trace`.
fn open_step<'a>(
    run: &NodeRun,
    node: &scoutflow_graph::Node,
    cfg: &MissionConfig,
    trace: Option<&'a mut BufWriter<File>>,
    shutdown: &Shutdown,
) -> anyhow::Result<Box<dyn crate::operators::Step + 'a>> {
    // The map manager always joins Zenoh: its progress, state and liveliness go there.
    let zenoh = node.operator == Operator::MapManager;
    let io = NodeIo::open_in(Arc::clone(&run.graph), &node.id, zenoh, run.bus.clone())?;
    let trace = trace.map(|w| w as &mut dyn Write);
    crate::operators::open(io, cfg, trace, &run.run_dir, shutdown)
}

/// Where a simulator node writes its trace: the launch's `--trace`, else the graph's
/// `config.trace`; none for other nodes.
fn sim_trace(run: &NodeRun, node: &scoutflow_graph::Node) -> Option<PathBuf> {
    if node.operator != Operator::Simulator {
        return None;
    }
    run.trace.clone().or(match &node.config {
        NodeConfig::Simulator { trace } => trace.clone(),
        _ => None,
    })
}

/// Whether `node`'s machine flies a MAVLink autopilot (its simulator node is then the MAVLink
/// host).
pub(crate) fn has_mavlink_backend(graph: &Graph, node: &scoutflow_graph::Node) -> bool {
    mavlink_backend(graph, node).is_some()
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
        Operator::Simulator
        | Operator::MapManager
        | Operator::GlobalPlanner
        | Operator::LocalPlanner
        | Operator::LowLevelControl => {
            let mut trace = crate::operators::create_trace(sim_trace(run, &node).as_deref())?;
            let mut op = open_step(run, &node, &cfg, trace.as_mut(), shutdown)?;
            crate::operators::run_alone(op.as_mut(), shutdown)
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
        Operator::SwarmVehicle => {
            crate::fleet_hosts::swarm_vehicle(&run.graph, &node, &run.run_dir, shutdown)
        }
        Operator::GroundStation => {
            let every = match node.config {
                NodeConfig::GroundStation { print_every_s } => print_every_s,
                _ => 10.0,
            };
            let opts = crate::ports::client_options(&run.graph);
            let session = opts
                .open()
                .with_context(|| format!("joining Zenoh at {:?}", opts.connect))?;
            let mut live = run
                .foxglove
                .map(crate::live::LiveServer::start)
                .transpose()?;
            crate::ground::follow(
                session,
                &opts,
                &run.graph.mission,
                every,
                None,
                shutdown,
                None,
                None,
                live.as_mut(),
            )
            .map(|_| 0)
        }
    }
}

pub(crate) fn completed_of(s: &MapStatusSample) -> Option<Completed> {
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

pub(crate) fn action_of(s: &MapStatusSample) -> Option<MapAction> {
    let r = s.action_room as usize;
    match s.action {
        1 => Some(MapAction::Search(r)),
        2 => Some(MapAction::Move(r)),
        3 => Some(MapAction::Done),
        4 => Some(MapAction::Partial),
        _ => None,
    }
}

pub(crate) fn status_sample(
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
pub(crate) fn left_of(s: &MapStatusSample, clearance_m: f64) -> Vec<Option<StuckReason>> {
    s.left[..usize::from(s.n_rooms).min(MAX_ROOMS)]
        .iter()
        .map(|&c| StuckReason::from_code(c, clearance_m))
        .collect()
}

pub(crate) fn observation_sample(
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
    pub(crate) fn of(us: &mut [f64], sim_s: f64, wall_s: f64) -> Self {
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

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
