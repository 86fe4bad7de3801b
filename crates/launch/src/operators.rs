//! The operators of the on-board loop and the global planner as step machines, and the
//! scheduler that runs several of them on one thread.
//!
//! Each operator is a struct that owns its ports and its state; [`Step::step`] handles at most
//! one input, waiting at most the time it is given. A node's own process (or thread) calls it in
//! a loop with a wait of [`POLL`]; a process group runs all its steppable members on one thread
//! ([`run_steps`]), calling each with no wait, in file order, round after round: the loop's
//! samples then pass from the map manager to the local planner to low-level control inside one
//! round, with no thread handed the core in between (copper's one task graph per thread; dora's
//! operators in one runtime node). Only the edges into and out of that thread cross threads.
//!
//! An operator that waits inside a step (the map manager for its plan) calls `others` while it
//! waits, so that the thread's other operators keep answering (low-level control's wall-clock
//! failsafe in realtime).

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use scoutflow_global_planner::GlobalPlanner;
use scoutflow_graph::{ClockMode, Graph, NodeConfig, Operator};
use scoutflow_local_planner::LocalInput;
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::CELL_SIZE_M;
use scoutflow_msg::GlobalObservation;
use scoutflow_runner::parts::{MapAction, MapSide, MapSideError, MissionSetup, Recorder};
use scoutflow_runner::{Goal, MissionConfig};
use scoutflow_simulator::{SimConfig, Simulator};
use scoutflow_transport::{
    GlobalObsSample, MapStatusSample, MissionPhase, MissionState, ObservationSample,
    ObservationView, PlanSample, PoseSample, StateQueryable, VehicleStatus, VelocitySetpoint,
    WirePublisher, declare_alive,
};

use crate::hosts::{
    CONNECT_TIMEOUT, LoopStats, PLAN_GIVE_UP, PLAN_RETRY, PROGRESS_EVERY, TICK_RESEND,
    TICK_TIMEOUT, action_of, completed_of, left_of, local_planner_config, observation_sample,
    status_sample, vehicle_status,
};
use crate::journal::{Entry as JournalEntry, Journal, journal_path};
use crate::ports::{Input, NodeIo, Output, wait_connected};
use crate::{EXIT_NOT_COMPLETED, Shutdown};

/// The wait of one receive in a node's own loop (bounds its reaction to a stop request).
pub const POLL: Duration = Duration::from_millis(100);
/// How long an idle scheduler thread polls, yielding its core between rounds, before it naps
/// between rounds: the next pose of a lockstep loop comes within microseconds of the command.
const IDLE_SPIN: Duration = Duration::from_millis(1);
/// The first nap of an idle scheduler thread between rounds once it has polled [`IDLE_SPIN`];
/// each next one doubles, up to [`IDLE_NAP_MAX`] (in realtime a tick is 50 ms of waiting: the
/// thread then wakes about 50 times a tick, and hears its inputs at most 1 ms late).
const IDLE_NAP: Duration = Duration::from_micros(100);
/// The longest nap of an idle scheduler thread.
const IDLE_NAP_MAX: Duration = Duration::from_millis(1);
/// The slice a waiting operator waits for before it lets its thread's other operators run.
const OTHERS_SLICE: Duration = Duration::from_millis(1);

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Nothing came.
    Idle,
    /// It handled an input.
    Worked,
    /// Its work is over (stopped while it waited).
    Ended,
}

/// The other operators of a thread, run once each with no wait; whether any did something.
pub type Others<'a> = dyn FnMut() -> anyhow::Result<bool> + 'a;

/// One operator as a step machine.
pub trait Step {
    /// The node's id.
    fn id(&self) -> &str;
    /// Handles at most one input, waiting at most `wait` for it; runs `others` while it waits
    /// on anything else inside the step.
    fn step(
        &mut self,
        wait: Duration,
        shutdown: &Shutdown,
        others: &mut Others<'_>,
    ) -> anyhow::Result<Flow>;

    /// Ends its work once the thread stops: the exit code of its node (the clock source's
    /// mission outcome; 0 for the others).
    fn finish(&mut self) -> anyhow::Result<i32> {
        Ok(0)
    }
}

/// Whether `node` runs as a [`Step`] (and so on its process group's shared thread); the
/// MAVLink vehicle, the fleet's simulator and vehicles and the ground station run loops of
/// their own.
pub fn steppable(graph: &Graph, node: &scoutflow_graph::Node) -> bool {
    match node.operator {
        Operator::MapManager
        | Operator::GlobalPlanner
        | Operator::LocalPlanner
        | Operator::LowLevelControl => true,
        Operator::Simulator => !crate::hosts::has_mavlink_backend(graph, node),
        Operator::FleetSimulator | Operator::SwarmVehicle | Operator::GroundStation => false,
    }
}

