//! The messages of the latency probe ([`crate::probe`]), apart from the probe itself so that
//! every off-board message type builds without the transports (the `io` feature).

use scoutflow_msg::{BodyVelocity, LocalAction, Pose2};
use serde::{Deserialize, Serialize};

use crate::wire::WireMessage;

/// The pose message of the Zenoh probe (postcard, like every off-board message).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbePose {
    /// Sequence number.
    pub seq: u64,
    /// Time, seconds.
    pub time_s: f64,
    /// Pose.
    pub pose: Pose2,
    /// Measured body velocity.
    pub vel: BodyVelocity,
}

impl WireMessage for ProbePose {
    const KIND: u8 = 0xF0;
}

/// The command message of the Zenoh probe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbeCommand {
    /// Sequence number of the pose answered.
    pub pose_seq: u64,
    /// The action.
    pub action: LocalAction,
}

impl WireMessage for ProbeCommand {
    const KIND: u8 = 0xF1;
}
