#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The protocol machine driven by explicit time: an autopilot's messages in (as PX4 would send
//! them), the machine's messages out, no sockets and no sleeping.

use super::*;
use crate::config::TakeoverMode;
use crate::frames::WorldAnchor;
use mavlink::dialects::common::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, EXTENDED_SYS_STATE_DATA,
    GLOBAL_POSITION_INT_DATA, LOCAL_POSITION_NED_DATA, MavCmd, MavDistanceSensor, MavResult,
    MavVtolState,
};

const AP: MavHeader = MavHeader {
    system_id: 1,
    component_id: 1,
    sequence: 0,
};

const POSCTL: Px4Mode = Px4Mode { main: 3, sub: 0 };
const ALTCTL: Px4Mode = Px4Mode { main: 2, sub: 0 };

/// What the simulated autopilot says about itself on every tick of [`run`].
#[derive(Debug, Clone, Copy)]
struct Ap {
    mode: Px4Mode,
    armed: bool,
    /// EXTENDED_SYS_STATE's landed state (none: never sent).
    landed: Option<LandedState>,
    /// Height above the local origin, metres.
    alt: f64,
    /// Heading, NED (clockwise from north), radians.
    yaw: f64,
}

/// An autopilot in `mode`: armed means flying at 1.5 m, disarmed on the ground.
fn ap(mode: Px4Mode, armed: bool) -> Ap {
    Ap {
        mode,
        armed,
        landed: Some(if armed {
            LandedState::InAir
        } else {
            LandedState::OnGround
        }),
        alt: if armed { 1.5 } else { 0.0 },
        yaw: 0.0,
    }
}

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

/// The state messages of `a` at `t`: attitude, local position, and the landed state.
fn state_messages(t: f64, a: &Ap) -> Vec<MavMessage> {
    let ms = (t * 1000.0) as u32;
    let mut v = vec![
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms,
            yaw: a.yaw as f32,
            ..ATTITUDE_DATA::default()
        }),
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            z: -a.alt as f32,
            ..LOCAL_POSITION_NED_DATA::default()
        }),
    ];
    if let Some(landed) = a.landed {
        v.push(MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: match landed {
                LandedState::Undefined => MavLandedState::MAV_LANDED_STATE_UNDEFINED,
                LandedState::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                LandedState::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
                LandedState::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                LandedState::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
            },
        }));
    }
    v
}