/// Opens node `io`'s operator as a step machine (its ports connected); a simulator writes its
/// trace to `trace`.
pub fn open<'a>(
    io: NodeIo,
    cfg: &MissionConfig,
    trace: Option<&'a mut dyn std::io::Write>,
    run_dir: &Path,
    shutdown: &Shutdown,
) -> anyhow::Result<Box<dyn Step + 'a>> {
    Ok(match io.node().operator {
        Operator::Simulator => Box::new(SimulatorOp::open(io, cfg, trace, run_dir, shutdown)?),
        Operator::MapManager => Box::new(MapManagerOp::open(io, cfg, run_dir, shutdown)?),
        Operator::GlobalPlanner => Box::new(GlobalPlannerOp::open(io, cfg, shutdown)?),
        Operator::LocalPlanner => Box::new(LocalPlannerOp::open(io, cfg, shutdown)?),
        Operator::LowLevelControl => Box::new(LowLevelControlOp::open(io, cfg, shutdown)?),
        other => bail!("operator {other:?} does not run as a step machine"),
    })
}

/// A node's own loop: steps until its work ends or a stop is requested; its exit code.
pub fn run_alone(op: &mut dyn Step, shutdown: &Shutdown) -> anyhow::Result<i32> {
    while !shutdown.requested() {
        if op.step(POLL, shutdown, &mut || Ok(false))? == Flow::Ended {
            break;
        }
    }
    op.finish()
}

/// Runs `ops` on this thread, round after round, until a stop is requested or one ended (the
/// clock source's mission is over: the thread's others have nothing left to answer), then
/// finishes each; the exit codes, in order. The first failure ends the thread (the caller
/// stops the rest of the group).
pub fn run_steps(ops: &mut [Box<dyn Step + '_>], shutdown: &Shutdown) -> anyhow::Result<Vec<i32>> {
    run_rounds(ops, shutdown)?;
    ops.iter_mut()
        .map(|op| op.finish().with_context(|| format!("node {}", op.id())))
        .collect()
}

fn run_rounds(ops: &mut [Box<dyn Step + '_>], shutdown: &Shutdown) -> anyhow::Result<()> {
    let mut idle_since: Option<Instant> = None;
    let mut nap = IDLE_NAP;
    while !shutdown.requested() {
        let mut worked = false;
        for i in 0..ops.len() {
            let (before, rest) = ops.split_at_mut(i);
            let Some((op, after)) = rest.split_first_mut() else {
                break;
            };
            let mut others = || -> anyhow::Result<bool> {
                let mut any = false;
                for o in before.iter_mut().chain(after.iter_mut()) {
                    any |= o.step(Duration::ZERO, shutdown, &mut || Ok(false))? == Flow::Worked;
                }
                Ok(any)
            };
            let flow = op
                .step(Duration::ZERO, shutdown, &mut others)
                .with_context(|| format!("node {}", op.id()))?;
            match flow {
                Flow::Worked => worked = true,
                Flow::Ended => return Ok(()),
                Flow::Idle => {}
            }
        }
        if worked {
            idle_since = None;
            nap = IDLE_NAP;
            continue;
        }
        let since = *idle_since.get_or_insert_with(Instant::now);
        if since.elapsed() < IDLE_SPIN {
            std::thread::yield_now();
        } else {
            std::thread::sleep(nap);
            nap = (nap * 2).min(IDLE_NAP_MAX);
        }
    }
    Ok(())
}

/// Why the map manager got no plan.
#[derive(Debug, thiserror::Error)]
enum PlanError {
    #[error(
        "the map has more rooms than a launched graph carries ({})",
        scoutflow_graph::MAX_ROOMS
    )]
    TooManyRooms,
    #[error("no plan came for request {0} within {1:.0} s")]
    NoPlan(u64, f64),
    #[error("stopped while waiting for a plan")]
    Stopped,
    #[error("{0}")]
    Transport(String),
}

/// The map manager node: pose in; observation, status and progress out; asks the global
/// planner over its `global`/`plan` ports.
pub struct MapManagerOp {
    io: NodeIo,
    room_ids: Vec<String>,
    n_rooms: usize,
    vehicle: u32,
    side: MapSide,
    pose_in: Input<PoseSample>,
    plan_in: Input<PlanSample>,
    obs_out: Output<ObservationSample>,
    global_out: Output<GlobalObsSample>,
    status_out: Output<MapStatusSample>,
    progress: Option<WirePublisher<VehicleStatus>>,
    state: MissionState,
    queryable: StateQueryable<MissionState>,
    _alive: zenoh::liveliness::LivelinessToken,
    /// Plan requests so far.
    seq: u64,
    ended: Option<MapAction>,
    /// Periodic progress: once a simulated second, and at most every PROGRESS_EVERY of wall
    /// time (in lockstep a simulated second can last 1 ms; events always go out at once).
    last_progress: Option<Instant>,
    /// The last tick's outputs: a pose sent again (a node downstream restarted) gets them again.
    answered: Option<(u64, ObservationSample, MapStatusSample)>,
    /// The journal of its inputs: a restarted map manager replays it, without sending anything,
    /// to be where it was (crate::journal); then it goes on live.
    journal: Journal,
    replay: VecDeque<PoseSample>,
    plans: VecDeque<Option<usize>>,
    recovering: bool,
}

