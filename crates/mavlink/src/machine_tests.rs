#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The protocol machine driven by explicit time: an autopilot's messages in (as PX4 would send
//! them), the machine's messages out, no sockets and no sleeping.

use super::*;
use crate::frames::WorldAnchor;
use mavlink::dialects::common::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, LOCAL_POSITION_NED_DATA, MavCmd, MavResult,
};

const AP: MavHeader = MavHeader {
    system_id: 1,
    component_id: 1,
    sequence: 0,
};

fn heartbeat(mode: Px4Mode, armed: bool) -> MavMessage {
    mode.heartbeat(armed, MavState::MAV_STATE_STANDBY)
}

fn ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command, result })
}

fn commands(out: &[MavMessage]) -> Vec<COMMAND_LONG_DATA> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::COMMAND_LONG(c) => Some(c.clone()),
            _ => None,
        })
        .collect()
}

fn setpoints(out: &[MavMessage]) -> Vec<SET_POSITION_TARGET_LOCAL_NED_DATA> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => Some(s.clone()),
            _ => None,
        })
        .collect()
}

/// Drives the machine at 20 Hz from `t0` to `t1` (exclusive), feeding `setpoint` at 10 Hz
/// when given and an autopilot heartbeat every second; returns everything sent.
fn run(
    m: &mut OffboardMachine,
    t0: f64,
    t1: f64,
    setpoint: Option<BodyVelocity>,
    hb: Option<(Px4Mode, bool)>,
) -> Vec<(f64, MavMessage)> {
    let mut sent = Vec::new();
    let mut k = 0u32;
    loop {
        let t = t0 + f64::from(k) * 0.05;
        if t >= t1 - 1e-9 {
            break;
        }
        if let Some((mode, armed)) = hb
            && k.is_multiple_of(20)
        {
            m.on_message(t, &AP, &heartbeat(mode, armed));
        }
        if let Some(sp) = setpoint
            && k.is_multiple_of(2)
        {
            m.set_setpoint(t, sp);
        }
        sent.extend(m.poll(t).into_iter().map(|msg| (t, msg)));
        k += 1;
    }
    sent
}

fn msgs(v: &[(f64, MavMessage)]) -> Vec<MavMessage> {
    v.iter().map(|(_, m)| m.clone()).collect()
}

const POSCTL: Px4Mode = Px4Mode { main: 3, sub: 0 };

