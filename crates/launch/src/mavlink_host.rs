//! The vehicle node of a graph whose low-level control has `backend: mavlink`: instead of
//! simulating the Iris, it talks MAVLink 2 to a PX4 autopilot ([`scoutflow_mavlink`]). It keeps
//! the simulator node's ports, so nothing else in the graph changes:
//!
//! - `pose` out, once a tick (`clock.dt_s` of wall time): the autopilot's latest estimate
//!   (LOCAL_POSITION_NED and ATTITUDE, in the map's frame through the configured anchor);
//! - `command` in: each low-level command becomes a velocity setpoint (turned by the heading,
//!   SET_POSITION_TARGET_LOCAL_NED with the height held as its z position). Low-level control
//!   sends only what answers a planner setpoint on this backend, so when the planner stops the
//!   link's own failsafe sees it (hover after 0.5 s, the autopilot's hold mode after 1.5 s);
//! - `status` in: the mission ends when the map manager says it is done (or stuck), or at the
//!   time limit; the vehicle is then handed to the autopilot's hold mode.
//!
//! The node waits until the graph consumes its poses, then engages: it takes over only an
//! airborne, armed vehicle in a mode of `takeover_modes`, and arms and takes off a landed one
//! only with `takeoff: true` (`scoutflow_mavlink::OffboardMachine::engage`). Every way the
//! backend gives up ends the mission at once, with an error naming the cause and an exit code
//! of its own: [`crate::EXIT_AUTOPILOT_LOST`] (no heartbeat for `failsafe.link_timeout_s`, an
//! autopilot reboot, a failed serial link), [`crate::EXIT_WOULD_NOT_FLY`] (a vehicle it may
//! not take over or take off, a refused request, not ready in time),
//! [`crate::EXIT_PREEMPTED`] (a pilot, a ground station or PX4's failsafe took the vehicle).
//! `mavlink.json` in the run folder ([`MavlinkRecord`]: the outcome and its cause, every pose
//! sent and command received, the height band, every link state change) is written on every
//! exit, failures included, and `--trace` writes the mission's trace (the runner's format; the
//! `pose` of a sample is the autopilot's estimate, there being no truth to record).
//!
//! A realtime clock only (the graph refuses a lockstep one).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use scoutflow_graph::{Graph, MavlinkAnchor};
use scoutflow_mavlink::{AbortReason, HoldReason, LinkConfig, MavlinkLink, State};
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_runner::{MissionConfig, TraceHeader, TraceRecord, TraceSample};
use scoutflow_transport::{MapStatusSample, PoseSample, VelocitySetpoint};
use serde::{Deserialize, Serialize};

use crate::Shutdown;
use crate::ports::{Input, NodeIo, Output, wait_connected};

/// How long the autopilot may take to be found and to accept OFFBOARD (a take-off adds its
/// own `takeoff_timeout_s`).
pub const ENGAGE_TIMEOUT: Duration = Duration::from_secs(20);
/// How long the link keeps running at the end of a mission for the hold request to be
/// acknowledged.
pub const HOLD_GRACE: Duration = Duration::from_millis(1500);
/// The same on a stop request (Ctrl-C, SIGTERM, the launcher gone): every node must be gone
/// within a second of its launcher.
pub const STOP_HOLD_GRACE: Duration = Duration::from_millis(400);
/// An estimate older than this is not sent as the pose (the autopilot went quiet), seconds.
const ESTIMATE_STALE_S: f64 = 0.5;
/// The most poses and commands `mavlink.json` keeps each (about 2.7 hours of poses at 20 Hz);
/// the rest are counted in `dropped`.
pub const MAX_RECORDED: usize = 200_000;

/// Where a vehicle's MAVLink backend is and how it flies: the graph's `config.mavlink`.
#[derive(Debug, Clone, PartialEq)]
pub struct Backend {
    /// The autopilot's address.
    pub address: String,
    /// Where the autopilot's local frame sits in the map.
    pub anchor: MavlinkAnchor,
    /// The link's configuration (its anchor and limits are set from the mission here).
    pub link: LinkConfig,
}

