//! The protocol as a plain state machine: MAVLink messages and planner setpoints in, MAVLink
//! messages out, every time explicit. No I/O: [`crate::MavlinkLink`] wraps it around a
//! connection, and the tests drive it tick by tick.

use crate::command::{Outcome, Pending, Request};
use crate::config::{HeightReference, LinkConfig};
use crate::failsafe::{Failsafe, FailsafeStage, HoldReason};
use crate::frames::{NedState, body_ned_from_flu, world_pose};
use crate::px4::Px4Mode;
use crate::state::{
    AbortReason, AutopilotStatus, Estimate, LandedState, MachineCounters, State, Transition,
};
use mavlink::MavHeader;
use mavlink::dialects::common::{
    DISTANCE_SENSOR_DATA, HEARTBEAT_DATA, MavAutopilot, MavFrame, MavLandedState, MavMessage,
    MavModeFlag, MavSensorOrientation, MavState, MavType, PositionTargetTypemask,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use scoutflow_msg::{BodyVelocity, Pose2};
use std::collections::VecDeque;

/// SET_POSITION_TARGET_LOCAL_NED `type_mask` of every setpoint: x and y position ignored, z
/// position used (the height held), vx and vy used (the planner's velocity, turned into NED
/// with the vehicle's heading), vz ignored, acceleration and yaw ignored, yaw rate used
/// (bits 0, 1, 5, 6, 7, 8, 10 set). 0x05E3 = 1507.
pub const VELOCITY_ALTITUDE_MASK: u16 = 0x05E3;

/// The type mask while a downward rangefinder reads the height above the floor: x, y and z
/// ignored, vx, vy and vz used (the height held by our own loop on the rangefinder's height,
/// as a climb rate), acceleration and yaw ignored, yaw rate used (bits 0, 1, 2, 6, 7, 8, 10
/// set). 0x05C7 = 1479. PX4 then tracks a vertical speed on its velocity estimate, which in
/// SIH stays true while its height estimate wanders; on a z target it follows the wandering.
pub const VELOCITY_CLIMB_MASK: u16 = 0x05C7;

/// The height loop on the rangefinder, a PI controller of the climb rate: metres per second
/// per metre of height error, 1/s...
pub const HEIGHT_GAIN_PER_S: f64 = 1.5;
/// ...plus its integral (PX4's vertical velocity estimate is biased by up to 0.2 m/s in SIH,
/// which a proportional loop alone leaves as a height error), 1/s^2...
pub const HEIGHT_INTEGRAL_GAIN: f64 = 0.5;
/// ...whose share is at most this, metres per second.
pub const HEIGHT_INTEGRAL_MAX_MPS: f64 = 0.3;

/// `MAV_FRAME_LOCAL_NED` (1): the frame of every setpoint. PX4 reads a position only in the
/// local frame (in `MAV_FRAME_BODY_NED` it sets the position target to NaN), so the height
/// target needs it; the planner's body-frame velocity is turned into north and east with the
/// heading of the latest ATTITUDE (advanced by its yaw rate to the moment of sending).
pub const LOCAL_NED: MavFrame = MavFrame::MAV_FRAME_LOCAL_NED;

/// Slack on periodic sends, so a period of 0.1 s polled every 0.05 s stays 0.1 s, seconds.
const TIME_SLACK_S: f64 = 1e-3;

/// How many state transitions [`OffboardMachine::take_transitions`] keeps (oldest dropped).
pub const TRANSITION_LOG_CAPACITY: usize = 256;

/// Without EXTENDED_SYS_STATE, an armed vehicle at least this high above its local origin
/// counts as airborne (and anything else as on the ground), metres.
pub const AIRBORNE_MIN_ALTITUDE_M: f64 = 0.3;

/// How long after the first heartbeat the machine waits for an EXTENDED_SYS_STATE (the landed
/// state) before it judges from the armed flag and the height, seconds.
pub const LANDED_STATE_WAIT_S: f64 = 2.0;

/// A landed state older than this is not used, seconds.
const LANDED_STATE_STALE_S: f64 = 5.0;

/// An estimate older than this is not used to decide whether the vehicle may be flown, seconds.
const ESTIMATE_STALE_S: f64 = 1.0;

/// The take-off is done this close below the hold altitude, metres.
pub const TAKEOFF_TOLERANCE_M: f64 = 0.15;

/// The autopilot's clock (`time_boot_ms`) going back by more than this is a reboot, ms.
const REBOOT_CLOCK_JUMP_MS: u32 = 1000;

/// The heading is advanced by the yaw rate for at most this long, seconds.
const YAW_PREDICT_MAX_S: f64 = 0.2;

/// A downward rangefinder reading older than this does not move the floor, seconds.
pub const RANGE_FRESH_S: f64 = 0.5;
/// The time constant of the floor's filtered level, seconds.
pub const FLOOR_TAU_S: f64 = 0.3;
/// A reading that puts the floor farther than this from its level is set aside, metres (a
/// glitch, or something under the vehicle)...
pub const FLOOR_JUMP_M: f64 = 0.5;
/// ...unless this many in a row do (then the floor has moved: the estimate was reset, or the
/// vehicle flies over a table), and the level follows them.
pub const FLOOR_OUTLIERS_ACCEPTED: u32 = 10;
/// An estimate older than this is not paired with a rangefinder reading, seconds.
const RANGE_ESTIMATE_AGE_S: f64 = 0.2;

/// The floor under the vehicle as its downward rangefinder places it in the autopilot's local
/// frame: the estimate's height less the measured height above the floor, filtered.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Floor {
    /// Metres above the autopilot's local origin.
    level_m: f64,
    /// When a reading last moved it.
    time_s: f64,
    /// Readings in a row set aside.
    outliers: u32,
}

