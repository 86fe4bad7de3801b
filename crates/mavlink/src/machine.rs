//! The protocol as a plain state machine: MAVLink messages and planner setpoints in, MAVLink
//! messages out, every time explicit. No I/O: [`crate::MavlinkLink`] wraps it around a
//! connection, and the tests drive it tick by tick.

use crate::command::{Outcome, Pending, Request};
use crate::config::LinkConfig;
use crate::failsafe::{Failsafe, FailsafeStage, HoldReason};
use crate::frames::{NedState, body_ned_from_flu, world_pose};
use crate::px4::Px4Mode;
use crate::state::{AbortReason, AutopilotStatus, Estimate, MachineCounters, State, Transition};
use mavlink::MavHeader;
use mavlink::dialects::common::{
    HEARTBEAT_DATA, MavAutopilot, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use scoutflow_msg::{BodyVelocity, Pose2};
use std::collections::VecDeque;

/// SET_POSITION_TARGET_LOCAL_NED `type_mask` for a velocity and yaw-rate setpoint: position,
/// acceleration and yaw ignored (bits 0-2, 6-8, 10), velocity and yaw rate used. 0x05C7 = 1479.
pub const VELOCITY_YAW_RATE_MASK: u16 = 0x05C7;

/// `MAV_FRAME_BODY_NED` (8). MAVLink marks it superseded by `MAV_FRAME_BODY_FRD` (12), but
/// PX4's offboard handling of SET_POSITION_TARGET_LOCAL_NED accepts only `MAV_FRAME_LOCAL_NED`
/// and `MAV_FRAME_BODY_NED` (PX4 user guide, Offboard mode), so 8 it is.
#[allow(deprecated)]
pub const BODY_NED: MavFrame = MavFrame::MAV_FRAME_BODY_NED;

/// Slack on periodic sends, so a period of 0.1 s polled every 0.05 s stays 0.1 s, seconds.
const TIME_SLACK_S: f64 = 1e-3;

/// How many state transitions [`OffboardMachine::take_transitions`] keeps (oldest dropped).
pub const TRANSITION_LOG_CAPACITY: usize = 256;

/// The MAVLink offboard protocol of one vehicle: a plain state machine.
#[derive(Debug, Clone)]
pub struct OffboardMachine {
    config: LinkConfig,
    state: State,
    failsafe: Failsafe,
    autopilot: Option<AutopilotStatus>,
    engaged: bool,
    setpoint: BodyVelocity,
    fresh_setpoint: bool,
    last_setpoint_sent_s: Option<f64>,
    stream_since_s: Option<f64>,
    last_heartbeat_sent_s: Option<f64>,
    pending: Option<Pending>,
    /// When the last request was accepted, waiting for the heartbeat to show it.
    awaiting_since_s: Option<f64>,
    /// Whether a heartbeat showed the mode we want in the current state.
    confirmed: bool,
    yaw: Option<(f64, f64)>,
    world_from_local: Option<Pose2>,
    estimate: Option<Estimate>,
    epoch_s: Option<f64>,
    transitions: VecDeque<Transition>,
    counters: MachineCounters,
}

impl OffboardMachine {
    /// A machine with this configuration, waiting for an autopilot.
    pub fn new(config: LinkConfig) -> Self {
        Self {
            config,
            state: State::WaitingForAutopilot,
            failsafe: Failsafe::new(config.failsafe),
            autopilot: None,
            engaged: false,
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

    /// The transitions since the last call, oldest first.
    pub fn take_transitions(&mut self) -> Vec<Transition> {
        self.transitions.drain(..).collect()
    }

    /// Ask to fly: stream, switch to OFFBOARD, arm, then fly the planner's setpoints.
    pub fn engage(&mut self) {
        self.engaged = true;
    }

    /// Ask for the autopilot's hold mode now, and stop flying setpoints until
    /// [`engage`](Self::engage).
    pub fn request_hold(&mut self, time_s: f64) {
        self.engaged = false;
        if self.autopilot.is_some() {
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
                    self.yaw = Some((yaw, rate));
                } else {
                    self.counters.ignored += 1;
                }
            }
            MavMessage::LOCAL_POSITION_NED(lp) if from_target => {
                let Some((yaw, rate)) = self.yaw else {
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
            }
            _ => self.counters.ignored += 1,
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
            State::SwitchingToOffboard if a.mode.is_offboard() => {
                self.pending = None;
                self.after_offboard(time_s, a.armed);
            }
            State::Arming if a.armed && a.mode.is_offboard() => {
                self.pending = None;
                self.set_state(time_s, State::Flying);
                self.confirmed = true;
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
            (Request::Arm, Outcome::Accepted, State::Arming) => self.fly(time_s),
            (Request::Hold, Outcome::Accepted, State::Hold(_)) => {
                self.awaiting_since_s.get_or_insert(time_s);
            }
            (Request::Hold, _, State::Hold(_)) => {
                // Refused: ask again after a timeout.
                self.pending =
                    Some(Pending::new(Request::Hold, hold_params(), None).not_before(time_s));
            }
            (Request::Offboard | Request::Arm, Outcome::Refused(code), _) => {
                self.abort(
                    time_s,
                    AbortReason::Refused {
                        request,
                        mav_result: code,
                    },
                );
            }
            (Request::Offboard | Request::Arm, Outcome::NoAnswer, _) => {
                self.abort(time_s, AbortReason::NoAnswer { request });
            }
            _ => {}
        }
    }

    fn after_offboard(&mut self, time_s: f64, armed: bool) {
        if armed {
            self.fly(time_s);
        } else {
            self.set_state(time_s, State::Arming);
            self.pending = Some(Pending::new(
                Request::Arm,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                Some(self.config.command_attempts),
            ));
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
        if reason == HoldReason::SetpointsStopped && !self.config.resume_after_failsafe {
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
                    self.setpoint_message(boot_ms, target),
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
            State::Standby | State::Preempted { .. } | State::Aborted(_) => {
                if quiet {
                    self.set_state(time_s, State::WaitingForAutopilot);
                } else if self.engaged && nominal {
                    self.set_state(time_s, State::Prestream);
                }
            }
            State::Prestream => {
                if quiet || !nominal {
                    self.set_state(time_s, State::Standby);
                } else if self
                    .stream_since_s
                    .is_some_and(|t| time_s - t >= self.config.prestream_s)
                {
                    self.request_offboard(time_s);
                }
            }
            State::SwitchingToOffboard | State::Arming | State::Flying | State::Hover => {
                match stage {
                    FailsafeStage::Hold(reason) => self.enter_hold(time_s, reason),
                    FailsafeStage::Hover if self.state == State::Flying => {
                        self.set_state_same_mode(time_s, State::Hover);
                    }
                    FailsafeStage::Nominal if self.state == State::Hover => {
                        self.set_state_same_mode(time_s, State::Flying);
                    }
                    _ => {}
                }
            }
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

    fn request_offboard(&mut self, time_s: f64) {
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

    /// The setpoint message for the current state.
    fn setpoint_message(
        &self,
        boot_ms: u32,
        target: (u8, u8),
    ) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        let flying = matches!(self.state, State::Flying);
        let vel = if flying {
            self.setpoint
        } else {
            BodyVelocity::default()
        };
        let up = match (self.config.hold_altitude_m, self.estimate) {
            (Some(h), Some(e)) if matches!(self.state, State::Flying | State::Hover) => {
                (h - e.altitude_m).clamp(-0.5, 0.5)
            }
            _ => 0.0,
        };
        let b = body_ned_from_flu(vel, up);
        // `+ 0.0` turns the -0.0 of a negated zero into 0.0.
        let f = |x: f64| x as f32 + 0.0;
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: boot_ms,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            vx: f(b.forward_mps),
            vy: f(b.right_mps),
            vz: f(b.down_mps),
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: 0.0,
            yaw_rate: f(b.yaw_rate_cw_radps),
            type_mask: PositionTargetTypemask::from_bits_truncate(VELOCITY_YAW_RATE_MASK),
            target_system: target.0,
            target_component: target.1,
            coordinate_frame: BODY_NED,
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
