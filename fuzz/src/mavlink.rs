//! The MAVLink backend's input: the bytes an autopilot sends over UDP or serial, split into
//! frames by the `mavlink` crate (`MavlinkReader::read_any_message`, v1 or v2, as the link reads
//! them) and fed to `OffboardMachine::on_message`, with the machine polled between frames.
//!
//! Input: byte 0 picks the time between frames (5 to 80 ms) and the planner's setpoint (an
//! ordinary one, one far past the limits, or non-finite components); the rest is the byte
//! stream from the autopilot. After the stream the planner stops sending setpoints and the
//! autopilot falls silent for 6 s.
//!
//! Properties:
//! - nothing panics, and the machine's transition log stays within its capacity;
//! - every estimate is finite (a NaN or infinite LOCAL_POSITION_NED or ATTITUDE never reaches it);
//! - once an autopilot is heard, a message from another system or component changes neither
//!   the autopilot's status nor the estimate;
//! - every SET_POSITION_TARGET_LOCAL_NED is finite, in the local frame with the velocity and
//!   height mask, addressed to the autopilot heard, within the low-level limits (turned by the
//!   heading: each body axis within its limit, so the horizontal speed within sqrt(2) times
//!   it), and its height within the configured range;
//! - no velocity is commanded once the planner's setpoint is older than the failsafe's hover
//!   age, and 6 s after the stream ends the machine no longer streams (it asked for hold, or
//!   waits for an autopilot).

use mavlink::dialects::common::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, EXTENDED_SYS_STATE_DATA, LOCAL_POSITION_NED_DATA, MavCmd,
    MavLandedState, MavMessage, MavResult, MavState, MavVtolState,
};
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};
use scoutflow_mavlink::{
    LOCAL_NED, LinkConfig, MAX_HOLD_ALTITUDE_M, MIN_HOLD_ALTITUDE_M, OffboardMachine, Px4Mode,
    State, TRANSITION_LOG_CAPACITY, VELOCITY_ALTITUDE_MASK,
};
use scoutflow_msg::BodyVelocity;

/// Slack on the limit checks (the setpoint goes through f32).
const EPS: f64 = 1e-6;

/// The planner's setpoint that byte 0 picks.
fn setpoint(b: u8) -> BodyVelocity {
    match (b >> 4) % 4 {
        0 => BodyVelocity::new(0.3, -0.2, 0.1),
        1 => BodyVelocity::new(1e9, -1e9, 50.0),
        2 => BodyVelocity::new(f64::NAN, f64::INFINITY, f64::NEG_INFINITY),
        _ => BodyVelocity::new(-0.5, 0.5, -0.5),
    }
}

/// What one input did (for the seeds' test).
#[derive(Debug, Default)]
pub struct Summary {
    /// Frames decoded.
    pub frames: usize,
    /// Whether the machine was ever `Flying`.
    pub flew: bool,
    /// The state at the end.
    pub end: Option<State>,
}

/// Runs one input through the reader and the machine, checking the properties above.
pub fn run(data: &[u8]) -> Summary {
    let mut summary = Summary::default();
    let Some((&b0, stream)) = data.split_first() else {
        return summary;
    };
    let dt = 0.005 * f64::from(1 + (b0 & 15));
    let sp = setpoint(b0);
    let config = LinkConfig::default();
    let limits = config.limits;
    let hover_after = config.failsafe.hover_after_s;
    let mut m = OffboardMachine::new(config);
    m.engage();
    let mut t = 0.0;
    let mut last_setpoint = f64::NEG_INFINITY;
    let mut reader = MavlinkReader::new(stream);
    // Each read consumes at least one byte or ends the stream: bound it all the same.
    for _ in 0..=stream.len() {
        let (header, msg) = match reader.read_any_message::<MavMessage>() {
            Ok(x) => x,
            Err(MessageReadError::Io(_)) => break,
            Err(MessageReadError::Parse(_)) => continue,
        };
        summary.frames += 1;
        let before = (m.autopilot().copied(), m.estimate().copied());
        m.on_message(t, &header, &msg);
        if let Some(a) = before.0
            && (u32::from(a.system_id) != header.system_id || a.component_id != header.component_id)
        {
            assert_eq!(
                (m.autopilot().copied(), m.estimate().copied()),
                before,
                "a message from {}/{} (not the autopilot {}/{}) changed the machine: {msg:?}",
                header.system_id,
                header.component_id,
                a.system_id,
                a.component_id
            );
        }
        check_estimate(&m);
        m.set_setpoint(t, sp);
        last_setpoint = t;
        let out = m.poll(t);
        check_sent(&m, &out, t, last_setpoint, hover_after, limits);
        summary.flew |= m.state() == State::Flying;
        t += dt;
    }
    // The planner stops and the autopilot falls silent.
    let end = t + 6.0;
    while t < end {
        let out = m.poll(t);
        check_sent(&m, &out, t, last_setpoint, hover_after, limits);
        t += 0.02;
    }
    assert!(
        !m.state().streams() || matches!(m.state(), State::Hold(_)),
        "6 s after the autopilot and the planner fell silent the machine still streams: {:?}",
        m.state()
    );
    assert!(m.take_transitions().len() <= TRANSITION_LOG_CAPACITY);
    summary.end = Some(m.state());
    summary
}

