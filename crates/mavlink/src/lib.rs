//! The MAVLink 2 backend of Scoutflow's low-level control: a PX4 autopilot flown in OFFBOARD
//! mode with body-frame velocity setpoints, its pose read back in Scoutflow's frames, and a
//! failsafe that hovers and then hands over to the autopilot's hold mode.
//!
//! # Use
//!
//! ```no_run
//! use scoutflow_mavlink::{LinkConfig, MavlinkLink, State};
//! use scoutflow_msg::BodyVelocity;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut link = MavlinkLink::open("udpin:0.0.0.0:14540", LinkConfig::default())?;
//! link.engage();
//! loop {
//!     // On every planner setpoint (10 Hz), and `update` every 10-50 ms:
//!     link.set_setpoint(BodyVelocity::new(0.3, 0.0, 0.1));
//!     link.update()?;
//!     if let Some(e) = link.estimate() {
//!         println!("{:?} {:?} {:?}", link.state(), e.pose, e.vel);
//!     }
//!     # if link.state() == State::Flying { break; }
//!     std::thread::sleep(std::time::Duration::from_millis(100));
//! }
//! # Ok(()) }
//! ```
//!
//! [`MavlinkLink`] is synchronous and owns no thread: the host calls [`MavlinkLink::update`]
//! often, and it reads what arrived, advances the protocol and sends what is due. The protocol
//! itself is [`OffboardMachine`], a plain state machine (messages and setpoints in, messages
//! out, explicit times) that the tests drive without sockets or sleeping.
//!
//! # Protocol sequence
//!
//! 1. **Heartbeat** out at 1 Hz from the start (`MAV_TYPE_ONBOARD_CONTROLLER`, system 1,
//!    component 191 by default), MAVLink 2. The first HEARTBEAT from a vehicle (not a ground
//!    station; optionally only `target_system`) names the autopilot; its `base_mode` armed flag
//!    and `custom_mode` (PX4's main/sub mode, [`Px4Mode`]) are tracked ([`AutopilotStatus`]),
//!    and EXTENDED_SYS_STATE's landed state.
//! 2. **Engage** ([`MavlinkLink::engage`]) with fresh planner setpoints, a position estimate
//!    and the landed state (or, without EXTENDED_SYS_STATE for [`LANDED_STATE_WAIT_S`], the
//!    armed flag and a height of at least [`AIRBORNE_MIN_ALTITUDE_M`]): an **airborne, armed**
//!    vehicle in one of `takeover_modes` (default Hold and Position) is taken over; one on the
//!    ground is armed (`MAV_CMD_COMPONENT_ARM_DISARM`) and taken off with PX4's own
//!    `MAV_CMD_NAV_TAKEOFF` to `hold_altitude_m` **only with `takeoff: true`**; anything else
//!    ends in [`State::Aborted`] with the reason ([`AbortReason`]) and nothing is sent.
//! 3. Setpoints stream for `prestream_s` (1 s at 10 Hz), since PX4 refuses OFFBOARD without a
//!    stream already flowing (> 2 Hz); then `MAV_CMD_DO_SET_MODE` (param1 = custom mode
//!    enabled, param2 = 6 OFFBOARD). Each request is a COMMAND_LONG resent every 0.5 s (with
//!    `confirmation` counting up) until COMMAND_ACK, at most 5 times; TEMPORARILY_REJECTED is
//!    retried, a final refusal or no answer aborts. A request counts as done on ACCEPTED or
//!    when the heartbeat shows it.
//! 4. **Flying**: the planner's setpoints go out as SET_POSITION_TARGET_LOCAL_NED at the
//!    planner's rate (sent on arrival, repeated every 0.1 s) in `MAV_FRAME_LOCAL_NED`,
//!    `type_mask` = [`VELOCITY_ALTITUDE_MASK`]: vx, vy (the body-frame velocity turned by the
//!    heading), yaw rate, and the **z position** of the height held (`hold_altitude_m`, reached
//!    from the height at take-over at `vertical_speed_mps`); x, y, vz, acceleration and yaw
//!    ignored. PX4's own position controller holds the height on its estimate.
//! 5. If the heartbeat shows another mode or disarmed after OFFBOARD was confirmed (a pilot, a
//!    ground station, PX4's own failsafe), the link stops commanding ([`State::Preempted`]);
//!    after a lost link or an autopilot reboot it never engages again on its own: only a new
//!    [`MavlinkLink::engage`] (a new mission start) does.
//!
//! # Frames
//!
//! PX4 accepts two frames for SET_POSITION_TARGET_LOCAL_NED, `MAV_FRAME_LOCAL_NED` and
//! `MAV_FRAME_BODY_NED`, but reads a position only in the local one, so the setpoints are in
//! `LOCAL_NED` with the planner's velocity turned by the heading here. Scoutflow's body frame
//! is FLU (x forward, y left, yaw rate counter-clockwise), MAVLink's is FRD: forward, right =
//! -left, then north = cos(yaw) forward - sin(yaw) right, east = sin(yaw) forward + cos(yaw)
//! right, `yaw_rate = -yaw_rate` ([`frames::body_ned_from_flu`]). Back, LOCAL_POSITION_NED and
//! the ATTITUDE yaw become a world pose with world = ENU (x east, y north: `x = y_ned`,
//! `y = x_ned`, `yaw = pi/2 - yaw_ned`), placed in the map by a [`WorldAnchor`] (identity, a
//! fixed pose, or "the first pose is the start pose"), and a body velocity
//! ([`Estimate`], the fields of the launcher's `PoseSample`).
//!
//! # Failsafe
//!
//! [`Failsafe`], on the age of the last planner setpoint and of the autopilot's last heartbeat:
//! after `hover_after_s` (0.5 s) without a setpoint, [`State::Hover`]: zero velocity (and the
//! height) keeps streaming, so PX4 stays in OFFBOARD (its `COM_OF_LOSS_T` never fires); after
//! `hold_after_s` (1.5 s), or with no heartbeat for `link_timeout_s` (3 s),
//! [`State::Hold`]: AUTO.LOITER is requested (main mode 4, sub mode 3) and resent until the
//! heartbeat shows it. When setpoints come back, OFFBOARD is requested again
//! (`resume_after_failsafe`); a lost link is never resumed. Every transition is logged
//! (`tracing`) and kept ([`MavlinkLink::take_transitions`]).
//!
//! # Bad input
//!
//! Decoding is the `mavlink` crate's: frames with a bad checksum or unknown id are skipped,
//! frames that do not decode are counted ([`LinkStats::bad_frames`]); messages from other
//! systems and non-finite numbers are ignored and counted. Nothing here panics on input; the
//! decoder's buffer is fixed, and one update reads at most [`MAX_MESSAGES_PER_UPDATE`] messages.