impl MapManagerOp {
    fn open(
        io: NodeIo,
        cfg: &MissionConfig,
        run_dir: &Path,
        shutdown: &Shutdown,
    ) -> anyhow::Result<Self> {
        let setup = MissionSetup::new(cfg)?;
        let n_rooms = cfg.map.rooms.len();
        let vehicle = io.vehicle().unwrap_or(0);
        let side = MapSide::new(
            setup.world.clone(),
            cfg.map_manager_config(),
            setup.start_room,
            Goal::SearchAll,
        );
        let pose_in: Input<PoseSample> = io.input("pose")?;
        let plan_in: Input<PlanSample> = io.input("plan")?;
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
        let state = MissionState {
            mission: io.graph().mission.clone(),
            time_s: 0.0,
            phase: MissionPhase::Starting,
            searched: vec![false; n_rooms],
            vehicles: vec![vehicle],
        };
        let queryable = StateQueryable::declare(session, &keys.state(), state.clone())?;
        let alive = declare_alive(session, &keys, vehicle)?;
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
        let (journal, journaled) = Journal::open(&journal_path(run_dir, &io.node().id))?;
        let replay: VecDeque<PoseSample> = journaled
            .iter()
            .filter_map(|e| match e {
                JournalEntry::Pose(p) => Some(*p),
                _ => None,
            })
            .collect();
        let plans: VecDeque<Option<usize>> = journaled
            .iter()
            .filter_map(|e| match e {
                JournalEntry::Plan(p) => Some(p.map(|r| r as usize)),
                _ => None,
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
        Ok(Self {
            room_ids: cfg.map.rooms.iter().map(|r| r.id.clone()).collect(),
            io,
            n_rooms,
            vehicle,
            side,
            pose_in,
            plan_in,
            obs_out,
            global_out,
            status_out,
            progress,
            state,
            queryable,
            _alive: alive,
            seq: 0,
            ended: None,
            last_progress: None,
            answered: None,
            journal,
            replay,
            plans,
            recovering,
        })
    }
}

/// Asks the global planner for the plan of `obs` (request `seq`), asking again every
/// [`PLAN_RETRY`] and giving up after [`PLAN_GIVE_UP`]; runs `others` while it waits.
#[allow(clippy::too_many_arguments)]
fn ask_plan(
    seq: u64,
    t: f64,
    vehicle: u32,
    n_rooms: usize,
    obs: &GlobalObservation,
    global_out: &Output<GlobalObsSample>,
    plan_in: &mut Input<PlanSample>,
    journal: &mut Journal,
    shutdown: &Shutdown,
    others: &mut Others<'_>,
) -> Result<Option<usize>, PlanError> {
    let req = GlobalObsSample::new(seq, t, vehicle, obs).ok_or(PlanError::TooManyRooms)?;
    let give_up = Instant::now() + PLAN_GIVE_UP;
    let transport = |e: anyhow::Error| PlanError::Transport(format!("{e:#}"));
    loop {
        global_out.send(&req).map_err(transport)?;
        let retry = Instant::now() + PLAN_RETRY;
        let got = loop {
            if shutdown.requested() {
                return Err(PlanError::Stopped);
            }
            let left = retry.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break None;
            }
            match plan_in
                .recv_timeout(left.min(OTHERS_SLICE))
                .map_err(transport)?
            {
                Some(p) if p.seq == seq && p.vehicle_id == vehicle => break Some(p),
                Some(_) => {}
                None => {
                    others().map_err(transport)?;
                }
            }
        };
        if let Some(plan) = got {
            let d = plan
                .decision(n_rooms)
                .map_err(|e| PlanError::Transport(format!("bad plan: {e}")))?;
            journal
                .append(&JournalEntry::Plan(d.map(|r| r as u32)))
                .map_err(|e| PlanError::Transport(format!("journal: {e:#}")))?;
            return Ok(d);
        }
        if Instant::now() >= give_up {
            return Err(PlanError::NoPlan(seq, PLAN_GIVE_UP.as_secs_f64()));
        }
        tracing::warn!("no plan for request {seq} within 1 s; asking again");
    }
}

impl Step for MapManagerOp {
    fn id(&self) -> &str {
        &self.io.node().id
    }