fn check_estimate(m: &OffboardMachine) {
    if let Some(e) = m.estimate() {
        let finite = [
            e.time_s,
            e.pose.x_m,
            e.pose.y_m,
            e.pose.yaw_rad,
            e.vel.vx_mps,
            e.vel.vy_mps,
            e.vel.yaw_rate_radps,
            e.altitude_m,
            e.climb_mps,
        ];
        assert!(finite.iter().all(|x| x.is_finite()), "estimate {e:?}");
    }
}

fn check_sent(
    m: &OffboardMachine,
    out: &[MavMessage],
    t: f64,
    last_setpoint: f64,
    hover_after: f64,
    limits: scoutflow_vehicle::Limits,
) {
    for msg in out {
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = msg else {
            continue;
        };
        let v = [s.vx, s.vy, s.vz, s.yaw_rate, s.z];
        assert!(v.iter().all(|x| x.is_finite()), "setpoint {s:?}");
        assert_eq!(s.coordinate_frame, LOCAL_NED, "{s:?}");
        assert_eq!(s.type_mask.bits(), VELOCITY_ALTITUDE_MASK, "{s:?}");
        let height = -f64::from(s.z);
        assert!(
            (MIN_HOLD_ALTITUDE_M - EPS..=MAX_HOLD_ALTITUDE_M + EPS).contains(&height)
                || m.estimate().is_some(),
            "a height target out of range without an estimate to start from: {s:?}"
        );
        if let Some(a) = m.autopilot() {
            assert_eq!(
                (s.target_system, s.target_component),
                (a.system_id, a.component_id)
            );
        }
        assert!(
            f64::from(s.vx).hypot(f64::from(s.vy))
                <= limits.max_vel_xy_mps * std::f64::consts::SQRT_2 + EPS
                && f64::from(s.yaw_rate.abs()) <= limits.max_yaw_rate_radps + EPS,
            "setpoint past the limits: {s:?}"
        );
        if t - last_setpoint > hover_after + 0.1 {
            assert!(
                s.vx == 0.0 && s.vy == 0.0 && s.yaw_rate == 0.0,
                "velocity commanded {:.2} s after the planner's last setpoint: {s:?}",
                t - last_setpoint
            );
        }
    }
}