/// Drives the machine at 20 Hz from `t0` to `t1` (exclusive), feeding `setpoint` at 10 Hz
/// when given and, with an autopilot, its heartbeat every second and its state every tick;
/// returns everything sent.
fn run(
    m: &mut OffboardMachine,
    t0: f64,
    t1: f64,
    setpoint: Option<BodyVelocity>,
    autopilot: Option<Ap>,
) -> Vec<(f64, MavMessage)> {
    let mut sent = Vec::new();
    let mut k = 0u32;
    loop {
        let t = t0 + f64::from(k) * 0.05;
        if t >= t1 - 1e-9 {
            break;
        }
        if let Some(a) = autopilot {
            if k.is_multiple_of(20) {
                m.on_message(t, &AP, &heartbeat(a.mode, a.armed));
            }
            for msg in state_messages(t, &a) {
                m.on_message(t, &AP, &msg);
            }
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

fn is(c: &COMMAND_LONG_DATA, command: MavCmd) -> bool {
    c.command == command
}

/// A machine with `config` that has just taken over a vehicle holding at 1.5 m, and the time.
fn flying_with(config: LinkConfig) -> (OffboardMachine, f64) {
    let mut m = OffboardMachine::new(config);
    m.engage();
    run(
        &mut m,
        0.0,
        1.5,
        Some(BodyVelocity::default()),
        Some(ap(Px4Mode::HOLD, true)),
    );
    assert_eq!(m.state(), State::SwitchingToOffboard);
    m.on_message(
        1.5,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(m.state(), State::Flying);
    m.on_message(1.5, &AP, &heartbeat(Px4Mode::OFFBOARD, true));
    (m, 1.5)
}

fn flying() -> (OffboardMachine, f64) {
    flying_with(LinkConfig::default())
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
fn an_airborne_armed_vehicle_in_hold_is_taken_over_without_arming() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    let hold = ap(Px4Mode::HOLD, true);
    run(&mut m, 0.0, 0.5, None, Some(hold));
    assert_eq!(m.state(), State::Standby, "not engaged: nothing happens");
    assert!(
        m.autopilot()
            .is_some_and(|a| a.is_px4 && a.armed && a.mode.is_hold())
    );
    m.engage();
    let planner = BodyVelocity::new(0.4, 0.1, 0.2);
    let sent = run(&mut m, 0.5, 1.6, Some(planner), Some(hold));
    let first_cmd = sent
        .iter()
        .position(|(_, m)| matches!(m, MavMessage::COMMAND_LONG(_)))
        .expect("offboard requested");
    let before = setpoints(&msgs(&sent[..first_cmd]));
    // 1 s of prestream at the 10 Hz setpoint rate, zero velocity at the height held, before
    // OFFBOARD is asked for.
    assert!(before.len() >= 10, "{}", before.len());
    for s in &before {
        assert_eq!((s.vx, s.vy, s.yaw_rate), (0.0, 0.0, 0.0));
        assert_eq!(s.coordinate_frame, LOCAL_NED);
        assert_eq!(s.type_mask.bits(), VELOCITY_ALTITUDE_MASK);
        assert!((s.z + 1.5).abs() < 1e-6, "z {}", s.z);
    }
    assert!(
        sent[first_cmd].0 - sent[0].0 >= 1.0 - 1e-9,
        "offboard asked only after the prestream"
    );
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1);
    assert!(is(&cmd[0], MavCmd::MAV_CMD_DO_SET_MODE));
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
    assert_eq!(m.state(), State::Flying, "armed already: flying at once");

    // Now the planner's setpoint flies: facing north, forward is north and left is west.
    let offboard = Ap {
        mode: Px4Mode::OFFBOARD,
        ..hold
    };
    let sent = run(&mut m, 1.6, 2.0, Some(planner), Some(offboard));
    let sp = setpoints(&msgs(&sent));
    assert!(sp.len() >= 3);
    for s in &sp {
        assert_eq!(s.coordinate_frame as u8, 1, "MAV_FRAME_LOCAL_NED");
        assert_eq!(s.type_mask.bits(), 0x05E3);
        assert_eq!((s.vx, s.vy, s.vz, s.yaw_rate), (0.4, -0.1, 0.0, -0.2));
        assert!((s.z + 1.5).abs() < 1e-6);
    }
    assert_eq!(m.counters().arm_requests, 0, "never armed");
    let states: Vec<State> = m.take_transitions().iter().map(|t| t.to).collect();
    assert_eq!(
        states,
        [
            State::Standby,
            State::Prestream,
            State::SwitchingToOffboard,
            State::Flying
        ]
    );
    assert!(m.commanded());
}

#[test]
fn the_body_velocity_is_turned_into_north_and_east_by_the_heading() {
    // Facing east (NED yaw pi/2): forward is east, left is north.
    let (mut m, t) = flying();
    let east = Ap {
        yaw: std::f64::consts::FRAC_PI_2,
        ..ap(Px4Mode::OFFBOARD, true)
    };
    let sent = run(
        &mut m,
        t,
        t + 0.5,
        Some(BodyVelocity::new(0.4, 0.1, 0.0)),
        Some(east),
    );
    let sp = setpoints(&msgs(&sent));
    let last = sp.last().unwrap();
    assert!((last.vx - 0.1).abs() < 1e-6, "north {}", last.vx);
    assert!((last.vy - 0.4).abs() < 1e-6, "east {}", last.vy);
}

#[test]
fn a_vehicle_on_the_ground_is_refused_and_never_armed_without_takeoff() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    let sent = run(
        &mut m,
        0.0,
        5.0,
        Some(BodyVelocity::default()),
        Some(ap(POSCTL, false)),
    );
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::OnGround { armed: false })
    );
    assert!(commands(&msgs(&sent)).is_empty(), "no command at all");
    assert!(setpoints(&msgs(&sent)).is_empty(), "no setpoint either");
    assert_eq!(m.counters().arm_requests, 0);
    let why = AbortReason::OnGround { armed: false }.to_string();
    assert!(
        why.contains("takeoff: true") && why.contains("on the ground"),
        "{why}"
    );
    // A hold at the end is not asked of a vehicle never commanded.
    m.request_hold(5.0);
    assert!(commands(&m.poll(5.1)).is_empty());
    assert!(!m.commanded());
    // Armed on the ground (someone else armed it): still refused.
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    let armed_on_ground = Ap {
        alt: 0.0,
        landed: Some(LandedState::OnGround),
        ..ap(POSCTL, true)
    };
    let sent = run(
        &mut m,
        0.0,
        2.0,
        Some(BodyVelocity::default()),
        Some(armed_on_ground),
    );
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::OnGround { armed: true })
    );
    assert!(commands(&msgs(&sent)).is_empty());
}