/// Whether the vehicle is flying, as far as the machine can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Situation {
    /// Not known yet (no landed state yet, or taking off).
    Unknown,
    /// On the ground.
    OnGround,
    /// In the air.
    Airborne,
    /// Landing.
    Landing,
}

/// The MAVLink offboard protocol of one vehicle: a plain state machine.
#[derive(Debug, Clone)]
pub struct OffboardMachine {
    config: LinkConfig,
    state: State,
    failsafe: Failsafe,
    autopilot: Option<AutopilotStatus>,
    first_heartbeat_s: Option<f64>,
    engaged: bool,
    /// Whether this machine ever asked the autopilot for anything (a mode, arming, a take-off):
    /// only then is a hold at the end its to ask for.
    commanded: bool,
    setpoint: BodyVelocity,
    fresh_setpoint: bool,
    last_setpoint_sent_s: Option<f64>,
    stream_since_s: Option<f64>,
    last_heartbeat_sent_s: Option<f64>,
    pending: Option<Pending>,
    /// When the last request was accepted, waiting for the heartbeat to show it.
    awaiting_since_s: Option<f64>,
    /// Whether a heartbeat showed what the current state wants (the mode, or armed).
    confirmed: bool,
    /// ATTITUDE's yaw (NED, clockwise from north), yaw rate (clockwise) and arrival time.
    yaw: Option<(f64, f64, f64)>,
    world_from_local: Option<Pose2>,
    estimate: Option<Estimate>,
    /// The vehicle's height above mean sea level (GLOBAL_POSITION_INT), metres: against the
    /// estimate's height it places the local origin, for the take-off's altitude is given
    /// above sea level.
    amsl_m: Option<f64>,
    /// The autopilot's clock at its last timestamped message, milliseconds since its boot.
    last_boot_ms: Option<u32>,
    /// The height target now (metres above the reference: the floor where the rangefinder
    /// placed it, else the local origin) and when it was moved.
    altitude_target: Option<(f64, f64)>,
    /// cos(roll) cos(pitch) from ATTITUDE: a slanted range to a height.
    tilt_cos: f64,
    /// The floor, once a downward rangefinder reported it (`height_reference: auto`).
    floor: Option<Floor>,
    /// The latest valid rangefinder height above the floor and its arrival time.
    range: Option<(f64, f64)>,
    /// The height loop's integral share of the climb rate, metres per second, and when it was
    /// last moved (`None` while the loop is not running).
    climb_integral: (f64, Option<f64>),
    /// When the take-off was accepted.
    takeoff_since_s: Option<f64>,
    epoch_s: Option<f64>,
    transitions: VecDeque<Transition>,
    counters: MachineCounters,
}

impl OffboardMachine {
    /// A machine with this configuration, waiting for an autopilot.
    pub fn new(config: LinkConfig) -> Self {
        let failsafe = Failsafe::new(config.failsafe);
        Self {
            config,
            state: State::WaitingForAutopilot,
            failsafe,
            autopilot: None,
            first_heartbeat_s: None,
            engaged: false,
            commanded: false,
            setpoint: BodyVelocity::default(),
            fresh_setpoint: false,
            last_setpoint_sent_s: None,
            stream_since_s: None,
            last_heartbeat_sent_s: None,
            pending: None,
            awaiting_since_s: None,
            confirmed: false,
            yaw: None,
            world_from_local: None,
            estimate: None,
            amsl_m: None,
            last_boot_ms: None,
            altitude_target: None,
            tilt_cos: 1.0,
            floor: None,
            range: None,
            climb_integral: (0.0, None),
            takeoff_since_s: None,
            epoch_s: None,
            transitions: VecDeque::new(),
            counters: MachineCounters::default(),
        }
    }

    /// Its configuration.
    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The failsafe's stage at the last [`poll`](Self::poll).
    pub fn failsafe_stage(&self) -> FailsafeStage {
        self.failsafe.stage()
    }

    /// The autopilot, once heard.
    pub fn autopilot(&self) -> Option<&AutopilotStatus> {
        self.autopilot.as_ref()
    }

    /// The latest pose and velocity estimate.
    pub fn estimate(&self) -> Option<&Estimate> {
        self.estimate.as_ref()
    }

    /// Counters.
    pub fn counters(&self) -> MachineCounters {
        self.counters
    }

    /// Whether the machine ever asked the autopilot for a mode, arming or a take-off.
    pub fn commanded(&self) -> bool {
        self.commanded
    }

    /// Whether the autopilot, once heard, has been quiet for `failsafe.link_timeout_s` at
    /// `time_s`.
    pub fn link_quiet(&self, time_s: f64) -> bool {
        self.failsafe.link_quiet(time_s)
    }

    /// The height target of the setpoints now, metres above the reference (the floor once the
    /// rangefinder placed it, else the local origin; `None` while nothing streams).
    pub fn altitude_target_m(&self) -> Option<f64> {
        self.altitude_target.map(|(h, _)| h)
    }

    /// The height held: the rangefinder's while its reading is fresh, else the estimate's
    /// height above the floor where the rangefinder last placed it (or above the local
    /// origin).
    pub fn height_m(&self) -> Option<f64> {
        let e = self.estimate?;
        Some(self.range_m(e.time_s).unwrap_or_else(|| self.height_of(&e)))
    }