    fn step(
        &mut self,
        wait: Duration,
        shutdown: &Shutdown,
        others: &mut Others<'_>,
    ) -> anyhow::Result<Flow> {
        let (pose, live) = match self.replay.pop_front() {
            Some(p) => (p, false),
            None => match self.pose_in.recv_timeout(wait)? {
                Some(p) => (p, true),
                None => return Ok(Flow::Idle),
            },
        };
        let (k, t) = (pose.seq, pose.time_s);
        if live
            && let Some((seq, obs, status)) = &self.answered
            && *seq == k
        {
            self.obs_out.send(obs)?;
            self.status_out.send(status)?;
            return Ok(Flow::Worked);
        }
        if live {
            self.journal.append(&JournalEntry::Pose(pose))?;
        }
        let Self {
            side,
            seq,
            plans,
            global_out,
            plan_in,
            journal,
            vehicle,
            n_rooms,
            ..
        } = self;
        let (vehicle, n_rooms) = (*vehicle, *n_rooms);
        let mut decide = |obs: &GlobalObservation| -> Result<Option<usize>, PlanError> {
            *seq += 1;
            if let Some(d) = plans.pop_front() {
                return Ok(d);
            }
            ask_plan(
                *seq, t, vehicle, n_rooms, obs, global_out, plan_in, journal, shutdown, others,
            )
        };
        let tick = match side.on_pose(&pose.pose(), &pose.velocity(), &mut decide) {
            Ok(tick) => tick,
            Err(MapSideError::Planner(PlanError::Stopped)) => return Ok(Flow::Ended),
            Err(e) => return Err(e.into()),
        };
        let obs = observation_sample(t, vehicle, k, &tick.local);
        let status = status_sample(
            t,
            vehicle,
            k,
            &tick,
            self.side.map_manager(),
            n_rooms,
            self.side.left(),
        );
        if live {
            self.obs_out.send(&obs)?;
            self.status_out.send(&status)?;
        }
        self.answered = Some((k, obs, status));
        if self.recovering && !live && self.replay.is_empty() {
            let mm = self.side.map_manager();
            let cells: usize = (0..n_rooms).map(|r| mm.belief().explored_count(r)).sum();
            tracing::info!(
                "map manager: recovered to tick {k} (t = {t:.2} s): {cells} cells believed explored"
            );
        }
        if tick.action == Some(MapAction::Partial) {
            for (r, why) in self.side.left().iter().enumerate() {
                if let Some(why) = why {
                    tracing::warn!("uav{vehicle}: room {:?} left: {why}", self.room_ids[r]);
                }
            }
        }
        if tick.action.is_some_and(|a| a.ends()) {
            self.ended = tick.action;
        }
        let event = tick.completed.is_some() || tick.action.is_some();
        let due = k.is_multiple_of(20)
            && self
                .last_progress
                .is_none_or(|w| w.elapsed() >= PROGRESS_EVERY);
        if live && (event || due) {
            self.last_progress = Some(Instant::now());
            if let Some(p) = &self.progress {
                p.send(&vehicle_status(
                    t,
                    vehicle,
                    pose.pose(),
                    self.side.map_manager(),
                    tick.mode,
                    self.ended,
                    CELL_SIZE_M * CELL_SIZE_M,
                    tick.local.hazard_rays(),
                ))?;
            }
            self.state.time_s = t;
            self.state.searched = self.side.map_manager().global_observation().searched;
            self.state.phase = match self.ended {
                Some(MapAction::Done) => MissionPhase::Completed,
                Some(_) => MissionPhase::Failed,
                None => MissionPhase::Running,
            };
            self.queryable.set(self.state.clone())?;
        }
        Ok(Flow::Worked)
    }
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
pub struct GlobalPlannerOp {
    io: NodeIo,
    n_rooms: usize,
    gp: Decider,
    global_in: Input<GlobalObsSample>,
    plan_out: Output<PlanSample>,
}

impl GlobalPlannerOp {
    fn open(io: NodeIo, cfg: &MissionConfig, shutdown: &Shutdown) -> anyhow::Result<Self> {
        let gp = Decider::new(io.graph(), io.node(), cfg)?;
        let global_in: Input<GlobalObsSample> = io.input("global")?;
        let plan_out: Output<PlanSample> = io.output("plan")?;
        wait_connected(
            &io.node().id,
            &[("plan", &|| plan_out.connected())],
            CONNECT_TIMEOUT,
            shutdown,
        )?;
        Ok(Self {
            io,
            n_rooms: cfg.map.rooms.len(),
            gp,
            global_in,
            plan_out,
        })
    }
}

impl Step for GlobalPlannerOp {
    fn id(&self) -> &str {
        &self.io.node().id
    }

    fn step(&mut self, wait: Duration, _: &Shutdown, _: &mut Others<'_>) -> anyhow::Result<Flow> {
        let Some(req) = self.global_in.recv_timeout(wait)? else {
            return Ok(Flow::Idle);
        };
        let obs = match req.observation() {
            Ok(obs) => obs,
            Err(e) => {
                tracing::warn!("dropped a global observation that fails its checks: {e}");
                return Ok(Flow::Worked);
            }
        };
        if obs.searched.len() != self.n_rooms {
            tracing::warn!(
                "dropped a global observation of {} rooms (the map has {})",
                obs.searched.len(),
                self.n_rooms
            );
            return Ok(Flow::Worked);
        }
        let decision = self.gp.decide(&obs)?;
        tracing::info!(
            "plan {} for uav{}: {}",
            req.seq,
            req.vehicle_id,
            decision.map_or("finish".to_string(), |r| format!("room {r}"))
        );
        self.plan_out
            .send(&PlanSample::new(req.seq, req.vehicle_id, decision))?;
        Ok(Flow::Worked)
    }
}

/// The local planner node: observation in, velocity setpoint out, acting every second tick.
pub struct LocalPlannerOp {
    io: NodeIo,
    vehicle: u32,
    lp: scoutflow_local_planner::LocalPlanner,
    obs_in: Input<ObservationSample>,
    sp_out: Output<VelocitySetpoint>,
    bad: u64,
    /// The last answer: an observation sent again gets it again (its planner does not step
    /// twice).
    answered: Option<VelocitySetpoint>,
}

impl LocalPlannerOp {
    fn open(io: NodeIo, cfg: &MissionConfig, shutdown: &Shutdown) -> anyhow::Result<Self> {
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
        let obs_in: Input<ObservationSample> = io.input("observation")?;
        let sp_out: Output<VelocitySetpoint> = io.output("setpoint")?;
        wait_connected(
            &io.node().id,
            &[("setpoint", &|| sp_out.connected())],
            CONNECT_TIMEOUT,
            shutdown,
        )?;
        Ok(Self {
            vehicle: io.vehicle().unwrap_or(0),
            io,
            lp,
            obs_in,
            sp_out,
            bad: 0,
            answered: None,
        })
    }
}

impl Step for LocalPlannerOp {
    fn id(&self) -> &str {
        &self.io.node().id
    }