#[test]
fn modes_not_allowed_landing_and_disarmed_in_the_air_are_refused() {
    let refused = |a: Ap, config: LinkConfig| {
        let mut m = OffboardMachine::new(config);
        m.engage();
        let sent = run(&mut m, 0.0, 2.0, Some(BodyVelocity::default()), Some(a));
        assert!(commands(&msgs(&sent)).is_empty(), "{a:?}");
        m.state()
    };
    assert_eq!(
        refused(ap(ALTCTL, true), LinkConfig::default()),
        State::Aborted(AbortReason::ModeNotAllowed { mode: ALTCTL })
    );
    assert_eq!(
        refused(ap(Px4Mode::OFFBOARD, true), LinkConfig::default()),
        State::Aborted(AbortReason::ModeNotAllowed {
            mode: Px4Mode::OFFBOARD
        }),
        "another program's OFFBOARD is not taken over by default"
    );
    let landing = Ap {
        landed: Some(LandedState::Landing),
        ..ap(Px4Mode::HOLD, true)
    };
    assert_eq!(
        refused(landing, LinkConfig::default()),
        State::Aborted(AbortReason::Landing)
    );
    let disarmed_in_air = Ap {
        armed: false,
        ..ap(Px4Mode::HOLD, true)
    };
    assert_eq!(
        refused(disarmed_in_air, LinkConfig::default()),
        State::Aborted(AbortReason::NotArmed)
    );
    let why = AbortReason::ModeNotAllowed { mode: ALTCTL }.to_string();
    assert!(
        why.contains("ALTCTL") && why.contains("takeover_modes"),
        "{why}"
    );
    // Allowed by the configuration: taken over.
    let mut m = OffboardMachine::new(LinkConfig {
        takeover_modes: vec![TakeoverMode::Altitude],
        ..LinkConfig::default()
    });
    m.engage();
    run(
        &mut m,
        0.0,
        0.5,
        Some(BodyVelocity::default()),
        Some(ap(ALTCTL, true)),
    );
    assert_eq!(m.state(), State::Prestream);
    // Another program's OFFBOARD, allowed: flown at once, nothing asked.
    let mut m = OffboardMachine::new(LinkConfig {
        takeover_modes: vec![TakeoverMode::Offboard],
        ..LinkConfig::default()
    });
    m.engage();
    let sent = run(
        &mut m,
        0.0,
        2.0,
        Some(BodyVelocity::default()),
        Some(ap(Px4Mode::OFFBOARD, true)),
    );
    assert!(commands(&msgs(&sent)).is_empty());
    assert_eq!(m.state(), State::Flying);
}

#[test]
fn without_a_landed_state_the_armed_flag_and_height_decide_after_a_wait() {
    let no_landed = |armed: bool, alt: f64| Ap {
        landed: None,
        alt,
        ..ap(Px4Mode::HOLD, armed)
    };
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    run(
        &mut m,
        0.0,
        LANDED_STATE_WAIT_S - 0.1,
        Some(BodyVelocity::default()),
        Some(no_landed(true, 1.2)),
    );
    assert_eq!(m.state(), State::Standby, "waits for EXTENDED_SYS_STATE");
    run(
        &mut m,
        LANDED_STATE_WAIT_S - 0.1,
        LANDED_STATE_WAIT_S + 0.2,
        Some(BodyVelocity::default()),
        Some(no_landed(true, 1.2)),
    );
    assert_eq!(m.state(), State::Prestream);
    // Armed but at 0.1 m: on the ground.
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    run(
        &mut m,
        0.0,
        3.0,
        Some(BodyVelocity::default()),
        Some(no_landed(true, 0.1)),
    );
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::OnGround { armed: true })
    );
}

#[test]
fn with_takeoff_a_landed_vehicle_is_armed_taken_off_then_switched_to_offboard() {
    let mut m = OffboardMachine::new(LinkConfig {
        takeoff: true,
        ..LinkConfig::default()
    });
    let ground = ap(POSCTL, false);
    run(&mut m, 0.0, 0.2, None, Some(ground));
    // The autopilot's global position: the local origin is 488 m above sea level.
    m.on_message(
        0.2,
        &AP,
        &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            alt: 488_000,
            ..GLOBAL_POSITION_INT_DATA::default()
        }),
    );
    m.engage();
    let sent = run(
        &mut m,
        0.2,
        0.5,
        Some(BodyVelocity::default()),
        Some(ground),
    );
    assert_eq!(m.state(), State::Arming);
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1);
    assert!(is(&cmd[0], MavCmd::MAV_CMD_COMPONENT_ARM_DISARM) && cmd[0].param1 == 1.0);
    assert!(
        setpoints(&msgs(&sent)).is_empty(),
        "no stream on the ground"
    );
    m.on_message(
        0.5,
        &AP,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    );
    assert_eq!(m.state(), State::TakingOff);
    let armed_on_ground = Ap {
        armed: true,
        ..ground
    };
    let sent = run(
        &mut m,
        0.5,
        0.6,
        Some(BodyVelocity::default()),
        Some(armed_on_ground),
    );
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1);
    assert!(is(&cmd[0], MavCmd::MAV_CMD_NAV_TAKEOFF));
    assert!(
        (cmd[0].param7 - 489.5).abs() < 1e-3,
        "the hold altitude above sea level: {}",
        cmd[0].param7
    );
    assert!(
        cmd[0].param5.is_nan() && cmd[0].param6.is_nan(),
        "where it is"
    );
    m.on_message(
        0.6,
        &AP,
        &ack(MavCmd::MAV_CMD_NAV_TAKEOFF, MavResult::MAV_RESULT_ACCEPTED),
    );
    // Climbing in AUTO.TAKEOFF: not yet.
    let climbing = Ap {
        mode: Px4Mode { main: 4, sub: 2 },
        armed: true,
        landed: Some(LandedState::Takeoff),
        alt: 0.8,
        yaw: 0.0,
    };
    let sent = run(
        &mut m,
        0.6,
        2.0,
        Some(BodyVelocity::default()),
        Some(climbing),
    );
    assert_eq!(m.state(), State::TakingOff);
    assert!(commands(&msgs(&sent)).is_empty());
    // At 1.4 m in the air, holding: stream, then OFFBOARD.
    let up = Ap {
        mode: Px4Mode::HOLD,
        landed: Some(LandedState::InAir),
        alt: 1.4,
        ..climbing
    };
    let sent = run(&mut m, 2.0, 3.2, Some(BodyVelocity::default()), Some(up));
    let cmd = commands(&msgs(&sent));
    assert_eq!(cmd.len(), 1);
    assert_eq!((cmd[0].param2, cmd[0].param3), (6.0, 0.0));
    m.on_message(
        3.2,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(m.state(), State::Flying);
    let states: Vec<State> = m.take_transitions().iter().map(|t| t.to).collect();
    assert_eq!(
        states,
        [
            State::Standby,
            State::Arming,
            State::TakingOff,
            State::Prestream,
            State::SwitchingToOffboard,
            State::Flying
        ]
    );
    assert_eq!(m.counters().arm_requests, 1);
}

