//! What the protocol machine reports: its state, the autopilot, the estimate, counters.

use crate::command::Request;
use crate::failsafe::HoldReason;
use crate::px4::Px4Mode;
use scoutflow_msg::{BodyVelocity, Pose2};

/// Why the link stopped trying to fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AbortReason {
    /// The autopilot refused a request (MAV_RESULT code: 1 temporarily rejected, 2 denied,
    /// 3 unsupported, 4 failed).
    Refused {
        /// The request.
        request: Request,
        /// Its MAV_RESULT.
        mav_result: u8,
    },
    /// No answer to any attempt.
    NoAnswer {
        /// The request.
        request: Request,
    },
    /// Accepted, but the autopilot's heartbeat never showed it.
    NotConfirmed {
        /// The request.
        request: Request,
    },
}

/// Where the link stands: every change is logged and kept ([`crate::OffboardMachine::take_transitions`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// No autopilot heartbeat yet, or the autopilot went quiet before we flew.
    WaitingForAutopilot,
    /// Autopilot heard, not flying: waiting for [`crate::OffboardMachine::engage`] and fresh setpoints.
    Standby,
    /// Streaming (zero) setpoints before requesting OFFBOARD, as PX4 requires.
    Prestream,
    /// OFFBOARD requested.
    SwitchingToOffboard,
    /// Arming requested (in OFFBOARD).
    Arming,
    /// Flying the planner's setpoints in OFFBOARD.
    Flying,
    /// Failsafe: the planner's setpoints are stale, zero velocity is streamed.
    Hover,
    /// Failsafe (or asked): the autopilot's hold mode is requested or held.
    Hold(HoldReason),
    /// The autopilot left OFFBOARD or disarmed on another's command (pilot, ground station, its
    /// own failsafe): we stop commanding until [`crate::OffboardMachine::engage`].
    Preempted {
        /// The mode it reported.
        mode: Px4Mode,
        /// Whether it reported armed.
        armed: bool,
    },
    /// A request failed: [`crate::OffboardMachine::engage`] tries again.
    Aborted(AbortReason),
}

impl State {
    /// Whether setpoints stream in this state.
    pub fn streams(self) -> bool {
        matches!(
            self,
            Self::Prestream
                | Self::SwitchingToOffboard
                | Self::Arming
                | Self::Flying
                | Self::Hover
                | Self::Hold(_)
        )
    }
}

/// One change of [`State`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// When, seconds.
    pub time_s: f64,
    /// The state before.
    pub from: State,
    /// The state after.
    pub to: State,
}

/// The autopilot as its heartbeats describe it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotStatus {
    /// Its system id.
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
    /// Whether it says it is PX4 (custom modes are decoded as PX4's either way).
    pub is_px4: bool,
    /// Armed (base_mode MAV_MODE_FLAG_SAFETY_ARMED).
    pub armed: bool,
    /// Flight mode from custom_mode.
    pub mode: Px4Mode,
    /// When its last heartbeat came, seconds.
    pub last_heartbeat_s: f64,
    /// Heartbeats received.
    pub heartbeats: u64,
}

/// The vehicle's pose and velocity in Scoutflow's frames, from LOCAL_POSITION_NED and ATTITUDE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// When it arrived, seconds on the link's clock.
    pub time_s: f64,
    /// The autopilot's timestamp (time since its boot), milliseconds.
    pub autopilot_time_ms: u32,
    /// Counts from 0 with every estimate.
    pub seq: u64,
    /// Pose in the world frame.
    pub pose: Pose2,
    /// Velocity in the body frame (x forward, y left), yaw rate counter-clockwise.
    pub vel: BodyVelocity,
    /// Height above the autopilot's local origin, metres.
    pub altitude_m: f64,
    /// Vertical speed, up positive, metres per second.
    pub climb_mps: f64,
}

/// Counters of what the machine saw and did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MachineCounters {
    /// Setpoints sent.
    pub setpoints_sent: u64,
    /// COMMAND_LONGs sent (retries included).
    pub commands_sent: u64,
    /// Messages from the autopilot handled.
    pub handled: u64,
    /// Messages ignored: other systems, other types, non-finite numbers.
    pub ignored: u64,
    /// Transitions dropped from the full log.
    pub transitions_dropped: u64,
}