pub mod address;
mod command;
mod config;
pub mod failsafe;
pub mod frames;
mod link;
mod machine;
pub mod px4;
mod state;

pub use address::{AddressError, LinkAddress};
pub use command::Request;
pub use config::{
    ConfigError, DEFAULT_HOLD_ALTITUDE_M, HeightReference, LinkConfig, MAX_HOLD_ALTITUDE_M,
    MIN_HOLD_ALTITUDE_M, TakeoverMode,
};
pub use failsafe::{Failsafe, FailsafeConfig, FailsafeStage, HoldReason};
pub use frames::{BodyNedVelocity, NedState, WorldAnchor};
pub use link::{LinkError, LinkStats, MAX_MESSAGES_PER_UPDATE, MavlinkLink, OpenError};
pub use machine::{
    AIRBORNE_MIN_ALTITUDE_M, FLOOR_JUMP_M, FLOOR_OUTLIERS_ACCEPTED, FLOOR_TAU_S, HEIGHT_GAIN_PER_S,
    HEIGHT_INTEGRAL_GAIN, HEIGHT_INTEGRAL_MAX_MPS, LANDED_STATE_WAIT_S, LOCAL_NED, OffboardMachine,
    RANGE_FRESH_S, TAKEOFF_TOLERANCE_M, TRANSITION_LOG_CAPACITY, VELOCITY_ALTITUDE_MASK,
    VELOCITY_CLIMB_MASK,
};
/// The `mavlink` crate this backend is built on (common dialect).
pub use mavlink;
pub use px4::Px4Mode;
pub use state::{
    AbortReason, AutopilotStatus, Estimate, LandedState, MachineCounters, State, Transition,
};