    /// The floor's level in the autopilot's local frame, metres above its origin, once a
    /// downward rangefinder placed it.
    pub fn floor_m(&self) -> Option<f64> {
        self.floor.map(|f| f.level_m)
    }

    /// The latest rangefinder height above the floor no older than [`RANGE_FRESH_S`] at
    /// `time_s`.
    pub fn range_m(&self, time_s: f64) -> Option<f64> {
        self.range
            .filter(|&(_, t)| time_s - t <= RANGE_FRESH_S)
            .map(|(h, _)| h)
    }

    fn height_of(&self, e: &Estimate) -> f64 {
        e.altitude_m - self.reference_m()
    }

    /// Where heights are measured from, metres above the local origin.
    fn reference_m(&self) -> f64 {
        self.floor.map_or(0.0, |f| f.level_m)
    }

    /// A DISTANCE_SENSOR: a downward one's valid reading, paired with a fresh estimate, moves
    /// the floor.
    fn on_distance_sensor(&mut self, time_s: f64, d: &DISTANCE_SENSOR_DATA) {
        let usable = self.config.height_reference == HeightReference::Auto
            && d.orientation == MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270
            && d.current_distance >= d.min_distance
            && d.current_distance < d.max_distance
            && d.current_distance != u16::MAX;
        let Some(e) = self
            .estimate
            .filter(|e| usable && time_s - e.time_s <= RANGE_ESTIMATE_AGE_S)
        else {
            self.counters.ignored += 1;
            return;
        };
        self.counters.handled += 1;
        let h = f64::from(d.current_distance) / 100.0 * self.tilt_cos;
        self.range = Some((h, time_s));
        let sample = e.altitude_m - h;
        let Some(f) = self.floor.as_mut() else {
            self.floor = Some(Floor {
                level_m: sample,
                time_s,
                outliers: 0,
            });
            // The target was above the local origin: it starts again from the height above
            // the floor.
            self.altitude_target = None;
            tracing::info!(
                time_s,
                floor_m = sample,
                "the downward rangefinder places the floor"
            );
            return;
        };
        if (sample - f.level_m).abs() > FLOOR_JUMP_M && f.outliers + 1 < FLOOR_OUTLIERS_ACCEPTED {
            f.outliers += 1;
            return;
        }
        let dt = (time_s - f.time_s).clamp(0.0, 1.0);
        f.level_m += (sample - f.level_m) * dt / (FLOOR_TAU_S + dt);
        f.time_s = time_s;
        f.outliers = 0;
    }

    /// Whether the machine is in hold and the autopilot accepted the request or shows the mode.
    pub fn hold_acknowledged(&self) -> bool {
        matches!(self.state, State::Hold(_))
            && (self.confirmed
                || self.awaiting_since_s.is_some()
                || self.autopilot.is_some_and(|a| a.mode.is_hold()))
    }

    /// The transitions since the last call, oldest first.
    pub fn take_transitions(&mut self) -> Vec<Transition> {
        self.transitions.drain(..).collect()
    }

    /// Ask to fly. With fresh setpoints and the vehicle's state known, an airborne, armed
    /// vehicle in a mode of `takeover_modes` is taken over (setpoints stream, then OFFBOARD); a
    /// vehicle on the ground is armed and taken off first only with `takeoff: true`; anything
    /// else ends in [`State::Aborted`] with the reason. Never arms otherwise.
    pub fn engage(&mut self) {
        self.engaged = true;
    }

    /// Ask for the autopilot's hold mode now, and stop flying setpoints until
    /// [`engage`](Self::engage). Only an armed vehicle this machine commanded is asked (a
    /// vehicle it never took over keeps its mode, and one that is not armed needs no hold).
    pub fn request_hold(&mut self, time_s: f64) {
        self.engaged = false;
        if self.autopilot.is_some_and(|a| a.armed) && self.commanded {
            self.enter_hold(time_s, HoldReason::Requested);
        }
    }

    /// The planner's setpoint at `time_s` (body frame). Non-finite components read 0; the
    /// result is clamped to the limits.
    pub fn set_setpoint(&mut self, time_s: f64, vel_in_body: BodyVelocity) {
        let f = |x: f64| if x.is_finite() { x } else { 0.0 };
        let v = BodyVelocity::new(
            f(vel_in_body.vx_mps),
            f(vel_in_body.vy_mps),
            f(vel_in_body.yaw_rate_radps),
        );
        self.setpoint = self.config.limits.clamp(v);
        self.fresh_setpoint = true;
        self.failsafe.on_setpoint(time_s);
    }