    fn step(&mut self, wait: Duration, _: &Shutdown, _: &mut Others<'_>) -> anyhow::Result<Flow> {
        let Some(obs) = self.obs_in.recv_timeout(wait)? else {
            return Ok(Flow::Idle);
        };
        if let Some(sp) = self.answered.filter(|sp| sp.pose_seq == obs.pose_seq) {
            self.sp_out.send(&sp)?;
            return Ok(Flow::Worked);
        }
        let view = match obs.view() {
            Ok(v) => v,
            Err(e) => {
                self.bad += 1;
                tracing::warn!(
                    "dropped an observation that fails its checks ({e}); {} so far",
                    self.bad
                );
                return Ok(Flow::Worked);
            }
        };
        let input = match &view {
            ObservationView::Search { kind, obs } => LocalInput::Search { kind: *kind, obs },
            ObservationView::Transit { obs } => LocalInput::Transit { obs },
            ObservationView::Hover => LocalInput::Hover,
        };
        let vehicle = self.vehicle;
        let mut sp = if obs.pose_seq.is_multiple_of(2) {
            VelocitySetpoint::new(obs.time_s, vehicle, obs.pose_seq, self.lp.step(&input)?)
        } else {
            VelocitySetpoint::new(obs.time_s, vehicle, obs.pose_seq, self.lp.setpoint())
        };
        sp.fresh = u32::from(obs.pose_seq.is_multiple_of(2));
        sp.inference_errors = u32::try_from(self.lp.inference_errors()).unwrap_or(u32::MAX);
        self.sp_out.send(&sp)?;
        self.answered = Some(sp);
        Ok(Flow::Worked)
    }
}

/// The low-level-control node: limits and the setpoint-timeout failsafe. With the simulator
/// backend it also commands, in realtime, when no setpoint came for a tick (that backend's
/// failsafe is this operator's); the MAVLink backend gets only what answers a setpoint, so its
/// own failsafe sees the planner stop.
pub struct LowLevelControlOp {
    io: NodeIo,
    vehicle: u32,
    llc: LowLevelControl,
    sp_in: Input<VelocitySetpoint>,
    cmd_out: Output<VelocitySetpoint>,
    lockstep: bool,
    wall_clock_commands: bool,
    dt: Duration,
    last_t: f64,
    last_seq: u64,
    /// When the last setpoint came.
    last_wall: Instant,
    /// When the last command went out.
    last_out: Instant,
    errors: u32,
    answered: Option<VelocitySetpoint>,
}

impl LowLevelControlOp {
    fn open(io: NodeIo, cfg: &MissionConfig, shutdown: &Shutdown) -> anyhow::Result<Self> {
        let mut config = LowLevelConfig {
            limits: cfg.limits,
            ..LowLevelConfig::default()
        };
        let mut wall_clock_commands = true;
        if let NodeConfig::LowLevelControl {
            setpoint_timeout_s,
            backend,
        } = &io.node().config
        {
            if let Some(t) = setpoint_timeout_s {
                config.setpoint_timeout_s = *t;
            }
            wall_clock_commands = *backend == scoutflow_graph::Backend::Simulator;
        }
        let sp_in: Input<VelocitySetpoint> = io.input("setpoint")?;
        let cmd_out: Output<VelocitySetpoint> = io.output("command")?;
        wait_connected(
            &io.node().id,
            &[("command", &|| cmd_out.connected())],
            CONNECT_TIMEOUT,
            shutdown,
        )?;
        Ok(Self {
            vehicle: io.vehicle().unwrap_or(0),
            lockstep: io.graph().clock.mode == ClockMode::Lockstep,
            wall_clock_commands,
            io,
            llc: LowLevelControl::new(config),
            sp_in,
            cmd_out,
            dt: Duration::from_secs_f64(cfg.dt_s),
            last_t: 0.0,
            last_seq: 0,
            last_wall: Instant::now(),
            last_out: Instant::now(),
            errors: 0,
            answered: None,
        })
    }
}

impl Step for LowLevelControlOp {
    fn id(&self) -> &str {
        &self.io.node().id
    }