/// Seeds: byte streams an autopilot would send, written with the `mavlink` crate's encoder
/// (the library's, not ours): heartbeats of a PX4 in a mode, attitude and local position, and
/// the acknowledgements of the machine's requests, for a take-over into OFFBOARD and a few
/// variations (MAVLink 1, a far or NaN setpoint, a NaN position, a vehicle on the ground that is
/// refused, a second PX4).
pub fn seeds() -> Vec<(String, Vec<u8>)> {
    let ap = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let stranger = MavHeader {
        system_id: 7,
        component_id: 1,
        sequence: 0,
    };
    // An armed vehicle holding in the air that accepts OFFBOARD (the machine takes it over), or
    // (`armed` false) one on the ground, which the machine refuses and never arms.
    let flight = |armed: bool, nan: bool| {
        let mut msgs = Vec::new();
        for k in 0..60u32 {
            let offboard = armed && k >= 20;
            if k % 5 == 0 {
                msgs.push(heartbeat(
                    if offboard {
                        Px4Mode::OFFBOARD
                    } else if armed {
                        Px4Mode::HOLD
                    } else {
                        Px4Mode { main: 3, sub: 0 }
                    },
                    armed,
                ));
                msgs.push(MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                    vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state: if armed {
                        MavLandedState::MAV_LANDED_STATE_IN_AIR
                    } else {
                        MavLandedState::MAV_LANDED_STATE_ON_GROUND
                    },
                }));
            }
            if k == 20 && armed {
                msgs.push(ack(
                    MavCmd::MAV_CMD_DO_SET_MODE,
                    MavResult::MAV_RESULT_ACCEPTED,
                ));
            }
            if k == 24 && !armed {
                msgs.push(ack(
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    MavResult::MAV_RESULT_DENIED,
                ));
            }
            let x = 0.05 * f64::from(k) as f32;
            msgs.push(MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: 100 * k,
                yaw: 0.3,
                yawspeed: 0.01,
                ..ATTITUDE_DATA::default()
            }));
            msgs.push(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: 100 * k,
                x: if nan && k == 30 { f32::NAN } else { x },
                y: -0.5 * x,
                z: if armed { -1.2 } else { 0.0 },
                vx: 0.3,
                vy: -0.1,
                vz: 0.0,
            }));
        }
        msgs
    };
    let encode = |version: MavlinkVersion, header: MavHeader, msgs: &[MavMessage]| {
        let mut out = Vec::new();
        for (i, msg) in msgs.iter().enumerate() {
            let h = MavHeader {
                sequence: (i % 256) as u8,
                ..header
            };
            mavlink::write_versioned_msg(&mut out, version, h, msg).expect("a vector takes it");
        }
        out
    };
    let with_b0 = |b0: u8, bytes: Vec<u8>| {
        let mut v = vec![b0];
        v.extend(bytes);
        v
    };
    let ok = flight(true, false);
    // A second PX4 (system 7) talks once the machine has taken system 1 as its autopilot.
    let mut stranger_between = encode(MavlinkVersion::V2, ap, &ok[..30]);
    stranger_between.extend(encode(MavlinkVersion::V2, stranger, &ok[..40]));
    stranger_between.extend(encode(MavlinkVersion::V2, ap, &ok[30..]));
    vec![
        (
            "offboard-v2".into(),
            with_b0(0x13, encode(MavlinkVersion::V2, ap, &ok)),
        ),
        (
            "offboard-v1".into(),
            with_b0(0x03, encode(MavlinkVersion::V1, ap, &ok)),
        ),
        (
            "offboard-far-setpoint".into(),
            with_b0(0x13 | 0x10, encode(MavlinkVersion::V2, ap, &ok)),
        ),
        (
            "offboard-nan-setpoint".into(),
            with_b0(0x23, encode(MavlinkVersion::V2, ap, &ok)),
        ),
        (
            "offboard-nan-position".into(),
            with_b0(
                0x03,
                encode(
                    MavlinkVersion::V2,
                    ap,
                    &flight(true, true),
                ),
            ),
        ),
        (
            "arming-refused".into(),
            with_b0(
                0x03,
                encode(
                    MavlinkVersion::V2,
                    ap,
                    &flight(false, false),
                ),
            ),
        ),
        ("stranger-between".into(), with_b0(0x03, stranger_between)),
    ]
}

fn heartbeat(mode: Px4Mode, armed: bool) -> MavMessage {
    mode.heartbeat(armed, MavState::MAV_STATE_ACTIVE)
}

fn ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command, result })
}

/// Writes the seeds when `SCOUTFLOW_FUZZ_SEEDS` names a folder ([`crate::write_seeds`]).
pub fn write_seeds_if_asked() {
    crate::write_seeds(seeds);
}

#[cfg(test)]
mod tests {
    use super::*;

    // The seeds exercise what they are named for: a PX4 that accepts takes the machine to
    // Flying and then, silent, to Hold; a vehicle on the ground never flies.
    #[test]
    fn the_seeds_fly_and_hold() {
        let seeds: std::collections::BTreeMap<_, _> = seeds().into_iter().collect();
        for name in [
            "offboard-v2",
            "offboard-v1",
            "offboard-far-setpoint",
            "stranger-between",
        ] {
            let s = run(&seeds[name]);
            assert!(s.frames > 100, "{name}: {s:?}");
            assert!(s.flew, "{name}: {s:?}");
            assert!(matches!(s.end, Some(State::Hold(_))), "{name}: {s:?}");
        }
        let refused = run(&seeds["arming-refused"]);
        assert!(!refused.flew, "{refused:?}");
    }
}