#[test]
fn a_refused_arming_and_a_takeoff_that_never_arrives_abort() {
    let config = LinkConfig {
        takeoff: true,
        ..LinkConfig::default()
    };
    let mut m = OffboardMachine::new(config.clone());
    m.engage();
    let ground = ap(POSCTL, false);
    run(
        &mut m,
        0.0,
        0.3,
        Some(BodyVelocity::default()),
        Some(ground),
    );
    assert_eq!(m.state(), State::Arming);
    m.on_message(
        0.3,
        &AP,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_DENIED,
        ),
    );
    assert_eq!(
        m.state(),
        State::Aborted(AbortReason::Refused {
            request: Request::Arm,
            mav_result: 2
        })
    );
    let why = m.state().to_string();
    assert!(
        why.contains("refused arming") && why.contains("denied"),
        "{why}"
    );
    // Still on the ground, disarmed: a hold at the end is not asked for.
    m.request_hold(0.3);
    assert!(commands(&m.poll(0.35)).is_empty());
    // Armed already on the ground; the take-off is accepted but the vehicle stays low.
    let mut m = OffboardMachine::new(LinkConfig {
        takeoff_timeout_s: 2.0,
        ..config
    });
    m.engage();
    let low = Ap {
        alt: 0.05,
        landed: Some(LandedState::OnGround),
        ..ap(POSCTL, true)
    };
    let sent = run(&mut m, 0.0, 0.3, Some(BodyVelocity::default()), Some(low));
    let cmd = commands(&msgs(&sent));
    assert!(
        is(&cmd[0], MavCmd::MAV_CMD_NAV_TAKEOFF),
        "armed: take-off at once"
    );
    assert!(
        cmd[0].param7.is_nan(),
        "no global position: PX4's own altitude"
    );
    m.on_message(
        0.3,
        &AP,
        &ack(MavCmd::MAV_CMD_NAV_TAKEOFF, MavResult::MAV_RESULT_ACCEPTED),
    );
    run(&mut m, 0.3, 2.5, Some(BodyVelocity::default()), Some(low));
    assert!(matches!(
        m.state(),
        State::Aborted(AbortReason::TakeoffTimedOut { reached_cm: 5 })
    ));
}