/// A machine that has just reached Flying (disarmed POSCTL autopilot at the start).
fn flying() -> (OffboardMachine, f64) {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    run(
        &mut m,
        0.0,
        1.5,
        Some(BodyVelocity::default()),
        Some((POSCTL, false)),
    );
    m.on_message(
        1.5,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    run(&mut m, 1.5, 1.6, Some(BodyVelocity::default()), None);
    m.on_message(
        1.6,
        &AP,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    );
    assert_eq!(m.state(), State::Flying);
    m.on_message(1.6, &AP, &heartbeat(Px4Mode::OFFBOARD, true));
    (m, 1.6)
}

#[test]
fn heartbeats_go_out_at_1_hz_and_nothing_else_before_an_autopilot() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    let sent = run(
        &mut m,
        0.0,
        3.0,
        Some(BodyVelocity::new(0.3, 0.0, 0.0)),
        None,
    );
    let times: Vec<f64> = sent.iter().map(|(t, _)| *t).collect();
    assert_eq!(times.len(), 3, "{sent:?}");
    assert!((times[1] - 1.0).abs() < 1e-9 && (times[2] - 2.0).abs() < 1e-9);
    match &sent[0].1 {
        MavMessage::HEARTBEAT(h) => {
            assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
            assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(m.state(), State::WaitingForAutopilot);
}

#[test]
fn engaging_streams_first_then_switches_to_offboard_then_arms() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    run(&mut m, 0.0, 0.5, None, Some((POSCTL, false)));
    assert_eq!(m.state(), State::Standby);
    assert!(
        m.autopilot()
            .is_some_and(|a| a.is_px4 && !a.armed && a.mode == POSCTL)
    );
    m.engage();
    let planner = BodyVelocity::new(0.4, 0.1, 0.2);
    let sent = run(&mut m, 0.5, 1.6, Some(planner), Some((POSCTL, false)));
    let first_cmd = sent
        .iter()
        .position(|(_, m)| matches!(m, MavMessage::COMMAND_LONG(_)))
        .expect("offboard requested");
    let before = setpoints(&msgs(&sent[..first_cmd]));
    // 1 s of prestream at the 10 Hz setpoint rate, all zero, before OFFBOARD is asked for.
    assert!(before.len() >= 10, "{}", before.len());
    assert!(
        before
            .iter()
            .all(|s| s.vx == 0.0 && s.vy == 0.0 && s.yaw_rate == 0.0)
    );
    assert!(
        sent[first_cmd].0 - sent[0].0 >= 1.0 - 1e-9,
        "offboard asked only after the prestream"
    );
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1);
    assert_eq!(cmd[0].command, MavCmd::MAV_CMD_DO_SET_MODE);
    assert_eq!(
        (cmd[0].param1, cmd[0].param2, cmd[0].param3),
        (1.0, 6.0, 0.0)
    );
    assert_eq!((cmd[0].target_system, cmd[0].target_component), (1, 1));
    assert_eq!(m.state(), State::SwitchingToOffboard);

    m.on_message(
        1.6,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(m.state(), State::Arming);
    let sent = run(&mut m, 1.6, 1.7, Some(planner), None);
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd[0].command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
    assert_eq!(cmd[0].param1, 1.0);
    m.on_message(
        1.7,
        &AP,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    );
    assert_eq!(m.state(), State::Flying);

    // Now the planner's setpoint flies, in BODY_NED with the velocity + yaw-rate mask.
    let sent = run(
        &mut m,
        1.7,
        2.0,
        Some(planner),
        Some((Px4Mode::OFFBOARD, true)),
    );
    let sp = setpoints(&msgs(&sent));
    assert!(sp.len() >= 3);
    for s in &sp {
        assert_eq!(s.coordinate_frame as u8, 8, "MAV_FRAME_BODY_NED");
        assert_eq!(s.type_mask.bits(), 1479);
        assert_eq!((s.vx, s.vy, s.vz, s.yaw_rate), (0.4, -0.1, 0.0, -0.2));
    }
    let states: Vec<State> = m.take_transitions().iter().map(|t| t.to).collect();
    assert_eq!(
        states,
        [
            State::Standby,
            State::Prestream,
            State::SwitchingToOffboard,
            State::Arming,
            State::Flying
        ]
    );
}

#[test]
fn an_armed_vehicle_already_in_offboard_is_not_asked_again() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    let sent = run(
        &mut m,
        0.0,
        2.0,
        Some(BodyVelocity::default()),
        Some((Px4Mode::OFFBOARD, true)),
    );
    assert!(commands(&msgs(&sent)).is_empty());
    assert_eq!(m.state(), State::Flying);
}

#[test]
fn temporary_rejection_is_retried_and_a_denial_aborts() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    run(
        &mut m,
        0.0,
        1.5,
        Some(BodyVelocity::default()),
        Some((POSCTL, false)),
    );
    m.on_message(
        1.5,
        &AP,
        &ack(
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        ),
    );
    // First sent at 1.05 (after the 1 s prestream): resent once by 1.9.
    let sent = run(&mut m, 1.5, 1.9, Some(BodyVelocity::default()), None);
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1, "one retry after the 0.5 s timeout");
    assert_eq!(cmd[0].confirmation, 1);
    m.on_message(
        2.2,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_DENIED),
    );
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::Refused {
            request: Request::Offboard,
            mav_result: 2
        })
    );
    let sent = run(&mut m, 2.2, 3.0, Some(BodyVelocity::default()), None);
    assert!(
        setpoints(&msgs(&sent)).is_empty(),
        "an aborted link streams nothing"
    );
    // Engaging again starts over.
    m.engage();
    run(&mut m, 3.0, 3.1, Some(BodyVelocity::default()), None);
    assert_eq!(m.state(), State::Prestream);
}

#[test]
fn an_unanswered_request_gives_up_after_its_attempts() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    let sent = run(
        &mut m,
        0.0,
        5.0,
        Some(BodyVelocity::default()),
        Some((POSCTL, false)),
    );
    assert_eq!(commands(&msgs(&sent)).len(), 5);
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::NoAnswer {
            request: Request::Offboard
        })
    );
}