    /// A message received at `time_s`.
    pub fn on_message(&mut self, time_s: f64, header: &MavHeader, msg: &MavMessage) {
        let from_target = self.autopilot.is_some_and(|a| {
            u32::from(a.system_id) == header.system_id && a.component_id == header.component_id
        });
        match msg {
            MavMessage::HEARTBEAT(hb) => self.on_heartbeat(time_s, header, hb),
            MavMessage::COMMAND_ACK(ack) if from_target => {
                self.counters.handled += 1;
                let Some(p) = self.pending.as_mut() else {
                    return;
                };
                if let Some(outcome) = p.on_ack(time_s, ack.command, ack.result) {
                    let request = p.request;
                    self.pending = None;
                    self.on_outcome(time_s, request, outcome);
                }
            }
            MavMessage::ATTITUDE(att) if from_target => {
                let (yaw, rate) = (f64::from(att.yaw), f64::from(att.yawspeed));
                if yaw.is_finite() && rate.is_finite() {
                    self.counters.handled += 1;
                    self.yaw = Some((yaw, rate, time_s));
                    let tilt = f64::from(att.roll).cos() * f64::from(att.pitch).cos();
                    self.tilt_cos = if tilt.is_finite() {
                        tilt.clamp(0.5, 1.0)
                    } else {
                        1.0
                    };
                    self.check_clock(time_s, att.time_boot_ms);
                } else {
                    self.counters.ignored += 1;
                }
            }
            MavMessage::LOCAL_POSITION_NED(lp) if from_target => {
                let Some((yaw, rate, _)) = self.yaw else {
                    self.counters.ignored += 1;
                    return;
                };
                let s = NedState {
                    north_m: f64::from(lp.x),
                    east_m: f64::from(lp.y),
                    down_m: f64::from(lp.z),
                    v_north_mps: f64::from(lp.vx),
                    v_east_mps: f64::from(lp.vy),
                    v_down_mps: f64::from(lp.vz),
                    yaw_ned_rad: yaw,
                    yaw_rate_cw_radps: rate,
                };
                if !s.is_finite() {
                    self.counters.ignored += 1;
                    return;
                }
                self.counters.handled += 1;
                let local = s.local_enu_pose();
                let anchor = *self
                    .world_from_local
                    .get_or_insert_with(|| self.config.anchor.resolve(local));
                self.estimate = Some(Estimate {
                    time_s,
                    autopilot_time_ms: lp.time_boot_ms,
                    seq: self.estimate.map_or(0, |e| e.seq + 1),
                    pose: world_pose(anchor, local),
                    vel: s.vel_in_body(),
                    altitude_m: s.altitude_m(),
                    climb_mps: -s.v_down_mps,
                });
                self.check_clock(time_s, lp.time_boot_ms);
            }
            MavMessage::EXTENDED_SYS_STATE(x) if from_target => {
                self.counters.handled += 1;
                let landed = match x.landed_state {
                    MavLandedState::MAV_LANDED_STATE_ON_GROUND => LandedState::OnGround,
                    MavLandedState::MAV_LANDED_STATE_IN_AIR => LandedState::InAir,
                    MavLandedState::MAV_LANDED_STATE_TAKEOFF => LandedState::Takeoff,
                    MavLandedState::MAV_LANDED_STATE_LANDING => LandedState::Landing,
                    MavLandedState::MAV_LANDED_STATE_UNDEFINED => LandedState::Undefined,
                };
                if let Some(a) = self.autopilot.as_mut() {
                    a.landed = Some((landed, time_s));
                }
            }
            MavMessage::DISTANCE_SENSOR(d) if from_target => self.on_distance_sensor(time_s, d),
            MavMessage::GLOBAL_POSITION_INT(gp) if from_target => {
                self.counters.handled += 1;
                self.amsl_m = Some(f64::from(gp.alt) / 1000.0);
            }
            _ => self.counters.ignored += 1,
        }
    }

    /// The autopilot's clock at `time_s`: going back means it rebooted.
    fn check_clock(&mut self, time_s: f64, boot_ms: u32) {
        let last = self.last_boot_ms.replace(boot_ms);
        if let Some(last) = last
            && boot_ms.saturating_add(REBOOT_CLOCK_JUMP_MS) < last
        {
            tracing::warn!(
                time_s,
                from_ms = last,
                to_ms = boot_ms,
                "the autopilot's clock went back: it rebooted"
            );
            self.engaged = false;
            self.pending = None;
            if !matches!(
                self.state,
                State::WaitingForAutopilot | State::Standby | State::Aborted(_)
            ) {
                self.set_state(time_s, State::Aborted(AbortReason::Rebooted));
            }
        }
    }

    fn on_heartbeat(&mut self, time_s: f64, header: &MavHeader, hb: &HEARTBEAT_DATA) {
        let Ok(system_id) = u8::try_from(header.system_id) else {
            self.counters.ignored += 1;
            return;
        };
        let is_vehicle = hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
            && !matches!(
                hb.mavtype,
                MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
            );
        let ours = match self.autopilot {
            Some(a) => a.system_id == system_id && a.component_id == header.component_id,
            None => is_vehicle && self.config.target_system.is_none_or(|t| t == system_id),
        };
        if !ours {
            self.counters.ignored += 1;
            return;
        }
        self.counters.handled += 1;
        let status = AutopilotStatus {
            system_id,
            component_id: header.component_id,
            is_px4: hb.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4,
            armed: hb
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            mode: Px4Mode::from_custom_mode(hb.custom_mode),
            last_heartbeat_s: time_s,
            heartbeats: self.autopilot.map_or(0, |a| a.heartbeats) + 1,
            landed: self.autopilot.and_then(|a| a.landed),
        };
        if self.autopilot.is_none() {
            tracing::info!(
                system_id,
                component_id = header.component_id,
                px4 = status.is_px4,
                mode = %status.mode,
                armed = status.armed,
                "autopilot heard"
            );
            if !status.is_px4 {
                tracing::warn!("autopilot {system_id} is not PX4: its modes are read as PX4's");
            }
            self.first_heartbeat_s = Some(time_s);
        }
        self.autopilot = Some(status);
        self.failsafe.on_heartbeat(time_s);
        self.check_mode(time_s, status);
    }