#[test]
fn temporary_rejection_is_retried_and_a_denial_aborts() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    let hold = ap(Px4Mode::HOLD, true);
    run(&mut m, 0.0, 1.5, Some(BodyVelocity::default()), Some(hold));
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
    let sent = run(&mut m, 2.2, 3.0, Some(BodyVelocity::default()), Some(hold));
    assert!(
        setpoints(&msgs(&sent)).is_empty(),
        "an aborted link streams nothing"
    );
    // Engaging again starts over: checked again, then streaming.
    m.engage();
    run(&mut m, 3.0, 3.1, Some(BodyVelocity::default()), Some(hold));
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
        Some(ap(Px4Mode::HOLD, true)),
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
        Some(ap(Px4Mode::OFFBOARD, true)),
    );
    let t = t + 1.0;
    // The planner stops: its last setpoint was at t - 0.1. The autopilot stays in OFFBOARD
    // until it takes the hold.
    let last = t - 0.1;
    let offboard = ap(Px4Mode::OFFBOARD, true);
    let sent = run(&mut m, t, t + 1.5, None, Some(offboard));
    let transitions = m.take_transitions();
    let hover = transitions.iter().find(|x| x.to == State::Hover).unwrap();
    let hold = transitions
        .iter()
        .find(|x| x.to == State::Hold(HoldReason::SetpointsStopped))
        .unwrap();
    assert!((hover.time_s - last - 0.5).abs() <= 0.051, "{hover:?}");
    assert!((hold.time_s - last - 1.5).abs() <= 0.051, "{hold:?}");
    // Setpoints never stop (PX4 stays in offboard): moving before the hover, zero after, the
    // height always.
    for (when, msg) in &sent {
        if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = msg {
            let want = if *when < hover.time_s { 0.5 } else { 0.0 };
            assert_eq!(s.vx, want, "at {when}");
            assert!((s.z + 1.5).abs() < 1e-6);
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
    assert!(is(&cmd[0], MavCmd::MAV_CMD_DO_SET_MODE));
    assert_eq!(
        (cmd[0].param1, cmd[0].param2, cmd[0].param3),
        (1.0, 4.0, 3.0)
    );
    // Unanswered: resent; accepted: not asked again while the heartbeat catches up; once the
    // heartbeat shows AUTO.LOITER, no more.
    let sent = run(&mut m, t + 1.5, t + 2.3, None, Some(offboard));
    assert!(!commands(&msgs(&sent)).is_empty());
    m.on_message(
        t + 2.3,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    let sent = run(&mut m, t + 2.3, t + 3.3, None, Some(offboard));
    assert!(
        commands(&msgs(&sent)).is_empty(),
        "{:?}",
        commands(&msgs(&sent))
    );
    let held = ap(Px4Mode::HOLD, true);
    let sent = run(&mut m, t + 3.3, t + 4.0, None, Some(held));
    assert!(commands(&msgs(&sent)).is_empty());
    assert_eq!(m.state(), State::Hold(HoldReason::SetpointsStopped));
    // The planner comes back: OFFBOARD again, and flying.
    let sent = run(&mut m, t + 4.0, t + 4.2, Some(moving), Some(held));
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
    let (mut m, t) = flying_with(LinkConfig {
        resume_after_failsafe: false,
        ..LinkConfig::default()
    });
    run(
        &mut m,
        t,
        t + 1.0,
        Some(BodyVelocity::default()),
        Some(ap(Px4Mode::OFFBOARD, true)),
    );
    let held = ap(Px4Mode::HOLD, true);
    run(
        &mut m,
        t + 1.0,
        t + 3.0,
        None,
        Some(ap(Px4Mode::OFFBOARD, true)),
    );
    assert_eq!(m.state(), State::Hold(HoldReason::SetpointsStopped));
    run(
        &mut m,
        t + 3.0,
        t + 4.0,
        Some(BodyVelocity::default()),
        Some(held),
    );
    assert_eq!(
        m.state(),
        State::Hold(HoldReason::SetpointsStopped),
        "setpoints alone do not resume"
    );
    m.engage();
    run(
        &mut m,
        t + 4.0,
        t + 4.1,
        Some(BodyVelocity::default()),
        Some(held),
    );
    assert_eq!(m.state(), State::SwitchingToOffboard);
}

#[test]
fn a_quiet_autopilot_gets_a_hold_request_and_is_never_engaged_again_on_its_own() {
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
    assert!(m.link_quiet(t + 3.2));
    // The autopilot comes back (rebooted and holding, or the link healed): the hold is
    // confirmed, OFFBOARD is never asked for again although setpoints keep coming.
    let sent = run(
        &mut m,
        t + 3.2,
        t + 8.0,
        Some(BodyVelocity::new(0.2, 0.0, 0.0)),
        Some(ap(Px4Mode::HOLD, true)),
    );
    assert!(
        !commands(&msgs(&sent)).iter().any(|c| c.param2 == 6.0),
        "no OFFBOARD after a lost link"
    );
    assert_eq!(m.state(), State::Hold(HoldReason::LinkQuiet));
}

#[test]
fn an_autopilot_reboot_ends_the_engagement() {
    let (mut m, t) = flying();
    let offboard = ap(Px4Mode::OFFBOARD, true);
    run(
        &mut m,
        t,
        t + 2.0,
        Some(BodyVelocity::default()),
        Some(offboard),
    );
    // Its clock restarts from 0.3 s.
    m.on_message(
        t + 2.0,
        &AP,
        &MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 300,
            ..ATTITUDE_DATA::default()
        }),
    );
    assert_eq!(m.state(), State::Aborted(AbortReason::Rebooted));
    assert!(m.state().to_string().contains("rebooted"));
    // The freshly booted vehicle, on the ground: nothing is sent to it, never armed.
    let mut sent = Vec::new();
    for k in 0..100u32 {
        let tk = t + 2.05 + f64::from(k) * 0.05;
        if k % 20 == 0 {
            m.on_message(tk, &AP, &heartbeat(POSCTL, false));
        }
        m.set_setpoint(tk, BodyVelocity::default());
        sent.extend(m.poll(tk));
    }
    assert!(commands(&sent).is_empty() && setpoints(&sent).is_empty());
}