#[test]
fn stopped_setpoints_hover_then_request_hold_then_resume() {
    let (mut m, t) = flying();
    let moving = BodyVelocity::new(0.5, 0.0, 0.0);
    run(
        &mut m,
        t,
        t + 1.0,
        Some(moving),
        Some((Px4Mode::OFFBOARD, true)),
    );
    let t = t + 1.0;
    // The planner stops: its last setpoint was at t - 0.1.
    let last = t - 0.1;
    let sent = run(&mut m, t, t + 1.5, None, None);
    let transitions = m.take_transitions();
    let hover = transitions.iter().find(|x| x.to == State::Hover).unwrap();
    let hold = transitions
        .iter()
        .find(|x| x.to == State::Hold(HoldReason::SetpointsStopped))
        .unwrap();
    assert!((hover.time_s - last - 0.5).abs() <= 0.051, "{hover:?}");
    assert!((hold.time_s - last - 1.5).abs() <= 0.051, "{hold:?}");
    // Setpoints never stop (PX4 stays in offboard): moving before the hover, zero after.
    for (when, msg) in &sent {
        if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = msg {
            let want = if *when < hover.time_s { 0.5 } else { 0.0 };
            assert_eq!(s.vx, want, "at {when}");
        }
    }
    let gaps: Vec<f64> = sent
        .iter()
        .filter(|(_, m)| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
        .map(|(t, _)| *t)
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| w[1] - w[0])
        .collect();
    assert!(gaps.iter().all(|g| *g <= 0.1 + 1e-9), "{gaps:?}");
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1);
    assert_eq!(cmd[0].command, MavCmd::MAV_CMD_DO_SET_MODE);
    assert_eq!(
        (cmd[0].param1, cmd[0].param2, cmd[0].param3),
        (1.0, 4.0, 3.0)
    );
    // Unanswered: resent; accepted: not asked again while the heartbeat catches up; once the
    // heartbeat shows AUTO.LOITER, no more.
    let sent = run(&mut m, t + 1.5, t + 2.3, None, None);
    assert!(!commands(&msgs(&sent)).is_empty());
    m.on_message(
        t + 2.3,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    let sent = run(&mut m, t + 2.3, t + 3.3, None, None);
    assert!(
        commands(&msgs(&sent)).is_empty(),
        "{:?}",
        commands(&msgs(&sent))
    );
    m.on_message(t + 3.3, &AP, &heartbeat(Px4Mode::HOLD, true));
    let sent = run(&mut m, t + 3.3, t + 4.0, None, Some((Px4Mode::HOLD, true)));
    assert!(commands(&msgs(&sent)).is_empty());
    assert_eq!(m.state(), State::Hold(HoldReason::SetpointsStopped));
    // The planner comes back: OFFBOARD again, and flying.
    let sent = run(
        &mut m,
        t + 4.0,
        t + 4.2,
        Some(moving),
        Some((Px4Mode::HOLD, true)),
    );
    let cmd = commands(&msgs(&sent));
    assert_eq!((cmd[0].param2, cmd[0].param3), (6.0, 0.0));
    m.on_message(
        t + 4.2,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(m.state(), State::Flying);
}

#[test]
fn without_resume_a_setpoint_loss_hold_waits_for_engage() {
    let mut m = OffboardMachine::new(LinkConfig {
        resume_after_failsafe: false,
        ..LinkConfig::default()
    });
    m.engage();
    m.on_message(0.0, &AP, &heartbeat(Px4Mode::OFFBOARD, true));
    run(
        &mut m,
        0.0,
        1.0,
        Some(BodyVelocity::default()),
        Some((Px4Mode::OFFBOARD, true)),
    );
    run(&mut m, 1.0, 3.0, None, Some((Px4Mode::HOLD, true)));
    assert_eq!(m.state(), State::Hold(HoldReason::SetpointsStopped));
    run(
        &mut m,
        3.0,
        4.0,
        Some(BodyVelocity::default()),
        Some((Px4Mode::HOLD, true)),
    );
    assert_eq!(
        m.state(),
        State::Hold(HoldReason::SetpointsStopped),
        "setpoints alone do not resume"
    );
    m.engage();
    run(
        &mut m,
        4.0,
        4.1,
        Some(BodyVelocity::default()),
        Some((Px4Mode::HOLD, true)),
    );
    assert_eq!(m.state(), State::SwitchingToOffboard);
}

#[test]
fn a_quiet_autopilot_gets_a_hold_request() {
    let (mut m, t) = flying();
    // Setpoints keep coming; the autopilot's heartbeats stop (its last one at t).
    let sent = run(
        &mut m,
        t,
        t + 3.2,
        Some(BodyVelocity::new(0.2, 0.0, 0.0)),
        None,
    );
    let hold = m
        .take_transitions()
        .into_iter()
        .find(|x| x.to == State::Hold(HoldReason::LinkQuiet))
        .expect("link-quiet hold");
    assert!(hold.time_s > t + 3.0 && hold.time_s <= t + 3.1, "{hold:?}");
    let cmd = commands(&msgs(&sent));
    assert_eq!((cmd[0].param2, cmd[0].param3), (4.0, 3.0));
}

#[test]
fn a_pilot_taking_over_preempts_the_link() {
    let (mut m, t) = flying();
    run(
        &mut m,
        t,
        t + 1.0,
        Some(BodyVelocity::default()),
        Some((Px4Mode::OFFBOARD, true)),
    );
    m.on_message(t + 1.0, &AP, &heartbeat(POSCTL, true));
    assert_eq!(
        m.state(),
        State::Preempted {
            mode: POSCTL,
            armed: true
        }
    );
    let sent = run(
        &mut m,
        t + 1.0,
        t + 5.0,
        Some(BodyVelocity::default()),
        Some((POSCTL, true)),
    );
    assert!(setpoints(&msgs(&sent)).is_empty() && commands(&msgs(&sent)).is_empty());
}

#[test]
fn a_stale_heartbeat_right_after_the_switch_does_not_preempt() {
    let (mut m, t) = {
        let mut m = OffboardMachine::new(LinkConfig::default());
        m.engage();
        run(
            &mut m,
            0.0,
            1.5,
            Some(BodyVelocity::default()),
            Some((POSCTL, true)),
        );
        m.on_message(
            1.5,
            &AP,
            &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
        );
        (m, 1.5)
    };
    assert_eq!(m.state(), State::Flying, "armed already: no arm request");
    m.on_message(t + 0.1, &AP, &heartbeat(POSCTL, true));
    assert_eq!(m.state(), State::Flying);
    // But if OFFBOARD never shows, it gives up.
    run(
        &mut m,
        t,
        t + 3.2,
        Some(BodyVelocity::default()),
        Some((POSCTL, true)),
    );
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::NotConfirmed {
            request: Request::Offboard
        })
    );
}