    /// What a heartbeat says about the state we are in: confirmation or preemption.
    fn check_mode(&mut self, time_s: f64, a: AutopilotStatus) {
        let preempted = State::Preempted {
            mode: a.mode,
            armed: a.armed,
        };
        match self.state {
            State::Arming if a.armed => {
                self.pending = None;
                self.start_takeoff(time_s);
            }
            State::TakingOff => {
                if a.armed {
                    self.confirmed = true;
                } else if self.confirmed {
                    self.engaged = false;
                    self.pending = None;
                    self.set_state(time_s, preempted);
                }
            }
            State::SwitchingToOffboard if a.mode.is_offboard() => {
                self.pending = None;
                self.after_offboard(time_s, a.armed);
            }
            State::Flying | State::Hover => {
                if a.mode.is_offboard() && a.armed {
                    self.confirmed = true;
                } else if self.confirmed {
                    self.engaged = false;
                    self.set_state(time_s, preempted);
                }
            }
            State::Hold(_) => {
                if a.mode.is_hold() {
                    self.pending = None;
                    self.confirmed = true;
                } else if self.confirmed && !a.mode.is_offboard() {
                    self.engaged = false;
                    self.set_state(time_s, preempted);
                }
            }
            _ => {}
        }
    }

    fn on_outcome(&mut self, time_s: f64, request: Request, outcome: Outcome) {
        tracing::debug!(?request, ?outcome, "command answered");
        match (request, outcome, self.state) {
            (Request::Offboard, Outcome::Accepted, State::SwitchingToOffboard) => {
                let armed = self.autopilot.is_some_and(|a| a.armed);
                self.after_offboard(time_s, armed);
            }
            (Request::Arm, Outcome::Accepted, State::Arming) => self.start_takeoff(time_s),
            (Request::Takeoff, Outcome::Accepted, State::TakingOff) => {
                self.takeoff_since_s.get_or_insert(time_s);
            }
            (Request::Hold, Outcome::Accepted, State::Hold(_)) => {
                self.awaiting_since_s.get_or_insert(time_s);
            }
            (Request::Hold, _, State::Hold(_)) => {
                // Refused: ask again after a timeout.
                self.pending =
                    Some(Pending::new(Request::Hold, hold_params(), None).not_before(time_s));
            }
            (Request::Offboard | Request::Arm | Request::Takeoff, Outcome::Refused(code), _) => {
                self.abort(
                    time_s,
                    AbortReason::Refused {
                        request,
                        mav_result: code,
                    },
                );
            }
            (Request::Offboard | Request::Arm | Request::Takeoff, Outcome::NoAnswer, _) => {
                self.abort(time_s, AbortReason::NoAnswer { request });
            }
            _ => {}
        }
    }

    /// OFFBOARD is on: fly, or, if the vehicle was disarmed meanwhile, stop (someone else did).
    fn after_offboard(&mut self, time_s: f64, armed: bool) {
        if armed {
            self.fly(time_s);
        } else {
            self.engaged = false;
            self.pending = None;
            self.set_state(
                time_s,
                State::Preempted {
                    mode: Px4Mode::OFFBOARD,
                    armed: false,
                },
            );
        }
    }

    /// Flying, until a heartbeat confirms OFFBOARD and armed (or `confirm_timeout_s` passes).
    fn fly(&mut self, time_s: f64) {
        self.set_state(time_s, State::Flying);
        self.awaiting_since_s = Some(time_s);
    }

    /// A change between Flying and Hover: same mode, so what was confirmed stays so.
    fn set_state_same_mode(&mut self, time_s: f64, to: State) {
        let (confirmed, awaiting) = (self.confirmed, self.awaiting_since_s);
        self.set_state(time_s, to);
        (self.confirmed, self.awaiting_since_s) = (confirmed, awaiting);
    }

    fn abort(&mut self, time_s: f64, reason: AbortReason) {
        self.engaged = false;
        self.pending = None;
        self.set_state(time_s, State::Aborted(reason));
    }

    fn enter_hold(&mut self, time_s: f64, reason: HoldReason) {
        if reason == HoldReason::LinkQuiet
            || (reason == HoldReason::SetpointsStopped && !self.config.resume_after_failsafe)
        {
            // A lost link never resumes on its own: a new mission start does.
            self.engaged = false;
        }
        if self.state != State::Hold(reason) {
            let already_held = matches!(self.state, State::Hold(_)) && self.confirmed;
            self.set_state(time_s, State::Hold(reason));
            self.confirmed = already_held;
        }
        if self.autopilot.is_some_and(|a| a.mode.is_hold()) {
            self.confirmed = true;
        }
        if !self.confirmed
            && self
                .pending
                .as_ref()
                .is_none_or(|p| p.request != Request::Hold)
        {
            self.pending = Some(Pending::new(Request::Hold, hold_params(), None));
        }
    }

    fn set_state(&mut self, time_s: f64, to: State) {
        let from = self.state;
        if from == to {
            return;
        }
        match to {
            State::Hold(_) | State::Preempted { .. } | State::Aborted(_) => {
                tracing::warn!(time_s, ?from, ?to, "MAVLink link state");
            }
            _ => tracing::info!(time_s, ?from, ?to, "MAVLink link state"),
        }
        self.state = to;
        self.confirmed = false;
        self.awaiting_since_s = None;
        if !to.streams() {
            self.stream_since_s = None;
        }
        if self.transitions.len() == TRANSITION_LOG_CAPACITY {
            self.transitions.pop_front();
            self.counters.transitions_dropped += 1;
        }
        self.transitions.push_back(Transition { time_s, from, to });
    }