#[test]
fn a_pilot_taking_over_preempts_the_link() {
    let (mut m, t) = flying();
    run(
        &mut m,
        t,
        t + 1.0,
        Some(BodyVelocity::default()),
        Some(ap(Px4Mode::OFFBOARD, true)),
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
        Some(ap(POSCTL, true)),
    );
    assert!(setpoints(&msgs(&sent)).is_empty() && commands(&msgs(&sent)).is_empty());
}

#[test]
fn a_stale_heartbeat_right_after_the_switch_does_not_preempt() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    run(
        &mut m,
        0.0,
        1.5,
        Some(BodyVelocity::default()),
        Some(ap(POSCTL, true)),
    );
    m.on_message(
        1.5,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    let t = 1.5;
    assert_eq!(m.state(), State::Flying, "armed already: no arm request");
    m.on_message(t + 0.1, &AP, &heartbeat(POSCTL, true));
    assert_eq!(m.state(), State::Flying);
    // But if OFFBOARD never shows, it gives up.
    run(
        &mut m,
        t,
        t + 3.2,
        Some(BodyVelocity::default()),
        Some(ap(POSCTL, true)),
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
    let held = ap(Px4Mode::HOLD, true);
    run(
        &mut m,
        t + 0.2,
        t + 2.0,
        Some(BodyVelocity::new(0.5, 0.0, 0.0)),
        Some(held),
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
fn the_height_target_moves_from_the_takeover_height_to_the_hold_altitude() {
    let mut m = OffboardMachine::new(LinkConfig::default());
    m.engage();
    // Taken over at 2.0 m: until OFFBOARD is confirmed the target is where the vehicle is,
    // then it comes down at 0.5 m/s to 1.5 m.
    let high = Ap {
        alt: 2.0,
        ..ap(Px4Mode::HOLD, true)
    };
    let before = run(&mut m, 0.0, 1.5, Some(BodyVelocity::default()), Some(high));
    assert_eq!(m.state(), State::SwitchingToOffboard);
    let z: Vec<f32> = setpoints(&msgs(&before)).iter().map(|s| s.z).collect();
    assert!(
        z.iter().all(|z| (z + 2.0).abs() < 1e-6),
        "held where it is before OFFBOARD: {z:?}"
    );
    m.on_message(
        1.5,
        &AP,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    let flying = Ap {
        mode: Px4Mode::OFFBOARD,
        ..high
    };
    let sent = run(
        &mut m,
        1.5,
        3.5,
        Some(BodyVelocity::default()),
        Some(flying),
    );
    let z: Vec<f32> = setpoints(&msgs(&sent)).iter().map(|s| s.z).collect();
    assert!(z.windows(2).all(|w| w[1] >= w[0] - 1e-6), "never up: {z:?}");
    assert!(
        z.windows(2)
            .all(|w| f64::from(w[1] - w[0]) <= 0.5 * 0.1 + 1e-4),
        "at most 0.5 m/s: {z:?}"
    );
    assert!((z[z.len() - 1] + 1.5).abs() < 1e-6, "{z:?}");
    assert!(
        m.altitude_target_m()
            .is_some_and(|h| (h - 1.5).abs() < 1e-9)
    );
    // A configured height.
    let (mut m, t) = flying_with(LinkConfig {
        hold_altitude_m: 2.4,
        vertical_speed_mps: 3.0,
        ..LinkConfig::default()
    });
    let sent = run(
        &mut m,
        t,
        t + 1.0,
        Some(BodyVelocity::default()),
        Some(ap(Px4Mode::OFFBOARD, true)),
    );
    let last = setpoints(&msgs(&sent)).pop().unwrap();
    assert!((last.z + 2.4).abs() < 1e-6 && last.vz == 0.0, "{last:?}");
}

/// A downward rangefinder reading of `h` metres (SIH's: 0 to 100 m).
fn range_down(h: f64) -> MavMessage {
    MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
        time_boot_ms: 0,
        min_distance: 0,
        max_distance: 10_000,
        current_distance: (h * 100.0).round() as u16,
        mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
        id: 0,
        orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
        covariance: 0,
    })
}

/// Flies `m` from `t0` to `t1` over a floor at 0 while the estimate is `bias(t)` off the truth:
/// the vehicle (a first-order height loop, as PX4's on its estimate) follows each setpoint's
/// z from its estimate, the rangefinder (10 Hz) measures the truth. Returns the true heights.
fn fly_over_floor(
    m: &mut OffboardMachine,
    t0: f64,
    t1: f64,
    truth0: f64,
    bias: impl Fn(f64) -> f64,
) -> Vec<(f64, f64)> {
    fly_over_floor_with(m, t0, t1, truth0, bias, 0.0)
}

/// [`fly_over_floor`] with the autopilot's velocity estimate `vel_bias` m/s off (up): a climb
/// rate is flown that much short.
fn fly_over_floor_with(
    m: &mut OffboardMachine,
    t0: f64,
    t1: f64,
    truth0: f64,
    bias: impl Fn(f64) -> f64,
    vel_bias: f64,
) -> Vec<(f64, f64)> {
    let mut truth = truth0;
    let mut out = Vec::new();
    let mut k = 0u32;
    loop {
        let t = t0 + f64::from(k) * 0.05;
        if t >= t1 - 1e-9 {
            break;
        }
        let a = Ap {
            alt: truth + bias(t),
            ..ap(Px4Mode::OFFBOARD, true)
        };
        if k.is_multiple_of(20) {
            m.on_message(t, &AP, &heartbeat(a.mode, a.armed));
        }
        for msg in state_messages(t, &a) {
            m.on_message(t, &AP, &msg);
        }
        if k.is_multiple_of(2) {
            m.on_message(t, &AP, &range_down(truth));
            m.set_setpoint(t, BodyVelocity::default());
        }
        if let Some(sp) = setpoints(&m.poll(t)).pop() {
            if sp.type_mask.bits() & 0x4 == 0 {
                // PX4 holds a z target on its estimate: the estimate goes to -z, the truth with
                // it.
                let est = truth + bias(t);
                truth += (f64::from(-sp.z) - est) * 0.05 * 2.0;
            } else {
                // A climb rate (vz down), flown on the velocity estimate.
                truth -= (f64::from(sp.vz) + vel_bias) * 0.05;
            }
        }
        out.push((t, truth));
        k += 1;
    }
    out
}

#[test]
fn a_downward_rangefinder_holds_the_height_above_the_floor_while_the_estimate_drifts() {
    let (mut m, t) = flying();
    // The estimate drifts up 0.1 m/s from the truth (1 m after 10 s): PX4, holding its
    // estimate at 1.5 m, would put the vehicle on the floor (issue 19's flights in SIH).
    let drift = |t: f64| 0.1 * (t - 1.5).max(0.0);
    let heights = fly_over_floor(&mut m, t, t + 15.0, 1.5, drift);
    let settled: Vec<f64> = heights
        .iter()
        .filter(|(t, _)| *t > 3.0)
        .map(|(_, h)| *h)
        .collect();
    let worst = settled.iter().map(|h| (h - 1.5).abs()).fold(0.0, f64::max);
    assert!(
        worst < 0.1,
        "the true height within 0.1 m of 1.5 m: off by {worst:.3} m"
    );
    // The floor is where the estimate places it: 1.5 m of drift by the end.
    let floor = m.floor_m().unwrap();
    assert!(
        (floor - 1.5).abs() < 0.1,
        "floor at {floor:.3} m in the estimate's frame"
    );
    assert!(m.height_m().is_some_and(|h| (h - 1.5).abs() < 0.1));
    assert!(m.range_m(t + 15.0).is_some_and(|h| (h - 1.5).abs() < 0.1));
    // With a fresh range the height is a climb rate of ours: z ignored, vz towards 1.5 m.
    let sp = setpoints(&m.poll(t + 15.0)).pop().unwrap();
    assert_eq!(sp.type_mask.bits(), VELOCITY_CLIMB_MASK);
    assert!(f64::from(sp.vz).abs() < 0.1, "{sp:?}");

    // A velocity estimate 0.15 m/s off (PX4's in SIH): the loop's integral takes it out.
    let (mut m, t) = flying();
    let heights = fly_over_floor_with(&mut m, t, t + 20.0, 1.5, drift, 0.15);
    let late: Vec<f64> = heights
        .iter()
        .filter(|(s, _)| *s > t + 12.0)
        .map(|(_, h)| *h)
        .collect();
    let worst = late.iter().map(|h| (h - 1.5).abs()).fold(0.0, f64::max);
    // A proportional loop alone would leave 0.15 / HEIGHT_GAIN_PER_S = 0.1 m.
    assert!(
        worst < 0.05,
        "the integral takes the bias out: off by {worst:.3} m"
    );

    // On the estimate only, the same drift takes it to the floor.
    let (mut m, t) = flying_with(LinkConfig {
        height_reference: HeightReference::Estimate,
        ..LinkConfig::default()
    });
    let heights = fly_over_floor(&mut m, t, t + 15.0, 1.5, drift);
    let last = heights.last().unwrap().1;
    assert!(last < 0.3, "on its estimate the vehicle sinks: {last:.2} m");
    assert!(m.floor_m().is_none() && m.range_m(t + 15.0).is_none());
}

#[test]
fn rangefinder_glitches_are_set_aside_and_out_of_range_readings_ignored() {
    let (mut m, t) = flying();
    let a = ap(Px4Mode::OFFBOARD, true);
    let feed = |m: &mut OffboardMachine, t: f64, range: MavMessage| {
        for msg in state_messages(t, &a) {
            m.on_message(t, &AP, &msg);
        }
        m.on_message(t, &AP, &range);
    };
    feed(&mut m, t, range_down(1.5));
    assert!(m.floor_m().is_some_and(|f| f.abs() < 1e-9));
    // The height target starts again above the floor: 1.5 m.
    m.poll(t);
    assert!(
        m.altitude_target_m()
            .is_some_and(|h| (h - 1.5).abs() < 1e-9)
    );
    // One reading 1 m short (a glitch, a box under it) does not move the floor...
    feed(&mut m, t + 0.1, range_down(0.5));
    assert!(
        m.floor_m().is_some_and(|f| f.abs() < 1e-9),
        "{:?}",
        m.floor_m()
    );
    // ...ten in a row do: the floor follows them.
    for k in 2..14 {
        feed(&mut m, t + 0.1 * f64::from(k), range_down(0.5));
    }
    assert!(m.floor_m().is_some_and(|f| f > 0.5), "{:?}", m.floor_m());
    // Out of range (PX4 sends UINT16_MAX) and upward sensors are not heights above the floor.
    let before = m.floor_m();
    let mut up = range_down(3.0);
    if let MavMessage::DISTANCE_SENSOR(d) = &mut up {
        d.orientation = MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_90;
    }
    feed(&mut m, t + 2.0, up);
    let mut far = range_down(0.0);
    if let MavMessage::DISTANCE_SENSOR(d) = &mut far {
        d.current_distance = u16::MAX;
    }
    feed(&mut m, t + 2.1, far);
    assert_eq!(m.floor_m(), before);
    // The z target is the floor plus the hold altitude.
    let sp = setpoints(&m.poll(t + 2.2)).pop().unwrap();
    assert!(
        (f64::from(-sp.z) - (before.unwrap() + 1.5)).abs() < 1e-4,
        "{sp:?}"
    );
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
    // Facing north: left 0.5 (clamped) is west, east -0.5.
    assert_eq!((sp[0].vx, sp[0].vy, sp[0].yaw_rate), (0.0, -0.5, 0.0));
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
            "anchor": {"first_pose": {"x_m": 1.0, "y_m": 2.0, "yaw_rad": 0.0}},
            "hold_altitude_m": 2.0, "takeoff": true, "takeover_modes": ["loiter", "altitude"]}"#,
    )
    .unwrap();
    assert_eq!(c.target_system, Some(1));
    assert_eq!(
        (c.failsafe.hover_after_s, c.failsafe.hold_after_s),
        (0.5, 2.0)
    );
    assert_eq!(c.anchor, WorldAnchor::FirstPose(Pose2::new(1.0, 2.0, 0.0)));
    assert_eq!((c.system_id, c.component_id, c.prestream_s), (1, 191, 1.0));
    assert_eq!((c.hold_altitude_m, c.takeoff), (2.0, true));
    assert_eq!(
        c.takeover_modes,
        [TakeoverMode::Hold, TakeoverMode::Altitude]
    );
    assert!(c.may_take_over(Px4Mode::HOLD) && !c.may_take_over(POSCTL));
    let d = LinkConfig::default();
    assert_eq!(
        (
            d.hold_altitude_m,
            d.takeoff,
            d.takeover_mode_names().as_str()
        ),
        (1.5, false, "hold, position")
    );
    let e = serde_json::from_str::<LinkConfig>(r#"{"hold_after_s": 2.0}"#).unwrap_err();
    assert!(
        e.to_string().contains("unknown field `hold_after_s`"),
        "{e}"
    );
    let e = serde_json::from_str::<LinkConfig>(r#"{"takeover_modes": ["manual"]}"#).unwrap_err();
    assert!(e.to_string().contains("unknown variant `manual`"), "{e}");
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
    assert!(bad(|c| c.hold_altitude_m = f64::INFINITY).contains("hold_altitude_m = inf"));
    assert!(bad(|c| c.hold_altitude_m = 0.1).contains("from 0.3 to 120 m"));
    assert!(bad(|c| c.hold_altitude_m = 500.0).contains("hold_altitude_m = 500"));
    assert!(bad(|c| c.vertical_speed_mps = 0.0).contains("vertical_speed_mps = 0"));
    assert!(bad(|c| c.takeoff_timeout_s = -1.0).contains("takeoff_timeout_s = -1"));
    assert!(bad(|c| c.limits.max_vel_xy_mps = f64::NAN).contains("limits.max_vel_xy_mps"));
    let zero_prestream = LinkConfig {
        prestream_s: 0.0,
        ..LinkConfig::default()
    };
    assert_eq!(zero_prestream.check(), Ok(()));
}