#[test]
fn a_requested_hold_stops_flying_until_engaged() {
    let (mut m, t) = flying();
    m.request_hold(t);
    assert_eq!(m.state(), State::Hold(HoldReason::Requested));
    let sent = run(
        &mut m,
        t,
        t + 0.2,
        Some(BodyVelocity::new(0.5, 0.0, 0.0)),
        None,
    );
    assert_eq!(commands(&msgs(&sent)).len(), 1);
    assert!(setpoints(&msgs(&sent)).iter().all(|s| s.vx == 0.0));
    m.on_message(t + 0.2, &AP, &heartbeat(Px4Mode::HOLD, true));
    run(
        &mut m,
        t + 0.2,
        t + 2.0,
        Some(BodyVelocity::new(0.5, 0.0, 0.0)),
        Some((Px4Mode::HOLD, true)),
    );
    assert_eq!(m.state(), State::Hold(HoldReason::Requested));
    m.engage();
    run(
        &mut m,
        t + 2.0,
        t + 2.1,
        Some(BodyVelocity::new(0.5, 0.0, 0.0)),
        None,
    );
    assert_eq!(m.state(), State::SwitchingToOffboard);
}

#[test]
fn position_and_attitude_come_back_in_the_world_frame() {
    let mut m = OffboardMachine::new(LinkConfig {
        anchor: WorldAnchor::FirstPose(Pose2::new(1.0, 2.0, 0.0)),
        ..LinkConfig::default()
    });
    m.on_message(0.0, &AP, &heartbeat(POSCTL, false));
    let lp = |x: f32, y: f32, vx: f32, vy: f32| {
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 10,
            x,
            y,
            z: -1.5,
            vx,
            vy,
            vz: -0.1,
        })
    };
    m.on_message(0.0, &AP, &lp(5.0, -3.0, 0.0, 0.0));
    assert!(m.estimate().is_none(), "no attitude yet");
    // Facing north (NED yaw 0): the first pose is the start pose (1, 2, yaw 0), so world +x
    // is north.
    m.on_message(
        0.0,
        &AP,
        &MavMessage::ATTITUDE(ATTITUDE_DATA {
            yawspeed: 0.25,
            ..ATTITUDE_DATA::default()
        }),
    );
    m.on_message(0.0, &AP, &lp(5.0, -3.0, 0.5, 0.0));
    let e = *m.estimate().unwrap();
    assert_eq!(
        (e.pose, e.seq, e.autopilot_time_ms),
        (Pose2::new(1.0, 2.0, 0.0), 0, 10)
    );
    assert!((e.vel.vx_mps - 0.5).abs() < 1e-6 && e.vel.vy_mps.abs() < 1e-6);
    assert!(
        (e.vel.yaw_rate_radps + 0.25).abs() < 1e-6,
        "clockwise 0.25 is -0.25"
    );
    assert!((e.altitude_m - 1.5).abs() < 1e-6 && (e.climb_mps - 0.1).abs() < 1e-6);
    // One metre north, then one metre east (to the vehicle's right: world -y).
    m.on_message(0.1, &AP, &lp(6.0, -3.0, 0.0, 0.5));
    let e = *m.estimate().unwrap();
    assert!((e.pose.x_m - 2.0).abs() < 1e-6 && (e.pose.y_m - 2.0).abs() < 1e-6);
    assert!(
        (e.vel.vy_mps + 0.5).abs() < 1e-6,
        "moving right is negative left"
    );
    m.on_message(0.2, &AP, &lp(6.0, -2.0, 0.0, 0.0));
    let e = *m.estimate().unwrap();
    assert!((e.pose.x_m - 2.0).abs() < 1e-6 && (e.pose.y_m - 1.0).abs() < 1e-6);
    assert_eq!(e.seq, 2);
    // Non-finite numbers are dropped and counted.
    let ignored = m.counters().ignored;
    m.on_message(0.3, &AP, &lp(f32::NAN, 0.0, 0.0, 0.0));
    assert_eq!(m.estimate().unwrap().seq, 2);
    assert_eq!(m.counters().ignored, ignored + 1);
}

