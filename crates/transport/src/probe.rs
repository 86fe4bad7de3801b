//! Pose-to-command round-trip probes over both transports: an echo side (stands in for the
//! local planner: answers every pose with a command) and a measuring side (stands in for the
//! simulator: sends a pose, waits for the command). The latency bench and the two-process tests
//! use them; a launcher can use them as a health check. Every wait is bounded.

use std::time::{Duration, Instant};

use scoutflow_msg::{BodyVelocity, LocalAction, Pose2};
use zenoh::Session;

use crate::offboard::{OffboardError, WirePublisher, WireSubscriber};
use crate::onboard::{OnboardError, OnboardNode, VehicleScope};
use crate::payload::{ActionCommand, PoseSample};

/// The pose sequence number that tells an echo side to stop.
pub const STOP_SEQ: u64 = u64::MAX;

/// Why a probe failed.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    /// On-board transport error.
    #[error(transparent)]
    Onboard(#[from] OnboardError),
    /// Off-board transport error.
    #[error(transparent)]
    Offboard(#[from] OffboardError),
    /// The other side did not answer in time.
    #[error("no answer to pose {seq} within {timeout:?}")]
    Timeout {
        /// The pose sequence number.
        seq: u64,
        /// The wait.
        timeout: Duration,
    },
}

/// What an echo side did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EchoReport {
    /// Poses answered.
    pub answered: u64,
    /// Frames dropped as undecodable (Zenoh only).
    pub dropped: u64,
}

pub use crate::probe_msg::{ProbeCommand, ProbePose};

/// The echo side's stand-in planner: steer back towards the origin (0.1 per metre).
pub fn answer(pose: Pose2) -> LocalAction {
    LocalAction {
        dvx_mps: (-0.1 * pose.x_m) as f32,
        dvy_mps: (-0.1 * pose.y_m) as f32,
        dyaw_rate_radps: 0.0,
    }
}

fn probe_pose(seq: u64) -> (Pose2, BodyVelocity) {
    let t = seq as f64 * 0.01;
    (
        Pose2::new(t.cos(), t.sin(), t),
        BodyVelocity::new(0.5, 0.0, 0.1),
    )
}

/// The Zenoh keys of the probe: `scoutflow/<mission>/probe/uav<id>/{pose,command}`.
pub fn probe_keys(scope: &VehicleScope) -> (String, String) {
    let base = format!(
        "scoutflow/{}/probe/uav{}",
        scope.mission(),
        scope.vehicle_id()
    );
    (format!("{base}/pose"), format!("{base}/command"))
}

/// Echo side over iceoryx2: answers poses until [`STOP_SEQ`] or until none came for `idle`.
pub fn ipc_echo(scope: &VehicleScope, idle: Duration) -> Result<EchoReport, ProbeError> {
    let node = OnboardNode::create(scope, "probe_echo")?;
    let poses = node.subscriber::<PoseSample>()?;
    let commands = node.publisher::<ActionCommand>()?;
    let mut answered = 0;
    while let Some(p) = poses.recv_timeout(idle)? {
        if p.seq == STOP_SEQ {
            break;
        }
        commands.send(ActionCommand::new(
            p.time_s,
            p.vehicle_id,
            p.seq,
            answer(p.pose()),
        ))?;
        answered += 1;
    }
    Ok(EchoReport {
        answered,
        dropped: 0,
    })
}

/// Measuring side over iceoryx2: waits (at most `connect`) for the echo side, then makes `n`
/// round trips `gap` apart and returns their durations; finally tells the echo side to stop.
pub fn ipc_round_trips(
    scope: &VehicleScope,
    n: usize,
    gap: Duration,
    connect: Duration,
) -> Result<Vec<Duration>, ProbeError> {
    let node = OnboardNode::create(scope, "probe_measure")?;
    let poses = node.publisher::<PoseSample>()?;
    let commands = node.subscriber::<ActionCommand>()?;
    let send = |seq: u64| {
        let (pose, vel) = probe_pose(seq);
        poses.send(PoseSample::new(
            seq as f64,
            scope.vehicle_id(),
            seq,
            pose,
            vel,
        ))
    };
    let wait_for = |seq: u64, timeout: Duration| -> Result<bool, ProbeError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match commands.recv_timeout(left)? {
                Some(c) if c.pose_seq == seq => return Ok(true),
                Some(_) => continue,
                None => return Ok(false),
            }
        }
    };
    // Handshake: resend the first pose until an answer comes back.
    let start = Instant::now();
    let mut seq = 0;
    loop {
        send(seq)?;
        if wait_for(seq, Duration::from_millis(50))? {
            break;
        }
        if start.elapsed() > connect {
            return Err(ProbeError::Timeout {
                seq,
                timeout: connect,
            });
        }
        seq += 1;
    }
    let timeout = Duration::from_secs(2);
    let mut rtts = Vec::with_capacity(n);
    for _ in 0..n {
        std::thread::sleep(gap);
        seq += 1;
        let t0 = Instant::now();
        send(seq)?;
        if !wait_for(seq, timeout)? {
            return Err(ProbeError::Timeout { seq, timeout });
        }
        rtts.push(t0.elapsed());
    }
    send(STOP_SEQ)?;
    Ok(rtts)
}