    fn step(&mut self, wait: Duration, _: &Shutdown, _: &mut Others<'_>) -> anyhow::Result<Flow> {
        // In realtime a node of its own waits a tick at most, so that it commands every tick.
        let wait = if self.lockstep {
            wait
        } else {
            wait.min(self.dt)
        };
        match self.sp_in.recv_timeout(wait)? {
            Some(sp) => {
                if self.lockstep
                    && let Some(c) = self.answered.filter(|c| c.pose_seq == sp.pose_seq)
                {
                    // A setpoint sent again: the same command again.
                    self.cmd_out.send(&c)?;
                    return Ok(Flow::Worked);
                }
                if sp.fresh != 0 {
                    self.llc.on_setpoint(sp.time_s, sp.velocity());
                }
                (self.last_t, self.last_seq, self.last_wall) =
                    (sp.time_s, sp.pose_seq, Instant::now());
                self.errors = self.errors.max(sp.inference_errors);
                let cmd = self.llc.command(sp.time_s);
                let mut out =
                    VelocitySetpoint::new(sp.time_s, self.vehicle, sp.pose_seq, cmd.setpoint);
                out.inference_errors = self.errors;
                self.cmd_out.send(&out)?;
                self.last_out = Instant::now();
                self.answered = Some(out);
                Ok(Flow::Worked)
            }
            None if !self.lockstep
                && self.wall_clock_commands
                && self.last_out.elapsed() >= self.dt =>
            {
                // No setpoint for a tick: command on the wall clock; the failsafe decides.
                let t = self.last_t + self.last_wall.elapsed().as_secs_f64();
                let cmd = self.llc.command(t);
                let mut out = VelocitySetpoint::new(t, self.vehicle, self.last_seq, cmd.setpoint);
                out.inference_errors = self.errors;
                self.cmd_out.send(&out)?;
                self.last_out = Instant::now();
                Ok(Flow::Worked)
            }
            None => Ok(Flow::Idle),
        }
    }
}

/// Where the simulator is within a tick.
#[derive(Debug, Clone, Copy)]
enum SimPhase {
    /// The next tick begins (its pose goes out).
    Begin,
    /// Lockstep: pose `k` is out; waiting for the map manager's status of tick `k`.
    Status,
    /// Lockstep: waiting for low-level control's command of tick `k`.
    Command,
    /// Realtime: the tick lasts until this wall time; what arrives meanwhile is taken.
    Realtime(Instant),
    /// The mission is over.
    Ended,
}

/// The simulator node: the clock source. [`Step::finish`] writes `summary.json` and
/// `loop.json` into the run folder and gives the exit code.
///
/// It journals each tick as it ends (the map statuses it took, then the command it stepped
/// with): a restarted simulator replays its journal (the same seed, so the same noise) to the
/// world, the record and the trace of the last whole tick, then goes on live from the next;
/// the other nodes answer that tick's pose, sent again, with what they answered before.
pub struct SimulatorOp<'a> {
    io: NodeIo,
    run_dir: std::path::PathBuf,
    sim: Simulator,
    rec: Option<Recorder<'a>>,
    stack_name: String,
    inference_errors: u32,
    pose_out: Output<PoseSample>,
    cmd_in: Input<VelocitySetpoint>,
    status_in: Input<MapStatusSample>,
    vehicle: u32,
    lockstep: bool,
    clearance_m: f64,
    dt: Duration,
    /// The mission's wall time starts when the loop is connected (start-up is reported apart).
    wall: Instant,
    status: MapStatusSample,
    command: VelocitySetpoint,
    phase: SimPhase,
    /// This tick: its number, its pose as sent, the pose estimate, when it went out, when it
    /// was last sent, until when an answer is waited for.
    k: u64,
    pose: PoseSample,
    estimate: scoutflow_msg::Pose2,
    sent: Instant,
    resent: Instant,
    deadline: Instant,
    loop_us: Vec<f64>,
    n_rooms: usize,
    journal: Journal,
    /// The statuses taken this tick, journaled at its end.
    taken: Vec<MapStatusSample>,
    /// Whether the next tick is the first it flies live (after the replay, if any).
    first_live: bool,
}

/// The whole ticks of a simulator's journal: the statuses each took and its command.
fn journaled_ticks(entries: &[JournalEntry]) -> Vec<(Vec<MapStatusSample>, VelocitySetpoint)> {
    let mut ticks = Vec::new();
    let mut statuses = Vec::new();
    for e in entries {
        match e {
            JournalEntry::Status(s) => statuses.push(*s),
            JournalEntry::Command(c) => ticks.push((std::mem::take(&mut statuses), *c)),
            _ => {}
        }
    }
    ticks
}

impl<'a> SimulatorOp<'a> {
    /// Opens the simulator of `io`'s node, its trace (if any) written to `trace`.
    pub fn open(
        io: NodeIo,
        cfg: &MissionConfig,
        trace: Option<&'a mut dyn std::io::Write>,
        run_dir: &Path,
        shutdown: &Shutdown,
    ) -> anyhow::Result<Self> {
        let graph = io.graph();
        let setup = MissionSetup::new(cfg)?;
        let sim_cfg = SimConfig {
            model: cfg.model,
            dt_s: cfg.dt_s,
            noise: cfg.noise,
        };
        let sim = Simulator::new(setup.world.clone(), sim_cfg, &[setup.start_pose], cfg.seed);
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
        let pose_out: Output<PoseSample> = io.output("pose")?;
        let cmd_in: Input<VelocitySetpoint> = io.input("command")?;
        let status_in: Input<MapStatusSample> = io.input("status")?;
        wait_connected(
            &io.node().id,
            &[("pose", &|| pose_out.connected())],
            CONNECT_TIMEOUT,
            shutdown,
        )?;
        let rec = Recorder::new(cfg, &setup, &planner_name, trace)?;
        tracing::info!(
            "simulator: {} ({}), {} clock",
            cfg.map.name,
            cfg.model,
            graph.clock.mode
        );
        // Only whole ticks are kept: a tick cut short is flown again.
        let (journal, journaled) =
            Journal::open_keeping(&journal_path(run_dir, &io.node().id), |e| {
                e.iter()
                    .rposition(|e| matches!(e, JournalEntry::Command(_)))
                    .map_or(0, |i| i + 1)
            })?;
        let now = Instant::now();
        let mut op = Self {
            vehicle: io.vehicle().unwrap_or(0),
            lockstep: graph.clock.mode == ClockMode::Lockstep,
            io,
            run_dir: run_dir.to_path_buf(),
            sim,
            rec: Some(rec),
            stack_name: named.stack_name(),
            inference_errors: 0,
            pose_out,
            cmd_in,
            status_in,
            clearance_m: cfg.world.transit_clearance_m(),
            dt: Duration::from_secs_f64(cfg.dt_s),
            wall: now,
            status: MapStatusSample::default(),
            command: VelocitySetpoint::default(),
            phase: SimPhase::Begin,
            k: 0,
            pose: PoseSample::default(),
            estimate: scoutflow_msg::Pose2::new(0.0, 0.0, 0.0),
            sent: now,
            resent: now,
            deadline: now,
            loop_us: Vec::new(),
            n_rooms: cfg.map.rooms.len(),
            journal,
            taken: Vec::new(),
            first_live: true,
        };
        let ticks = journaled_ticks(&journaled);
        if !ticks.is_empty() {
            tracing::info!(
                "simulator: restarted; replaying {} ticks from its journal",
                ticks.len()
            );
            op.replay(&ticks)?;
            let truth: Vec<String> = (0..op.n_rooms)
                .map(|r| format!("{:.1} %", 100.0 * op.sim.truth().area_fraction(r)))
                .collect();
            tracing::info!(
                "simulator: recovered to tick {} (t = {:.2} s): true area per room {}",
                op.k,
                op.sim.time_s(),
                truth.join(", ")
            );
        }
        Ok(op)
    }