#[test]
fn other_systems_and_ground_stations_are_ignored() {
    let mut m = OffboardMachine::new(LinkConfig {
        target_system: Some(2),
        ..LinkConfig::default()
    });
    let gcs = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..HEARTBEAT_DATA::default()
    });
    m.on_message(
        0.0,
        &MavHeader {
            system_id: 255,
            ..AP
        },
        &gcs,
    );
    m.on_message(0.0, &AP, &heartbeat(POSCTL, false));
    assert!(
        m.autopilot().is_none(),
        "system 1 is not the configured target 2"
    );
    let two = MavHeader { system_id: 2, ..AP };
    m.on_message(0.0, &two, &heartbeat(POSCTL, false));
    assert_eq!(m.autopilot().unwrap().system_id, 2);
    // Positions from system 1 do not count.
    m.on_message(0.0, &AP, &MavMessage::ATTITUDE(ATTITUDE_DATA::default()));
    m.on_message(
        0.0,
        &AP,
        &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA::default()),
    );
    assert!(m.estimate().is_none());
    assert_eq!(m.counters().ignored, 4);
    // Nor from another component of the autopilot's system (a camera, say).
    let camera = MavHeader {
        component_id: 100,
        ..two
    };
    m.on_message(
        0.0,
        &camera,
        &MavMessage::ATTITUDE(ATTITUDE_DATA::default()),
    );
    m.on_message(0.0, &two, &MavMessage::ATTITUDE(ATTITUDE_DATA::default()));
    m.on_message(
        0.0,
        &camera,
        &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA::default()),
    );
    assert!(m.estimate().is_none());
    assert_eq!(m.counters().ignored, 6);
}

