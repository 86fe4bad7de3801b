//! The vehicle node of a graph whose low-level control has `backend: mavlink`: instead of
//! simulating the Iris, it talks MAVLink 2 to a PX4 autopilot ([`scoutflow_mavlink`]). It keeps
//! the simulator node's ports, so nothing else in the graph changes:
//!
//! - `pose` out, once a tick (`clock.dt_s` of wall time): the autopilot's latest estimate
//!   (LOCAL_POSITION_NED and ATTITUDE, in the map's frame through the configured anchor);
//! - `command` in: each low-level command becomes a body-frame velocity setpoint
//!   (SET_POSITION_TARGET_LOCAL_NED, `MAV_FRAME_BODY_NED`). Low-level control sends only what
//!   answers a planner setpoint on this backend, so when the planner stops the link's own
//!   failsafe sees it (hover after 0.5 s, the autopilot's hold mode after 1.5 s);
//! - `status` in: the mission ends when the map manager says it is done (or stuck), or at the
//!   time limit; the vehicle is then handed to the autopilot's hold mode.
//!
//! A realtime clock only (the graph refuses a lockstep one).

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use scoutflow_mavlink::{LinkConfig, MavlinkLink, State, WorldAnchor};
use scoutflow_msg::Pose2;
use scoutflow_runner::MissionConfig;
use scoutflow_transport::{MapStatusSample, PoseSample, VelocitySetpoint};

use crate::Shutdown;
use crate::ports::{Input, NodeIo, Output};

/// How long the autopilot may take to be found and to accept OFFBOARD and arming.
const ENGAGE_TIMEOUT: Duration = Duration::from_secs(20);
/// How long the link keeps running after the hold request, so that it gets through.
const HOLD_GRACE: Duration = Duration::from_millis(1500);
/// An estimate older than this is not sent as the pose (the autopilot went quiet), seconds.
const ESTIMATE_STALE_S: f64 = 0.5;

/// What the MAVLink vehicle node writes to `mavlink.json` in the run folder when its mission
/// ends.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MavlinkSummary {
    /// The autopilot's address.
    pub address: String,
    /// The map manager said the mission is done.
    pub completed: bool,
    /// Mission time at the end (wall seconds since OFFBOARD), seconds.
    pub time_s: f64,
    /// Poses sent to the graph.
    pub poses: u64,
    /// Commands received from low-level control.
    pub commands: u64,
    /// The link's state at the end.
    pub final_state: String,
    /// Every state change of the link, as `time: from -> to`.
    pub transitions: Vec<String>,
}

fn log_transitions(link: &mut MavlinkLink, into: &mut Vec<String>) {
    for t in link.take_transitions() {
        let line = format!("{:.2} s: {:?} -> {:?}", t.time_s, t.from, t.to);
        tracing::info!("mavlink: {line}");
        into.push(line);
    }
}