/// How a MAVLink mission ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The map manager said the mission is done.
    Completed,
    /// The mission's time limit.
    TimeLimit,
    /// A stop request (Ctrl-C, SIGTERM, the launcher gone).
    Interrupted,
    /// The autopilot went quiet, rebooted, or its serial link failed.
    AutopilotLost,
    /// The vehicle could not or might not be flown (see the cause).
    WouldNotFly,
    /// Someone else took the vehicle (a mode change or a disarm the backend did not ask for).
    Preempted,
    /// An error of this node (transport, files).
    Failed,
}

impl Outcome {
    /// The node's exit code for it.
    pub fn exit_code(self) -> i32 {
        match self {
            Self::Completed => 0,
            Self::TimeLimit => crate::EXIT_NOT_COMPLETED,
            Self::Interrupted => crate::EXIT_INTERRUPTED,
            Self::AutopilotLost => crate::EXIT_AUTOPILOT_LOST,
            Self::WouldNotFly => crate::EXIT_WOULD_NOT_FLY,
            Self::Preempted => crate::EXIT_PREEMPTED,
            Self::Failed => 1,
        }
    }

    /// Its name in `mavlink.json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::TimeLimit => "time-limit",
            Self::Interrupted => "interrupted",
            Self::AutopilotLost => "autopilot-lost",
            Self::WouldNotFly => "would-not-fly",
            Self::Preempted => "preempted",
            Self::Failed => "failed",
        }
    }
}

/// One pose sent to the graph.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Mission time, seconds.
    pub t: f64,
    /// Tick.
    pub seq: u64,
    /// World pose x, metres.
    pub x_m: f64,
    /// World pose y, metres.
    pub y_m: f64,
    /// Heading, radians counter-clockwise from world +x.
    pub yaw_rad: f64,
    /// Body velocity forward, metres per second.
    pub vx_mps: f64,
    /// Body velocity left, metres per second.
    pub vy_mps: f64,
    /// Yaw rate, counter-clockwise, radians per second.
    pub yaw_rate_radps: f64,
    /// The estimate's height above the autopilot's local origin, metres.
    pub altitude_m: f64,
    /// The height held: above the floor once the downward rangefinder placed it (see
    /// [`MavlinkRecord::height_reference`]), else `altitude_m`, metres.
    pub height_m: f64,
    /// The downward rangefinder's latest height above the floor, if a fresh one, metres.
    pub range_m: Option<f64>,
    /// The height target of the setpoints then (above the same reference), metres.
    pub altitude_target_m: Option<f64>,
}

/// One command received from low-level control.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    /// Mission time when it arrived, seconds.
    pub t: f64,
    /// The tick it answers.
    pub pose_seq: u64,
    /// Forward, metres per second.
    pub vx_mps: f64,
    /// Left, metres per second.
    pub vy_mps: f64,
    /// Yaw rate, counter-clockwise, radians per second.
    pub yaw_rate_radps: f64,
}

/// The height flown while the target was the hold altitude (the take-over's descent or climb
/// to it left out).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AltitudeBand {
    /// The hold altitude, metres above the reference (the floor or the local origin).
    pub target_m: f64,
    /// Lowest height, metres.
    pub min_m: f64,
    /// Highest height, metres.
    pub max_m: f64,
    /// Largest distance from the target, metres.
    pub max_error_m: f64,
    /// Estimates counted.
    pub samples: u64,
}