/// Echo side over Zenoh: answers poses until [`STOP_SEQ`] or until none came for `idle`.
pub fn zenoh_echo(
    session: &Session,
    scope: &VehicleScope,
    idle: Duration,
) -> Result<EchoReport, ProbeError> {
    let (pose_key, command_key) = probe_keys(scope);
    let poses = WireSubscriber::<ProbePose>::declare(session, &pose_key)?;
    let commands = WirePublisher::<ProbeCommand>::declare(session, &command_key)?;
    let mut answered = 0;
    while let Some((_, p)) = poses.recv_timeout(idle)? {
        if p.seq == STOP_SEQ {
            break;
        }
        commands.send(&ProbeCommand {
            pose_seq: p.seq,
            action: answer(p.pose),
        })?;
        answered += 1;
    }
    Ok(EchoReport {
        answered,
        dropped: poses.drops().total(),
    })
}

/// Measuring side over Zenoh, as [`ipc_round_trips`].
pub fn zenoh_round_trips(
    session: &Session,
    scope: &VehicleScope,
    n: usize,
    gap: Duration,
    connect: Duration,
) -> Result<Vec<Duration>, ProbeError> {
    let (pose_key, command_key) = probe_keys(scope);
    let poses = WirePublisher::<ProbePose>::declare(session, &pose_key)?;
    let commands = WireSubscriber::<ProbeCommand>::declare(session, &command_key)?;
    let send = |seq: u64| {
        let (pose, vel) = probe_pose(seq);
        poses.send(&ProbePose {
            seq,
            time_s: seq as f64,
            pose,
            vel,
        })
    };
    let wait_for = |seq: u64, timeout: Duration| -> Result<bool, ProbeError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match commands.recv_timeout(left)? {
                Some((_, c)) if c.pose_seq == seq => return Ok(true),
                Some(_) => continue,
                None => return Ok(false),
            }
        }
    };
    let start = Instant::now();
    let mut seq = 0;
    loop {
        send(seq)?;
        if wait_for(seq, Duration::from_millis(100))? {
            break;
        }
        if start.elapsed() > connect {
            return Err(ProbeError::Timeout {
                seq,
                timeout: connect,
            });
        }
        seq += 1;
    }
    let timeout = Duration::from_secs(2);
    let mut rtts = Vec::with_capacity(n);
    for _ in 0..n {
        std::thread::sleep(gap);
        seq += 1;
        let t0 = Instant::now();
        send(seq)?;
        if !wait_for(seq, timeout)? {
            return Err(ProbeError::Timeout { seq, timeout });
        }
        rtts.push(t0.elapsed());
    }
    send(STOP_SEQ)?;
    Ok(rtts)
}

/// The `q`-quantile (0 to 1) of durations, by nearest rank; `None` when empty.
pub fn quantile(samples: &[Duration], q: f64) -> Option<Duration> {
    if samples.is_empty() {
        return None;
    }
    let mut sorted = samples.to_vec();
    sorted.sort();
    let rank = (q.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize;
    sorted.get(rank.saturating_sub(1)).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_by_nearest_rank() {
        let ms = |v: u64| Duration::from_millis(v);
        let s: Vec<Duration> = (1..=100).rev().map(ms).collect();
        assert_eq!(quantile(&s, 0.5), Some(ms(50)));
        assert_eq!(quantile(&s, 0.99), Some(ms(99)));
        assert_eq!(quantile(&s, 1.0), Some(ms(100)));
        assert_eq!(quantile(&s, 0.0), Some(ms(1)));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