/// Runs the vehicle node on the MAVLink backend; returns the exit code (0 completed,
/// [`crate::EXIT_NOT_COMPLETED`] at the time limit, [`crate::EXIT_INTERRUPTED`] on a
/// stop request).
pub fn run(
    io: &NodeIo,
    cfg: &MissionConfig,
    address: &str,
    anchor: &str,
    run_dir: &Path,
    shutdown: &Shutdown,
) -> anyhow::Result<i32> {
    let start_pose = cfg
        .map
        .starts
        .get(cfg.start)
        .map(|s| Pose2::new(s.position[0], s.position[1], s.yaw_rad))
        .ok_or_else(|| anyhow!("the map has no start pose {}", cfg.start))?;
    let config = LinkConfig {
        anchor: match anchor {
            "identity" => WorldAnchor::LocalFrameAt(Pose2::default()),
            _ => WorldAnchor::FirstPose(start_pose),
        },
        limits: cfg.limits,
        ..LinkConfig::default()
    };
    let mut link = MavlinkLink::open(address, config)
        .with_context(|| format!("opening the MAVLink link {address:?}"))?;
    let vehicle = io.vehicle().unwrap_or(0);
    let pose_out: Output<PoseSample> = io.output("pose")?;
    let mut cmd_in: Input<VelocitySetpoint> = io.input("command")?;
    let mut status_in: Input<MapStatusSample> = io.input("status")?;
    tracing::info!("vehicle {vehicle}: MAVLink backend on {address}, waiting for the autopilot");
    let mut transitions = Vec::new();
    // Find the autopilot, stream zero setpoints, switch to OFFBOARD and arm.
    link.engage();
    let deadline = Instant::now() + ENGAGE_TIMEOUT;
    while !matches!(link.state(), State::Flying) {
        if shutdown.requested() {
            return Ok(crate::EXIT_INTERRUPTED);
        }
        if let State::Aborted(why) = link.state() {
            log_transitions(&mut link, &mut transitions);
            bail!("the autopilot at {address} refused to fly: {why:?}");
        }
        if Instant::now() > deadline {
            bail!(
                "the autopilot at {address} did not fly within {} s (state {:?}; is PX4 running and sending heartbeats there?)",
                ENGAGE_TIMEOUT.as_secs(),
                link.state()
            );
        }
        link.set_setpoint(scoutflow_msg::BodyVelocity::default());
        link.update()?;
        log_transitions(&mut link, &mut transitions);
        std::thread::sleep(Duration::from_millis(20));
    }
    println!("vehicle {vehicle}: autopilot at {address} in OFFBOARD and armed; the mission starts");
    let dt = Duration::from_secs_f64(cfg.dt_s);
    let start = Instant::now();
    let (mut k, mut poses, mut commands) = (0u64, 0u64, 0u64);
    let mut completed = false;
    let mut interrupted = false;
    loop {
        if shutdown.requested() {
            interrupted = true;
            break;
        }
        let t = start.elapsed().as_secs_f64();
        if t >= cfg.time_limit_s {
            break;
        }
        link.update()?;
        log_transitions(&mut link, &mut transitions);
        if let State::Aborted(why) = link.state() {
            bail!("the MAVLink link aborted: {why:?}");
        }
        if let Some(e) = link.estimate()
            && link.time_s() - e.time_s <= ESTIMATE_STALE_S
        {
            pose_out.send(&PoseSample::new(t, vehicle, k, e.pose, e.vel))?;
            poses += 1;
        }
        // The tick lasts dt of wall time; take what arrives meanwhile.
        let deadline = start + dt.mul_f64((k + 1) as f64);
        while Instant::now() < deadline {
            let left = deadline.saturating_duration_since(Instant::now());
            if let Some(s) = status_in.recv_timeout(left.min(Duration::from_millis(5)))?
                && s.check().is_ok()
                && crate::hosts::mission_ends(&s)
            {
                completed = true;
            }
            while let Some(c) = cmd_in.recv_timeout(Duration::ZERO)? {
                link.set_setpoint(c.velocity());
                commands += 1;
            }
            link.update()?;
        }
        if completed {
            break;
        }
        k += 1;
    }
    // Hand the vehicle to the autopilot: hold where it is.
    link.request_hold();
    let until = Instant::now() + HOLD_GRACE;
    while Instant::now() < until {
        link.update()?;
        std::thread::sleep(Duration::from_millis(20));
    }
    log_transitions(&mut link, &mut transitions);
    let summary = MavlinkSummary {
        address: address.to_string(),
        completed,
        time_s: start.elapsed().as_secs_f64(),
        poses,
        commands,
        final_state: format!("{:?}", link.state()),
        transitions,
    };
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let path = run_dir.join("mavlink.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "vehicle {vehicle} (MAVLink {address}): {} after {:.1} s, {poses} poses, {commands} commands, autopilot {}",
        if completed {
            "mission completed"
        } else if interrupted {
            "interrupted"
        } else {
            "time limit"
        },
        summary.time_s,
        summary.final_state
    );
    Ok(if interrupted {
        crate::EXIT_INTERRUPTED
    } else if completed {
        0
    } else {
        crate::EXIT_NOT_COMPLETED
    })
}