    /// Flies the journaled ticks again, sending nothing: the world, the record and the trace
    /// as they were after the last of them.
    fn replay(&mut self, ticks: &[(Vec<MapStatusSample>, VelocitySetpoint)]) -> anyhow::Result<()> {
        for (statuses, command) in ticks {
            if !self.begin()? {
                break;
            }
            for s in statuses {
                let t = if self.lockstep {
                    self.pose.time_s
                } else {
                    s.time_s
                };
                self.take_status(*s, t)?;
            }
            if matches!(self.phase, SimPhase::Ended) {
                break;
            }
            self.command = *command;
            self.inference_errors = self.inference_errors.max(command.inference_errors);
            self.taken.clear();
            self.end_tick(false)?;
            if matches!(self.phase, SimPhase::Ended) {
                break;
            }
        }
        Ok(())
    }

    /// Begins the next tick: its measurement and pose (not sent); `false` when the mission is
    /// over.
    fn begin(&mut self) -> anyhow::Result<bool> {
        let Self { rec, sim, .. } = self;
        let begun = rec.as_mut().is_some_and(|r| r.begin_tick(sim));
        let Some(m) = begun.then(|| self.sim.measure(0)).flatten() else {
            self.phase = SimPhase::Ended;
            return Ok(false);
        };
        self.k = self.rec()?.tick();
        let t = self.sim.time_s();
        self.estimate = m.pose_estimate;
        self.pose = PoseSample::new(t, self.vehicle, self.k, m.pose_estimate, m.vel);
        Ok(true)
    }

    fn rec(&mut self) -> anyhow::Result<&mut Recorder<'a>> {
        self.rec
            .as_mut()
            .ok_or_else(|| anyhow!("the simulator's record is already finished"))
    }

    /// Takes the map manager's status: its events may end the mission.
    fn take_status(&mut self, s: MapStatusSample, t: f64) -> anyhow::Result<()> {
        self.status = s;
        self.taken.push(s);
        let left = left_of(&s, self.clearance_m);
        if self
            .rec()?
            .map_events(t, completed_of(&s), action_of(&s), &left)?
        {
            self.phase = SimPhase::Ended;
        }
        Ok(())
    }

    /// The tick's end: the sample, the step, collisions; journaled when `live`.
    fn end_tick(&mut self, live: bool) -> anyhow::Result<()> {
        if live {
            for s in self.taken.drain(..) {
                self.journal.append(&JournalEntry::Status(s))?;
            }
            self.journal.append(&JournalEntry::Command(self.command))?;
        }
        let (est, v) = (self.estimate, self.command.velocity());
        let (room, mode) = (self.status.room as usize, self.status.mode);
        let Self { rec, sim, .. } = self;
        let rec = rec
            .as_mut()
            .ok_or_else(|| anyhow!("the simulator's record is already finished"))?;
        rec.sample(sim, &est, &v, room, mode)?;
        let collided = sim.step(&[v]);
        self.phase = if rec.after_step(sim, &collided)? {
            SimPhase::Ended
        } else {
            SimPhase::Begin
        };
        Ok(())
    }