/// What the MAVLink vehicle node writes to `mavlink.json` in the run folder, on every exit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MavlinkRecord {
    /// The autopilot's address.
    pub address: String,
    /// How the mission ended.
    pub outcome: Outcome,
    /// Why, in words, when the backend gave up or failed.
    pub cause: Option<String>,
    /// The node's exit code.
    pub exit_code: i32,
    /// Whether the mission started (the vehicle flew in OFFBOARD).
    pub started: bool,
    /// The map manager said the mission is done.
    pub completed: bool,
    /// Mission time at the end (wall seconds since OFFBOARD), seconds.
    pub time_s: f64,
    /// The hold altitude, metres above the reference.
    pub hold_altitude_m: f64,
    /// What heights are measured from at the end: `rangefinder` (the floor, placed by the
    /// autopilot's downward rangefinder) or `estimate` (the autopilot's local origin).
    pub height_reference: String,
    /// The height flown at the hold altitude, if the vehicle got there.
    pub altitude: Option<AltitudeBand>,
    /// Poses sent to the graph.
    pub poses_sent: u64,
    /// Commands received from low-level control.
    pub commands_received: u64,
    /// Poses and commands not kept in `poses` and `commands` (past [`MAX_RECORDED`]).
    pub dropped: u64,
    /// Whether the autopilot acknowledged the hold at the end (accepted or shown).
    pub held_at_end: bool,
    /// Arming requests sent (0 unless `takeoff: true` found the vehicle on the ground).
    pub arm_requests: u64,
    /// The link's state at the end.
    pub final_state: String,
    /// Every state change of the link, as `time: from -> to`.
    pub transitions: Vec<String>,
    /// Every pose sent to the graph.
    pub poses: Vec<PoseRecord>,
    /// Every command received.
    pub commands: Vec<CommandRecord>,
}

/// The part of `mavlink.json` the launcher reports ([`crate::supervisor::LaunchReport`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MavlinkEnd {
    /// The autopilot's address.
    pub address: String,
    /// How the mission ended.
    pub outcome: Outcome,
    /// Why.
    pub cause: Option<String>,
    /// The node's exit code.
    pub exit_code: i32,
    /// The link's state at the end.
    pub final_state: String,
    /// The height band.
    pub altitude: Option<AltitudeBand>,
}

impl MavlinkRecord {
    fn new(backend: &Backend) -> Self {
        Self {
            address: backend.address.clone(),
            outcome: Outcome::Failed,
            cause: None,
            exit_code: 1,
            started: false,
            completed: false,
            time_s: 0.0,
            hold_altitude_m: backend.link.hold_altitude_m,
            height_reference: "estimate".to_string(),
            altitude: None,
            poses_sent: 0,
            commands_received: 0,
            dropped: 0,
            held_at_end: false,
            arm_requests: 0,
            final_state: "not opened".to_string(),
            transitions: Vec::new(),
            poses: Vec::new(),
            commands: Vec::new(),
        }
    }

    fn pose(&mut self, p: PoseRecord) {
        self.poses_sent += 1;
        if self.poses.len() < MAX_RECORDED {
            self.poses.push(p);
        } else {
            self.dropped += 1;
        }
    }

    fn command(&mut self, c: CommandRecord) {
        self.commands_received += 1;
        if self.commands.len() < MAX_RECORDED {
            self.commands.push(c);
        } else {
            self.dropped += 1;
        }
    }

    fn altitude(&mut self, target: f64, h: f64) {
        let b = self.altitude.get_or_insert(AltitudeBand {
            target_m: target,
            min_m: h,
            max_m: h,
            max_error_m: 0.0,
            samples: 0,
        });
        b.min_m = b.min_m.min(h);
        b.max_m = b.max_m.max(h);
        b.max_error_m = b.max_error_m.max((h - target).abs());
        b.samples += 1;
    }