#[test]
fn non_finite_setpoints_fly_as_zero_and_big_ones_are_clamped() {
    let (mut m, t) = flying();
    m.set_setpoint(t, BodyVelocity::new(f64::NAN, 3.0, f64::NEG_INFINITY));
    let sp = setpoints(&m.poll(t + 0.05));
    assert_eq!((sp[0].vx, sp[0].vy, sp[0].yaw_rate), (0.0, -0.5, 0.0));
}

#[test]
fn altitude_is_held_with_a_vertical_speed_while_flying() {
    let (mut m, t) = flying();
    m.config.hold_altitude_m = Some(1.5);
    m.on_message(t, &AP, &MavMessage::ATTITUDE(ATTITUDE_DATA::default()));
    m.on_message(
        t,
        &AP,
        &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            z: -1.2,
            ..LOCAL_POSITION_NED_DATA::default()
        }),
    );
    m.set_setpoint(t, BodyVelocity::default());
    let sp = setpoints(&m.poll(t + 0.1));
    // 0.3 m low: climb at 0.3 m/s, i.e. vz = -0.3 down.
    assert!((sp[0].vz + 0.3).abs() < 1e-6, "{}", sp[0].vz);
}

#[test]
fn the_transition_log_is_bounded() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    for k in 0..(TRANSITION_LOG_CAPACITY + 10) {
        let t = k as f64;
        m.set_state(
            t,
            if k % 2 == 0 {
                State::Standby
            } else {
                State::Prestream
            },
        );
    }
    assert_eq!(m.take_transitions().len(), TRANSITION_LOG_CAPACITY);
    assert_eq!(m.counters().transitions_dropped, 10);
}

#[test]
fn time_boot_ms_wraps_like_mavlink() {
    assert_eq!(time_boot_ms(1.5), 1500);
    assert_eq!(time_boot_ms(-1.0), 0);
    assert_eq!(time_boot_ms(4_294_967.296), 0);
}

#[test]
fn the_config_reads_from_a_graph_file_block_with_defaults() {
    let c: LinkConfig = serde_json::from_str(
        r#"{"target_system": 1, "failsafe": {"hold_after_s": 2.0},
            "anchor": {"first_pose": {"x_m": 1.0, "y_m": 2.0, "yaw_rad": 0.0}}}"#,
    )
    .unwrap();
    assert_eq!(c.target_system, Some(1));
    assert_eq!(
        (c.failsafe.hover_after_s, c.failsafe.hold_after_s),
        (0.5, 2.0)
    );
    assert_eq!(c.anchor, WorldAnchor::FirstPose(Pose2::new(1.0, 2.0, 0.0)));
    assert_eq!((c.system_id, c.component_id, c.prestream_s), (1, 191, 1.0));
    let e = serde_json::from_str::<LinkConfig>(r#"{"hold_after_s": 2.0}"#).unwrap_err();
    assert!(
        e.to_string().contains("unknown field `hold_after_s`"),
        "{e}"
    );
}

#[test]
fn configs_that_cannot_work_are_refused_by_name() {
    assert_eq!(LinkConfig::default().check(), Ok(()));
    let bad = |f: fn(&mut LinkConfig)| {
        let mut c = LinkConfig::default();
        f(&mut c);
        c.check().unwrap_err().to_string()
    };
    assert!(bad(|c| c.heartbeat_period_s = f64::NAN).contains("heartbeat_period_s = NaN"));
    assert!(bad(|c| c.failsafe.link_timeout_s = 0.0).contains("failsafe.link_timeout_s = 0"));
    assert!(bad(|c| c.prestream_s = -1.0).contains("prestream_s = -1"));
    assert!(bad(|c| c.setpoint_period_s = 1.0).contains("PX4 needs more than 2 Hz"));
    assert!(bad(|c| c.failsafe.hold_after_s = 0.4).contains("must be more than"));
    assert!(bad(|c| c.command_attempts = 0).contains("at least 1"));
    assert!(bad(|c| c.hold_altitude_m = Some(f64::INFINITY)).contains("hold_altitude_m"));
    let zero_prestream = LinkConfig {
        prestream_s: 0.0,
        ..LinkConfig::default()
    };
    assert_eq!(zero_prestream.check(), Ok(()));
}