    /// Lockstep: sends the tick's pose again when no answer came for [`TICK_RESEND`]; fails
    /// at the deadline, naming who did not answer.
    fn no_answer(&mut self, who: &str) -> anyhow::Result<()> {
        let now = Instant::now();
        if now >= self.deadline {
            bail!(
                "lockstep: {who} did not answer tick {} (t = {:.2} s)",
                self.k,
                self.pose.time_s
            );
        }
        if now.duration_since(self.resent) >= TICK_RESEND {
            tracing::warn!(
                "lockstep: no answer to tick {} in {} ms; sending its pose again",
                self.k,
                TICK_RESEND.as_millis()
            );
            self.pose_out.send(&self.pose)?;
            self.resent = now;
        }
        Ok(())
    }
}

impl Step for SimulatorOp<'_> {
    fn id(&self) -> &str {
        &self.io.node().id
    }

    fn step(&mut self, wait: Duration, _: &Shutdown, _: &mut Others<'_>) -> anyhow::Result<Flow> {
        let mut worked = false;
        loop {
            match self.phase {
                SimPhase::Ended => return Ok(Flow::Ended),
                SimPhase::Begin => {
                    if !self.begin()? {
                        return Ok(Flow::Ended);
                    }
                    let now = Instant::now();
                    (self.sent, self.resent) = (now, now);
                    self.deadline = now + TICK_TIMEOUT;
                    self.pose_out.send(&self.pose)?;
                    if self.first_live {
                        // The wall clock of the mission loop; after a replay, realtime goes on
                        // from the tick it reached.
                        self.first_live = false;
                        self.wall = if self.lockstep {
                            now
                        } else {
                            now.checked_sub(self.dt.mul_f64(self.k as f64))
                                .unwrap_or(now)
                        };
                    }
                    self.phase = if self.lockstep {
                        SimPhase::Status
                    } else {
                        SimPhase::Realtime(self.wall + self.dt.mul_f64((self.k + 1) as f64))
                    };
                    worked = true;
                }
                SimPhase::Status => {
                    let Some(s) = self.status_in.recv_timeout(wait)? else {
                        self.no_answer("the map manager")?;
                        break;
                    };
                    if s.pose_seq != self.k {
                        continue;
                    }
                    s.check()
                        .map_err(|e| anyhow!("map status of tick {}: {e}", self.k))?;
                    self.phase = SimPhase::Command;
                    self.deadline = Instant::now() + TICK_TIMEOUT;
                    self.take_status(s, self.pose.time_s)?;
                    worked = true;
                }
                SimPhase::Command => {
                    let Some(c) = self.cmd_in.recv_timeout(wait)? else {
                        self.no_answer("low-level control")?;
                        break;
                    };
                    if c.pose_seq != self.k {
                        continue;
                    }
                    self.loop_us.push(self.sent.elapsed().as_secs_f64() * 1e6);
                    self.command = c;
                    self.inference_errors = self.inference_errors.max(c.inference_errors);
                    self.end_tick(true)?;
                    worked = true;
                }
                SimPhase::Realtime(deadline) => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if let Some(s) = self
                        .status_in
                        .recv_timeout(left.min(wait).min(Duration::from_millis(2)))?
                        && s.check().is_ok()
                    {
                        self.take_status(s, s.time_s)?;
                        worked = true;
                        if matches!(self.phase, SimPhase::Ended) {
                            continue;
                        }
                    }
                    while let Some(c) = self.cmd_in.recv_timeout(Duration::ZERO)? {
                        self.command = c;
                        self.inference_errors = self.inference_errors.max(c.inference_errors);
                        worked = true;
                    }
                    if Instant::now() < deadline {
                        break;
                    }
                    self.end_tick(true)?;
                    worked = true;
                    // One tick per step: the thread's other operators answer in between.
                    break;
                }
            }
            if !self.lockstep && worked {
                break;
            }
        }
        Ok(if worked { Flow::Worked } else { Flow::Idle })
    }

    fn finish(&mut self) -> anyhow::Result<i32> {
        let interrupted = !matches!(self.phase, SimPhase::Ended);
        let mut rec = self
            .rec
            .take()
            .ok_or_else(|| anyhow!("the simulator's record is already finished"))?;
        rec.set_stack(&self.stack_name, u64::from(self.inference_errors));
        let mut summary = rec.finish(&self.sim, &self.status.belief())?;
        summary.wall_time_s = self.wall.elapsed().as_secs_f64();
        summary.realtime_factor = summary.sim_time_s / summary.wall_time_s.max(1e-9);
        let run_dir = &self.run_dir;
        std::fs::create_dir_all(run_dir)
            .with_context(|| format!("creating {}", run_dir.display()))?;
        let path = run_dir.join("summary.json");
        std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", path.display()))?;
        let stats = LoopStats::of(&mut self.loop_us, summary.sim_time_s, summary.wall_time_s);
        let path = run_dir.join("loop.json");
        std::fs::write(&path, serde_json::to_string_pretty(&stats)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("{}", summary.line());
        if let (Some(p50), Some(p99)) = (stats.pose_to_command_p50_us, stats.pose_to_command_p99_us)
        {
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
}

/// Creates the trace file at `path` (and its folder).
pub fn create_trace(
    path: Option<&Path>,
) -> anyhow::Result<Option<std::io::BufWriter<std::fs::File>>> {
    let Some(path) = path else { return Ok(None) };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(Some(std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    )))
}