    /// Reads the end of a mission from a `mavlink.json`.
    pub fn read_end(path: &Path) -> Option<MavlinkEnd> {
        let text = std::fs::read_to_string(path).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// A line on stdout that cannot panic (the launcher that reads it may be gone).
fn say(line: &str) {
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// The mission's trace (`--trace`), in the runner's format. A write error stops the trace
/// with a warning; the flight goes on.
struct Tracer {
    out: Option<BufWriter<File>>,
    path: std::path::PathBuf,
}

impl Tracer {
    fn create(path: &Path, cfg: &MissionConfig, graph: &Graph) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut t = Self {
            out: Some(BufWriter::new(file)),
            path: path.to_path_buf(),
        };
        let (search, transit, guard) = crate::hosts::local_planner_config(graph);
        let planner = crate::policies::planner(&search, transit.as_deref(), cfg.limits)
            .map(|(_, name)| name)
            .unwrap_or_else(|e| format!("unknown ({e})"));
        let global = cfg
            .global_planner_name
            .clone()
            .unwrap_or_else(|| format!("{:?}", cfg.global_planner).to_lowercase());
        t.write(&TraceRecord::Header(TraceHeader {
            version: 1,
            map: cfg.map.name.clone(),
            model: "mavlink".to_string(),
            noisy: false,
            seed: cfg.seed,
            planner: if guard {
                format!("{planner}+guard")
            } else {
                planner
            },
            global_planner: global,
            dt_s: cfg.dt_s,
            view_radius_m: cfg.world.view_radius_m,
            body_radius_m: cfg.world.body_radius_m,
            search_threshold: cfg.map_manager.search_threshold,
        }));
        Ok(t)
    }

    fn write(&mut self, rec: &TraceRecord) {
        let Some(w) = self.out.as_mut() else {
            return;
        };
        let res = serde_json::to_writer(&mut *w, rec)
            .map_err(std::io::Error::from)
            .and_then(|()| w.write_all(b"\n"));
        if let Err(e) = res {
            tracing::warn!("trace {}: {e}; no more trace", self.path.display());
            self.out = None;
        }
    }

    fn event(&mut self, t: f64, what: String) {
        self.write(&TraceRecord::Event {
            t,
            what,
            room: None,
            reason: None,
        });
    }

    fn finish(&mut self, summary: serde_json::Value) {
        self.write(&TraceRecord::Summary(summary));
        if let Some(mut w) = self.out.take()
            && let Err(e) = w.flush()
        {
            tracing::warn!("trace {}: {e}", self.path.display());
        }
    }
}

/// How one flight ended, before the hand-over.
struct End {
    outcome: Outcome,
    cause: Option<String>,
}

impl End {
    fn of(outcome: Outcome) -> Self {
        Self {
            outcome,
            cause: None,
        }
    }

    fn because(outcome: Outcome, cause: String) -> Self {
        Self {
            outcome,
            cause: Some(cause),
        }
    }
}

/// The link's transitions since the last call: logged, recorded, traced (at mission time
/// `t`).
fn log_transitions(
    link: &mut MavlinkLink,
    rec: &mut MavlinkRecord,
    tracer: &mut Option<Tracer>,
    t: f64,
) {
    for tr in link.take_transitions() {
        let line = format!("{:.2} s: {:?} -> {:?}", tr.time_s, tr.from, tr.to);
        tracing::info!("mavlink: {line}");
        if let Some(tracer) = tracer.as_mut() {
            tracer.event(t, format!("link {:?} -> {:?}", tr.from, tr.to));
        }
        rec.transitions.push(line);
    }
}

/// Whether the backend gave up, and why.
fn gave_up(link: &MavlinkLink, address: &str) -> Option<End> {
    let timeout = link.machine().config().failsafe.link_timeout_s;
    let lost = || {
        End::because(
            Outcome::AutopilotLost,
            format!(
                "the autopilot at {address} is lost: no heartbeat for {timeout:.1} s (failsafe.link_timeout_s)"
            ),
        )
    };
    match link.state() {
        State::Aborted(AbortReason::Rebooted) => Some(End::because(
            Outcome::AutopilotLost,
            format!("the autopilot at {address} rebooted (its clock went back)"),
        )),
        State::Aborted(why) => Some(End::because(
            Outcome::WouldNotFly,
            format!("the autopilot at {address} is not flown: {why}"),
        )),
        State::Preempted { mode, armed } => Some(End::because(
            Outcome::Preempted,
            format!(
                "the vehicle at {address} was taken from the mission: it is in {mode}, {} (a pilot, a ground station or PX4's own failsafe)",
                if armed { "armed" } else { "disarmed" }
            ),
        )),
        State::Hold(HoldReason::LinkQuiet) => Some(lost()),
        _ if link.autopilot().is_some() && link.link_quiet() => Some(lost()),
        _ => None,
    }
}

/// What an engagement that did not fly in time was waiting for.
fn waiting_for(link: &MavlinkLink) -> String {
    match (link.autopilot(), link.estimate(), link.state()) {
        (None, _, _) => {
            "no heartbeat from an autopilot (is PX4 running and sending there?)".to_string()
        }
        (Some(_), None, _) => {
            "no position estimate (LOCAL_POSITION_NED and ATTITUDE) from the autopilot".to_string()
        }
        (Some(a), Some(e), State::Standby) => format!(
            "the vehicle's state: {}, {}, {:.2} m, {}",
            a.mode,
            if a.armed { "armed" } else { "disarmed" },
            e.altitude_m,
            a.landed
                .map_or("no landed state yet".to_string(), |(l, _)| l.to_string())
        ),
        (Some(_), Some(e), s) => format!("{s} at {:.2} m", e.altitude_m),
    }
}

/// Hands the vehicle to the autopilot's hold mode where this backend commanded it, nobody else
/// has taken it and it is armed; waits up to `grace` for the autopilot to acknowledge. Whether
/// it did.
fn hand_over(
    link: &mut MavlinkLink,
    outcome: Outcome,
    rec: &mut MavlinkRecord,
    tracer: &mut Option<Tracer>,
    t: f64,
) -> bool {
    let armed = link.autopilot().is_some_and(|a| a.armed);
    if outcome == Outcome::Preempted || !link.machine().commanded() || !armed {
        return false;
    }
    // A lost link asks for hold already, and keeps saying why.
    if link.state() != State::Hold(HoldReason::LinkQuiet) {
        link.request_hold();
    }
    let grace = match outcome {
        Outcome::Completed | Outcome::TimeLimit | Outcome::WouldNotFly => HOLD_GRACE,
        _ => STOP_HOLD_GRACE,
    };
    let until = Instant::now() + grace;
    let mut held = false;
    while Instant::now() < until {
        if link.update().is_err() {
            break;
        }
        if link.machine().hold_acknowledged() {
            held = true;
            // One more update, so the last setpoint and heartbeat go out.
            let _ = link.update();
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    log_transitions(link, rec, tracer, t);
    held
}

/// Runs the vehicle node on the MAVLink backend; returns the exit code ([`Outcome::exit_code`]).
/// `mavlink.json` is written on every return, errors included.
pub fn run(
    graph: &Arc<Graph>,
    node_id: &str,
    cfg: &MissionConfig,
    backend: &Backend,
    run_dir: &Path,
    trace: Option<&Path>,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let mut rec = MavlinkRecord::new(backend);
    let mut link: Option<MavlinkLink> = None;
    let mut tracer: Option<Tracer> = None;
    let mut clock: Option<Instant> = None;
    let result = fly(
        &mut rec,
        &mut link,
        &mut tracer,
        &mut clock,
        graph,
        node_id,
        cfg,
        backend,
        trace,
        shutdown,
    );
    let t = clock.map_or(0.0, |c| c.elapsed().as_secs_f64());
    let end = match &result {
        Ok(end) => End {
            outcome: end.outcome,
            cause: end.cause.clone(),
        },
        Err(e) => End::because(Outcome::Failed, format!("{e:#}")),
    };
    if let Some(cause) = &end.cause {
        tracing::error!(
            "MAVLink backend: {cause}; the mission ends ({})",
            end.outcome.name()
        );
    }
    if let Some(l) = link.as_mut() {
        rec.held_at_end = hand_over(l, end.outcome, &mut rec, &mut tracer, t);
        rec.final_state = format!("{:?}", l.state());
        rec.arm_requests = l.counters().arm_requests;
    }
    rec.outcome = end.outcome;
    rec.cause = end.cause;
    rec.exit_code = end.outcome.exit_code();
    rec.completed = end.outcome == Outcome::Completed;
    rec.time_s = t;
    if let Some(tr) = tracer.as_mut() {
        tr.event(t, format!("end {}", end.outcome.name()));
        tr.finish(serde_json::json!({
            "backend": "mavlink",
            "address": rec.address,
            "outcome": rec.outcome,
            "cause": rec.cause,
            "time_s": rec.time_s,
            "altitude": rec.altitude,
            "final_state": rec.final_state,
        }));
    }
    let written = write_record(run_dir, &rec);
    if let Err(e) = &written {
        tracing::error!("{e:#}");
    }
    let vehicle = graph
        .node(node_id)
        .and_then(|n| graph.machines.iter().find(|m| m.id == n.machine))
        .and_then(|m| m.vehicle)
        .unwrap_or(0);
    say(&format!(
        "vehicle {vehicle} (MAVLink {}): {}{} after {:.1} s; {} poses, {} commands; autopilot {}{}",
        backend.address,
        rec.outcome.name(),
        rec.cause
            .as_deref()
            .map(|c| format!(" ({c})"))
            .unwrap_or_default(),
        rec.time_s,
        rec.poses_sent,
        rec.commands_received,
        rec.final_state,
        rec.altitude
            .map(|b| format!(
                "; height {:.2}-{:.2} m for a target of {:.2} m",
                b.min_m, b.max_m, b.target_m
            ))
            .unwrap_or_default()
    ));
    result?;
    written?;
    Ok(rec.exit_code)
}

fn write_record(run_dir: &Path, rec: &MavlinkRecord) -> anyhow::Result<()> {
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let path = run_dir.join("mavlink.json");
    std::fs::write(&path, serde_json::to_string(rec)?)
        .with_context(|| format!("writing {}", path.display()))
}

#[allow(clippy::too_many_arguments)]
fn fly(
    rec: &mut MavlinkRecord,
    link_slot: &mut Option<MavlinkLink>,
    tracer: &mut Option<Tracer>,
    clock: &mut Option<Instant>,
    graph: &Arc<Graph>,
    node_id: &str,
    cfg: &MissionConfig,
    backend: &Backend,
    trace: Option<&Path>,
    shutdown: &Shutdown,
) -> anyhow::Result<End> {
    let address = backend.address.as_str();
    let start_pose = cfg
        .map
        .starts
        .get(cfg.start)
        .map(|s| Pose2::new(s.position[0], s.position[1], s.yaw_rad))
        .ok_or_else(|| anyhow!("the map has no start pose {}", cfg.start))?;
    let mut config = backend.link.clone();
    config.anchor = match &backend.anchor {
        MavlinkAnchor::Start => scoutflow_mavlink::WorldAnchor::FirstPose(start_pose),
        MavlinkAnchor::Fixed(a) => *a,
    };
    config.limits = cfg.limits;
    config
        .check()
        .with_context(|| format!("config.mavlink of {node_id}"))?;
    if let Some(path) = trace {
        *tracer = Some(Tracer::create(path, cfg, graph)?);
    }
    let io = NodeIo::open(Arc::clone(graph), node_id, false)?;
    let vehicle = io.vehicle().unwrap_or(0);
    let pose_out: Output<PoseSample> = io.output("pose")?;
    let mut cmd_in: Input<VelocitySetpoint> = io.input("command")?;
    let mut status_in: Input<MapStatusSample> = io.input("status")?;
    // The graph first: no vehicle is taken over before its planners listen.
    if let Err(e) = wait_connected(
        node_id,
        &[("pose", &|| pose_out.connected())],
        crate::hosts::CONNECT_TIMEOUT,
        shutdown,
    ) {
        if shutdown.requested() {
            return Ok(End::of(Outcome::Interrupted));
        }
        return Err(e);
    }
    let takeoff = config.takeoff;
    let takeoff_timeout = config.takeoff_timeout_s;
    let modes = config.takeover_mode_names();
    let hold_altitude = config.hold_altitude_m;
    let link = link_slot.insert(
        MavlinkLink::open(address, config)
            .with_context(|| format!("opening the MAVLink link {address:?}"))?,
    );
    say(&format!(
        "vehicle {vehicle}: MAVLink backend on {address}, waiting for the autopilot: an airborne, armed vehicle in {modes} is taken over{}; the height held is {hold_altitude:.2} m",
        if takeoff {
            "; one on the ground is armed and taken off (takeoff: true)"
        } else {
            "; one on the ground is refused (takeoff: false)"
        }
    ));
    // Engage: find the autopilot, check that the vehicle may be flown (taking off first where
    // allowed), stream, switch to OFFBOARD.
    link.engage();
    let engage_for = ENGAGE_TIMEOUT
        + if takeoff {
            Duration::from_secs_f64(takeoff_timeout)
        } else {
            Duration::ZERO
        };
    let deadline = Instant::now() + engage_for;
    while !matches!(link.state(), State::Flying) {
        if shutdown.requested() {
            return Ok(End::of(Outcome::Interrupted));
        }
        if let Some(end) = gave_up(link, address) {
            log_transitions(link, rec, tracer, 0.0);
            return Ok(end);
        }
        if Instant::now() > deadline {
            return Ok(End::because(
                Outcome::WouldNotFly,
                format!(
                    "the autopilot at {address} did not fly within {:.0} s: waiting for {}",
                    engage_for.as_secs_f64(),
                    waiting_for(link)
                ),
            ));
        }
        link.set_setpoint(BodyVelocity::default());
        if let Err(e) = link.update() {
            return Ok(End::because(Outcome::AutopilotLost, e.to_string()));
        }
        log_transitions(link, rec, tracer, 0.0);
        // The planners answer nothing yet (no pose was sent); drop what a restart left.
        while cmd_in.recv_timeout(Duration::ZERO)?.is_some() {}
        std::thread::sleep(Duration::from_millis(20));
    }
    rec.started = true;
    say(&format!(
        "vehicle {vehicle}: autopilot at {address} in OFFBOARD and armed at {:.2} m; the mission starts",
        link.machine().height_m().unwrap_or(f64::NAN)
    ));
    let dt = Duration::from_secs_f64(cfg.dt_s);
    let start = Instant::now();
    *clock = Some(start);
    let mut k = 0u64;
    let mut status = MapStatusSample::default();
    let mut command = BodyVelocity::default();
    loop {
        let t = start.elapsed().as_secs_f64();
        if shutdown.requested() {
            return Ok(End::of(Outcome::Interrupted));
        }
        if t >= cfg.time_limit_s {
            return Ok(End::of(Outcome::TimeLimit));
        }
        if let Err(e) = link.update() {
            return Ok(End::because(Outcome::AutopilotLost, e.to_string()));
        }
        log_transitions(link, rec, tracer, t);
        if let Some(end) = gave_up(link, address) {
            return Ok(end);
        }
        if let Some(e) = link.estimate().copied()
            && link.time_s() - e.time_s <= ESTIMATE_STALE_S
        {
            pose_out.send(&PoseSample::new(t, vehicle, k, e.pose, e.vel))?;
            let target = link.machine().altitude_target_m();
            let height = link.machine().height_m().unwrap_or(e.altitude_m);
            if link.machine().floor_m().is_some() {
                "rangefinder".clone_into(&mut rec.height_reference);
            }
            rec.pose(PoseRecord {
                t,
                seq: k,
                x_m: e.pose.x_m,
                y_m: e.pose.y_m,
                yaw_rad: e.pose.yaw_rad,
                vx_mps: e.vel.vx_mps,
                vy_mps: e.vel.vy_mps,
                yaw_rate_radps: e.vel.yaw_rate_radps,
                altitude_m: e.altitude_m,
                height_m: height,
                range_m: link.machine().range_m(link.time_s()),
                altitude_target_m: target,
            });
            if matches!(link.state(), State::Flying | State::Hover)
                && target.is_some_and(|h| (h - hold_altitude).abs() < 1e-6)
            {
                rec.altitude(hold_altitude, height);
            }
            if let Some(tr) = tracer.as_mut() {
                let pose = [e.pose.x_m, e.pose.y_m, e.pose.yaw_rad];
                tr.write(&TraceRecord::Sample(TraceSample {
                    t,
                    pose,
                    est: pose,
                    vel: e.vel.to_array(),
                    sp: command.to_array(),
                    room: status.room as usize,
                    mode: status.mode,
                }));
            }
        }
        // The tick lasts dt of wall time; take what arrives meanwhile.
        let deadline = start + dt.mul_f64((k + 1) as f64);
        let mut done = false;
        while Instant::now() < deadline {
            let left = deadline.saturating_duration_since(Instant::now());
            if let Some(s) = status_in.recv_timeout(left.min(Duration::from_millis(5)))?
                && s.check().is_ok()
            {
                status = s;
                if crate::hosts::mission_ends(&s) {
                    done = true;
                }
            }
            while let Some(c) = cmd_in.recv_timeout(Duration::ZERO)? {
                command = c.velocity();
                link.set_setpoint(command);
                rec.command(CommandRecord {
                    t: start.elapsed().as_secs_f64(),
                    pose_seq: c.pose_seq,
                    vx_mps: command.vx_mps,
                    vy_mps: command.vy_mps,
                    yaw_rate_radps: command.yaw_rate_radps,
                });
            }
            if let Err(e) = link.update() {
                return Ok(End::because(Outcome::AutopilotLost, e.to_string()));
            }
            if shutdown.requested() {
                break;
            }
        }
        if done {
            return Ok(End::of(Outcome::Completed));
        }
        k += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_have_their_own_exit_codes_and_names() {
        let all = [
            Outcome::Completed,
            Outcome::TimeLimit,
            Outcome::Interrupted,
            Outcome::AutopilotLost,
            Outcome::WouldNotFly,
            Outcome::Preempted,
            Outcome::Failed,
        ];
        let codes: std::collections::BTreeSet<i32> = all.iter().map(|o| o.exit_code()).collect();
        assert_eq!(codes.len(), all.len(), "one code each");
        for o in all {
            let json = serde_json::to_string(&o).unwrap_or_default();
            assert_eq!(json, format!("\"{}\"", o.name()));
        }
        assert_eq!(
            Outcome::AutopilotLost.exit_code(),
            crate::EXIT_AUTOPILOT_LOST
        );
    }

    #[test]
    fn the_record_keeps_poses_and_commands_up_to_its_bound() {
        let backend = Backend {
            address: "udpin:127.0.0.1:1".into(),
            anchor: MavlinkAnchor::Start,
            link: LinkConfig::default(),
        };
        let mut rec = MavlinkRecord::new(&backend);
        let p = PoseRecord {
            t: 0.0,
            seq: 0,
            x_m: 1.0,
            y_m: 2.0,
            yaw_rad: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            yaw_rate_radps: 0.0,
            altitude_m: 1.4,
            height_m: 1.4,
            range_m: None,
            altitude_target_m: Some(1.5),
        };
        for _ in 0..(MAX_RECORDED + 3) {
            rec.pose(p);
        }
        assert_eq!(
            (rec.poses.len(), rec.poses_sent, rec.dropped),
            (MAX_RECORDED, MAX_RECORDED as u64 + 3, 3)
        );
        rec.altitude(1.5, 1.4);
        rec.altitude(1.5, 1.7);
        let b = rec.altitude.unwrap_or_else(|| panic!("a band"));
        assert!((b.min_m - 1.4).abs() < 1e-12 && (b.max_m - 1.7).abs() < 1e-12);
        assert!((b.max_error_m - 0.2).abs() < 1e-9 && b.samples == 2);
        let end: MavlinkEnd =
            serde_json::from_str(&serde_json::to_string(&rec).unwrap_or_default())
                .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(end.outcome, Outcome::Failed);
    }
}
