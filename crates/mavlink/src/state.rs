//! What the protocol machine reports: its state, the autopilot, the estimate, counters.

use core::fmt;

use crate::command::Request;
use crate::failsafe::HoldReason;
use crate::px4::Px4Mode;
use scoutflow_msg::{BodyVelocity, Pose2};

/// Whether the vehicle is on the ground or flying, as EXTENDED_SYS_STATE's `landed_state` says
/// (MAV_LANDED_STATE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LandedState {
    /// MAV_LANDED_STATE_UNDEFINED: the autopilot does not know.
    Undefined,
    /// MAV_LANDED_STATE_ON_GROUND.
    OnGround,
    /// MAV_LANDED_STATE_IN_AIR.
    InAir,
    /// MAV_LANDED_STATE_TAKEOFF: taking off.
    Takeoff,
    /// MAV_LANDED_STATE_LANDING: landing.
    Landing,
}

impl fmt::Display for LandedState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Undefined => "landed state unknown",
            Self::OnGround => "on the ground",
            Self::InAir => "in the air",
            Self::Takeoff => "taking off",
            Self::Landing => "landing",
        })
    }
}

/// Why the link stopped trying to fly (or never started).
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
    /// The vehicle is on the ground and the configuration does not allow a take-off
    /// (`takeoff: false`): it is never armed by this link.
    OnGround {
        /// Whether it was armed.
        armed: bool,
    },
    /// The vehicle says it is flying but is not armed: nothing to take over.
    NotArmed,
    /// The vehicle is airborne and armed, but in a mode the configuration does not allow to be
    /// taken over (`takeover_modes`).
    ModeNotAllowed {
        /// Its mode.
        mode: Px4Mode,
    },
    /// The vehicle is landing.
    Landing,
    /// The take-off did not reach the hold altitude in `takeoff_timeout_s`.
    TakeoffTimedOut {
        /// The height reached, centimetres above the local origin.
        reached_cm: i32,
    },
    /// The autopilot's clock went back while we were engaged: it rebooted.
    Rebooted,
}

/// A MAV_RESULT code in words.
fn mav_result_name(code: u8) -> &'static str {
    match code {
        0 => "accepted",
        1 => "temporarily rejected",
        2 => "denied",
        3 => "unsupported",
        4 => "failed",
        5 => "in progress",
        6 => "cancelled",
        _ => "an unknown result",
    }
}

impl fmt::Display for AbortReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Refused {
                request,
                mav_result,
            } => write!(
                f,
                "the autopilot refused {request}: {} (MAV_RESULT {mav_result})",
                mav_result_name(mav_result)
            ),
            Self::NoAnswer { request } => {
                write!(f, "the autopilot answered no request for {request}")
            }
            Self::NotConfirmed { request } => write!(
                f,
                "the autopilot accepted {request} but its heartbeat never showed it"
            ),
            Self::OnGround { armed } => write!(
                f,
                "the vehicle is on the ground ({}); the graph does not allow a take-off \
                 (config.mavlink.takeoff: false), so it is not armed: take off first, or set takeoff: true",
                if armed { "armed" } else { "disarmed" }
            ),
            Self::NotArmed => f.write_str(
                "the vehicle reports that it is flying but not armed: nothing to take over",
            ),
            Self::ModeNotAllowed { mode } => write!(
                f,
                "the vehicle is in {mode}, a mode config.mavlink.takeover_modes does not allow to be taken over"
            ),
            Self::Landing => f.write_str("the vehicle is landing"),
            Self::TakeoffTimedOut { reached_cm } => write!(
                f,
                "the take-off did not reach the hold altitude in time (reached {:.2} m)",
                f64::from(reached_cm) / 100.0
            ),
            Self::Rebooted => f.write_str(
                "the autopilot rebooted (its clock went back): not flying again without a new mission start",
            ),
        }
    }
}

/// Where the link stands: every change is logged and kept ([`crate::OffboardMachine::take_transitions`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// No autopilot heartbeat yet, or the autopilot went quiet before we flew.
    WaitingForAutopilot,
    /// Autopilot heard, not flying: waiting for [`crate::OffboardMachine::engage`], fresh
    /// setpoints, and enough of the vehicle's state (armed, mode, position, landed state) to
    /// decide whether it may be flown.
    Standby,
    /// Take-off (`takeoff: true`, vehicle on the ground): arming requested.
    Arming,
    /// Take-off: PX4's own take-off (MAV_CMD_NAV_TAKEOFF) requested or climbing.
    TakingOff,
    /// Streaming setpoints before requesting OFFBOARD, as PX4 requires.
    Prestream,
    /// OFFBOARD requested.
    SwitchingToOffboard,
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
    /// A request failed, or the vehicle may not be flown: [`crate::OffboardMachine::engage`]
    /// tries again.
    Aborted(AbortReason),
}

impl State {
    /// Whether setpoints stream in this state.
    pub fn streams(self) -> bool {
        matches!(
            self,
            Self::Prestream
                | Self::SwitchingToOffboard
                | Self::Flying
                | Self::Hover
                | Self::Hold(_)
        )
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WaitingForAutopilot => f.write_str("waiting for the autopilot"),
            Self::Standby => f.write_str("standby"),
            Self::Arming => f.write_str("arming for the take-off"),
            Self::TakingOff => f.write_str("taking off"),
            Self::Prestream => f.write_str("streaming setpoints before OFFBOARD"),
            Self::SwitchingToOffboard => f.write_str("switching to OFFBOARD"),
            Self::Flying => f.write_str("flying"),
            Self::Hover => f.write_str("hovering (planner setpoints stale)"),
            Self::Hold(r) => write!(f, "hold ({r})"),
            Self::Preempted { mode, armed } => write!(
                f,
                "preempted: the autopilot is in {mode}, {}",
                if *armed { "armed" } else { "disarmed" }
            ),
            Self::Aborted(r) => write!(f, "aborted: {r}"),
        }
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
    /// The last landed state (EXTENDED_SYS_STATE) and when it came, seconds.
    pub landed: Option<(LandedState, f64)>,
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
    /// Arming requests sent (retries included).
    pub arm_requests: u64,
    /// Messages from the autopilot handled.
    pub handled: u64,
    /// Messages ignored: other systems, other types, non-finite numbers.
    pub ignored: u64,
    /// Transitions dropped from the full log.
    pub transitions_dropped: u64,
}