    /// Advances to `time_s` and returns the messages to send now (addressed to the autopilot).
    pub fn poll(&mut self, time_s: f64) -> Vec<MavMessage> {
        let epoch = *self.epoch_s.get_or_insert(time_s);
        let (stage, _) = self.failsafe.update(time_s);
        let quiet = self.failsafe.link_quiet(time_s);
        self.step_state(time_s, stage, quiet);
        self.move_altitude_target(time_s);

        let mut out = Vec::new();
        if self
            .last_heartbeat_sent_s
            .is_none_or(|t| time_s - t + TIME_SLACK_S >= self.config.heartbeat_period_s)
        {
            self.last_heartbeat_sent_s = Some(time_s);
            out.push(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        let Some(target) = self.autopilot.map(|a| (a.system_id, a.component_id)) else {
            return out;
        };
        let boot_ms = time_boot_ms(time_s - epoch);
        if self.state.streams() {
            self.stream_since_s.get_or_insert(time_s);
            let due = self.last_setpoint_sent_s.is_none_or(|t| {
                let since = time_s - t;
                since + TIME_SLACK_S >= self.config.setpoint_period_s
                    || (self.fresh_setpoint && since >= 0.02)
            });
            if due {
                self.last_setpoint_sent_s = Some(time_s);
                self.fresh_setpoint = false;
                self.counters.setpoints_sent += 1;
                out.push(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                    self.setpoint_message(time_s, boot_ms, target),
                ));
            }
        }
        if let Some(p) = self.pending.as_mut() {
            match p.due(time_s, self.config.command_timeout_s, target) {
                Ok(Some(cmd)) => {
                    if p.sends() > 1 {
                        tracing::debug!(request = ?p.request, attempt = p.sends(), "command resent");
                    }
                    self.counters.commands_sent += 1;
                    if p.request == Request::Arm {
                        self.counters.arm_requests += 1;
                    }
                    out.push(MavMessage::COMMAND_LONG(cmd));
                }
                Ok(None) => {}
                Err(outcome) => {
                    let request = p.request;
                    self.pending = None;
                    self.on_outcome(time_s, request, outcome);
                }
            }
        }
        out
    }

    /// Whether the vehicle is flying, from its landed state, or without one from its armed
    /// flag and height.
    fn situation(&self, time_s: f64, a: &AutopilotStatus, e: &Estimate) -> Situation {
        let fallback = || {
            if a.armed && self.height_of(e) >= AIRBORNE_MIN_ALTITUDE_M {
                Situation::Airborne
            } else {
                Situation::OnGround
            }
        };
        match a.landed {
            Some((landed, t)) if time_s - t <= LANDED_STATE_STALE_S => match landed {
                LandedState::InAir => Situation::Airborne,
                LandedState::OnGround => Situation::OnGround,
                LandedState::Landing => Situation::Landing,
                LandedState::Takeoff => Situation::Unknown,
                LandedState::Undefined => fallback(),
            },
            _ if self
                .first_heartbeat_s
                .is_some_and(|t| time_s - t >= LANDED_STATE_WAIT_S) =>
            {
                fallback()
            }
            _ => Situation::Unknown,
        }
    }

    /// Engaged with fresh setpoints in Standby: may the vehicle be flown, and how?
    fn preflight(&mut self, time_s: f64) {
        let Some(a) = self.autopilot else {
            return;
        };
        let Some(e) = self
            .estimate
            .filter(|e| time_s - e.time_s <= ESTIMATE_STALE_S)
        else {
            return;
        };
        match self.situation(time_s, &a, &e) {
            Situation::Unknown => {}
            Situation::Landing => self.abort(time_s, AbortReason::Landing),
            Situation::Airborne if !a.armed => self.abort(time_s, AbortReason::NotArmed),
            Situation::Airborne if self.config.may_take_over(a.mode) => {
                tracing::info!(
                    time_s,
                    mode = %a.mode,
                    height_m = self.height_of(&e),
                    "airborne and armed in an allowed mode: taking over"
                );
                self.set_state(time_s, State::Prestream);
            }
            Situation::Airborne => {
                self.abort(time_s, AbortReason::ModeNotAllowed { mode: a.mode });
            }
            Situation::OnGround if !self.config.takeoff => {
                self.abort(time_s, AbortReason::OnGround { armed: a.armed });
            }
            Situation::OnGround if a.armed => self.start_takeoff(time_s),
            Situation::OnGround => {
                tracing::info!(time_s, "on the ground, takeoff: true: arming");
                self.commanded = true;
                self.set_state(time_s, State::Arming);
                self.pending = Some(Pending::new(
                    Request::Arm,
                    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    Some(self.config.command_attempts),
                ));
            }
        }
    }

    /// PX4's own take-off to the hold altitude (above sea level where the autopilot gives a
    /// global position; otherwise NaN, and PX4 climbs to its MIS_TAKEOFF_ALT).
    fn start_takeoff(&mut self, time_s: f64) {
        let altitude = match (self.amsl_m, self.estimate) {
            (Some(amsl), Some(e)) => {
                (amsl - self.height_of(&e) + self.config.hold_altitude_m) as f32
            }
            _ => {
                tracing::warn!(
                    "no GLOBAL_POSITION_INT from the autopilot: the take-off climbs to PX4's MIS_TAKEOFF_ALT, then OFFBOARD flies to hold_altitude_m"
                );
                f32::NAN
            }
        };
        tracing::info!(time_s, altitude_amsl_m = altitude, "take-off requested");
        self.commanded = true;
        self.takeoff_since_s = None;
        self.set_state(time_s, State::TakingOff);
        self.confirmed = self.autopilot.is_some_and(|a| a.armed);
        self.pending = Some(Pending::new(
            Request::Takeoff,
            [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, altitude],
            Some(self.config.command_attempts),
        ));
    }

    /// State changes that follow from time passing.
    fn step_state(&mut self, time_s: f64, stage: FailsafeStage, quiet: bool) {
        let nominal = stage == FailsafeStage::Nominal;
        if let Some(since) = self.awaiting_since_s
            && !self.confirmed
            && time_s - since > self.config.confirm_timeout_s
        {
            let request = match self.state {
                State::Hold(_) => Request::Hold,
                _ => Request::Offboard,
            };
            self.awaiting_since_s = None;
            if request == Request::Offboard {
                self.abort(time_s, AbortReason::NotConfirmed { request });
                return;
            }
            // Hold accepted but not shown: ask again.
            self.pending = Some(Pending::new(Request::Hold, hold_params(), None));
        }
        match self.state {
            State::WaitingForAutopilot => {
                if self.autopilot.is_some() && !quiet {
                    self.set_state(time_s, State::Standby);
                }
            }
            State::Standby => {
                if quiet {
                    self.engaged = false;
                    self.set_state(time_s, State::WaitingForAutopilot);
                } else if self.engaged && nominal {
                    self.preflight(time_s);
                }
            }
            State::Preempted { .. } | State::Aborted(_) => {
                if quiet {
                    self.engaged = false;
                    self.set_state(time_s, State::WaitingForAutopilot);
                } else if self.engaged && nominal {
                    self.set_state(time_s, State::Standby);
                }
            }
            State::Prestream => {
                if quiet {
                    self.engaged = false;
                    self.set_state(time_s, State::WaitingForAutopilot);
                } else if !nominal {
                    self.set_state(time_s, State::Standby);
                } else if self
                    .stream_since_s
                    .is_some_and(|t| time_s - t >= self.config.prestream_s)
                {
                    self.request_offboard(time_s);
                }
            }
            State::Arming | State::TakingOff => match stage {
                FailsafeStage::Hold(reason) => self.enter_hold(time_s, reason),
                _ if self.state == State::TakingOff => self.step_takeoff(time_s),
                _ => {}
            },
            State::SwitchingToOffboard | State::Flying | State::Hover => match stage {
                FailsafeStage::Hold(reason) => self.enter_hold(time_s, reason),
                FailsafeStage::Hover if self.state == State::Flying => {
                    self.set_state_same_mode(time_s, State::Hover);
                }
                FailsafeStage::Nominal if self.state == State::Hover => {
                    self.set_state_same_mode(time_s, State::Flying);
                }
                _ => {}
            },
            State::Hold(reason) => match stage {
                FailsafeStage::Hold(r) if r != reason && reason != HoldReason::Requested => {
                    self.enter_hold(time_s, r);
                }
                FailsafeStage::Nominal if self.engaged => {
                    tracing::info!(time_s, "setpoints are back: OFFBOARD again");
                    self.request_offboard(time_s);
                }
                _ => {
                    // Unconfirmed, and neither in flight nor accepted and awaiting the heartbeat.
                    if !self.confirmed && self.pending.is_none() && self.awaiting_since_s.is_none()
                    {
                        self.pending = Some(Pending::new(Request::Hold, hold_params(), None));
                    }
                }
            },
        }
    }

    /// Taking off: at the hold altitude (less [`TAKEOFF_TOLERANCE_M`]), or in PX4's Hold after
    /// its take-off at least halfway up, and airborne: stream and switch to OFFBOARD; past
    /// `takeoff_timeout_s`, give up.
    fn step_takeoff(&mut self, time_s: f64) {
        let Some(since) = self.takeoff_since_s else {
            return;
        };
        let (Some(a), Some(e)) = (self.autopilot, self.estimate) else {
            return;
        };
        let height = self.height_m().unwrap_or_else(|| self.height_of(&e));
        let hold = self.config.hold_altitude_m;
        // At the height; or PX4 ended its take-off in Hold at least halfway up (it climbs on its
        // own estimate, which may stop short of the height a rangefinder reads: OFFBOARD
        // then climbs the rest).
        let high = height >= hold - TAKEOFF_TOLERANCE_M
            || (a.mode.is_hold() && height >= (0.5 * hold).max(AIRBORNE_MIN_ALTITUDE_M));
        if high && a.armed && self.situation(time_s, &a, &e) == Situation::Airborne {
            tracing::info!(
                time_s,
                height_m = height,
                "take-off done: streaming setpoints, then OFFBOARD"
            );
            self.pending = None;
            self.set_state(time_s, State::Prestream);
        } else if time_s - since > self.config.takeoff_timeout_s {
            let reached_cm = (height * 100.0).round().clamp(-1e9, 1e9) as i32;
            self.abort(time_s, AbortReason::TakeoffTimedOut { reached_cm });
        }
    }

    fn request_offboard(&mut self, time_s: f64) {
        self.commanded = true;
        self.set_state(time_s, State::SwitchingToOffboard);
        if self.autopilot.is_some_and(|a| a.mode.is_offboard()) {
            let armed = self.autopilot.is_some_and(|a| a.armed);
            self.after_offboard(time_s, armed);
            return;
        }
        let [p1, p2, p3] = Px4Mode::OFFBOARD.set_mode_params();
        self.pending = Some(Pending::new(
            Request::Offboard,
            [p1, p2, p3, 0.0, 0.0, 0.0, 0.0],
            Some(self.config.command_attempts),
        ));
    }

    /// Moves the height target towards `hold_altitude_m` at `vertical_speed_mps`, from the
    /// vehicle's height when the stream started.
    fn move_altitude_target(&mut self, time_s: f64) {
        if !self.state.streams() {
            self.altitude_target = None;
            return;
        }
        let goal = self.config.hold_altitude_m;
        // Until PX4 flies our setpoints (streaming first, then switching to OFFBOARD) the
        // target is where the vehicle is: its own Hold may move it meanwhile, and the ramp to
        // the hold altitude starts from there.
        if matches!(self.state, State::Prestream | State::SwitchingToOffboard) {
            self.altitude_target = None;
        }
        let (from, since) = self
            .altitude_target
            .unwrap_or_else(|| (self.height_m().unwrap_or(goal), time_s));
        let step = self.config.vertical_speed_mps * (time_s - since).max(0.0);
        let target = from + (goal - from).clamp(-step, step);
        self.altitude_target = Some((target, time_s));
        // The height loop's integral, while it runs.
        match self.climb_height(time_s) {
            Some(h) => {
                let (i, last) = self.climb_integral;
                let dt = last.map_or(0.0, |t| (time_s - t).clamp(0.0, 0.2));
                let i = (i + HEIGHT_INTEGRAL_GAIN * (target - h) * dt)
                    .clamp(-HEIGHT_INTEGRAL_MAX_MPS, HEIGHT_INTEGRAL_MAX_MPS);
                self.climb_integral = (i, Some(time_s));
            }
            None => self.climb_integral = (0.0, None),
        }
    }

    /// The rangefinder's height above the floor while its readings are fresh: then the height
    /// is held by our climb-rate loop on it (the estimate, which may jump or wander, plays no
    /// part).
    fn climb_height(&self, time_s: f64) -> Option<f64> {
        self.floor.and(self.range_m(time_s))
    }

    /// The heading at `time_s` (NED, clockwise from north): ATTITUDE's, advanced by its yaw
    /// rate for at most [`YAW_PREDICT_MAX_S`].
    fn heading_now(&self, time_s: f64) -> Option<f64> {
        self.yaw
            .map(|(yaw, rate, t)| yaw + rate * (time_s - t).clamp(0.0, YAW_PREDICT_MAX_S))
    }

    /// The setpoint message for the current state: the planner's velocity while flying (zero
    /// otherwise, and zero while no heading is known), turned into NED, and the height target.
    fn setpoint_message(
        &self,
        time_s: f64,
        boot_ms: u32,
        target: (u8, u8),
    ) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        let heading = self.heading_now(time_s);
        let vel = if matches!(self.state, State::Flying) && heading.is_some() {
            self.setpoint
        } else {
            BodyVelocity::default()
        };
        let b = body_ned_from_flu(vel, 0.0);
        let (s, c) = heading.unwrap_or(0.0).sin_cos();
        let north = c * b.forward_mps - s * b.right_mps;
        let east = s * b.forward_mps + c * b.right_mps;
        let altitude = self.reference_m()
            + self
                .altitude_target_m()
                .unwrap_or(self.config.hold_altitude_m);
        // While the rangefinder is fresh the height is ours, a climb rate towards the target;
        // otherwise a z target (above the floor where it was last placed).
        let target_height = self
            .altitude_target_m()
            .unwrap_or(self.config.hold_altitude_m);
        let (mask, climb) = match self.climb_height(time_s) {
            Some(h) => {
                let v = self.config.vertical_speed_mps;
                let pi = HEIGHT_GAIN_PER_S * (target_height - h) + self.climb_integral.0;
                (VELOCITY_CLIMB_MASK, pi.clamp(-v, v))
            }
            None => (VELOCITY_ALTITUDE_MASK, 0.0),
        };
        // `+ 0.0` turns the -0.0 of a negated zero into 0.0.
        let f = |x: f64| x as f32 + 0.0;
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: boot_ms,
            x: 0.0,
            y: 0.0,
            z: f(-altitude),
            vx: f(north),
            vy: f(east),
            vz: f(-climb),
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: 0.0,
            yaw_rate: f(b.yaw_rate_cw_radps),
            type_mask: PositionTargetTypemask::from_bits_truncate(mask),
            target_system: target.0,
            target_component: target.1,
            coordinate_frame: LOCAL_NED,
        }
    }
}

fn hold_params() -> [f32; 7] {
    let [p1, p2, p3] = Px4Mode::HOLD.set_mode_params();
    [p1, p2, p3, 0.0, 0.0, 0.0, 0.0]
}

/// Milliseconds as MAVLink's `time_boot_ms` (wraps after 49 days, as MAVLink's does).
fn time_boot_ms(elapsed_s: f64) -> u32 {
    let ms = (elapsed_s.max(0.0) * 1000.0) as u64;
    (ms & u64::from(u32::MAX)) as u32
}

#[cfg(test)]
#[path = "machine_tests.rs"]
mod tests;
