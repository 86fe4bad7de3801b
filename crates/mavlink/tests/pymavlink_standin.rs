//! The MAVLink backend against an independent MAVLink implementation: a PX4-like autopilot
//! stand-in written with pymavlink (`autopilot/standin.py`), over real UDP on loopback. Every
//! MAVLink byte on the autopilot's side comes from pymavlink.
//!
//! It flies a small search pattern (forward, a left turn, sideways) in body-frame velocity
//! setpoints at 10 Hz, checks that the pose and velocity coming back match the commanded motion
//! in Scoutflow's frames, stops the setpoints and checks the failsafe (hover setpoints, then a
//! hold request the autopilot accepts), kills the autopilot and checks the link-quiet hold,
//! and reads what the stand-in recorded to check frames, masks, values and the order PX4 needs.
//!
//! Python: `SCOUTFLOW_PYTHON` if set, else the venv at `$HOME/.cache/scoutflow-venv` (made
//! with `python3 -m venv` when missing); pymavlink is installed into it from
//! `autopilot/requirements.txt` when missing. Where that cannot be had the test fails if
//! `SCOUTFLOW_REQUIRE_MAVLINK` is set (CI) and says "not run" otherwise.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_mavlink::{HoldReason, LinkConfig, MavlinkLink, Px4Mode, State, WorldAnchor};
use scoutflow_msg::{BodyVelocity, Pose2, wrap_angle};
use serde_json::Value;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "support/python.rs"]
mod python;
use python::python_with_pymavlink;

fn autopilot_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("autopilot")
}

/// Kills the stand-in when the test ends, however it ends.
struct Autopilot(Child);

impl Drop for Autopilot {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Flies `setpoint` at 10 Hz for `duration`, updating the link every 10 ms; returns the
/// estimates seen (link time, pose, velocity).
fn fly(
    link: &mut MavlinkLink,
    duration: f64,
    setpoint: BodyVelocity,
) -> Vec<(f64, Pose2, BodyVelocity)> {
    let start = Instant::now();
    let mut next_setpoint = start;
    let mut seen = Vec::new();
    let mut last_seq = None;
    while start.elapsed().as_secs_f64() < duration {
        if Instant::now() >= next_setpoint {
            link.set_setpoint(setpoint);
            next_setpoint += Duration::from_millis(100);
        }
        link.update().unwrap();
        if let Some(e) = link.estimate()
            && last_seq != Some(e.seq)
        {
            last_seq = Some(e.seq);
            seen.push((e.time_s, e.pose, e.vel));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    seen
}

fn pose_now(link: &MavlinkLink) -> Pose2 {
    link.estimate().expect("an estimate").pose
}

fn assert_pose_near(got: Pose2, want: Pose2, what: &str) {
    let d = (got.x_m - want.x_m).hypot(got.y_m - want.y_m);
    let dyaw = wrap_angle(got.yaw_rad - want.yaw_rad).abs();
    assert!(
        d < 0.15 && dyaw < 0.08,
        "{what}: got {got:?}, want {want:?} ({d:.3} m, {dyaw:.3} rad off)"
    );
}

fn assert_vel_near(seen: &[(f64, Pose2, BodyVelocity)], want: BodyVelocity, what: &str) {
    // The middle of a leg, away from the changes of setpoint.
    let n = seen.len();
    assert!(n >= 20, "{what}: only {n} estimates");
    for (_, _, v) in &seen[n / 3..2 * n / 3] {
        let err = [
            v.vx_mps - want.vx_mps,
            v.vy_mps - want.vy_mps,
            v.yaw_rate_radps - want.yaw_rate_radps,
        ];
        assert!(
            err.iter().all(|e| e.abs() < 0.02),
            "{what}: measured {v:?}, commanded {want:?}"
        );
    }
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

#[test]
fn a_search_pattern_through_a_pymavlink_autopilot() {
    let python = match python_with_pymavlink(&autopilot_dir()) {
        Ok(p) => p,
        Err(why) => {
            assert!(
                std::env::var_os("SCOUTFLOW_REQUIRE_MAVLINK").is_none(),
                "{why}"
            );
            eprintln!("not run: {why}");
            return;
        }
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("pymavlink-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("standin.jsonl");

    // The map's start pose; the stand-in starts somewhere else in its own NED frame, facing
    // 0.3 rad east of north.
    let start = Pose2::new(1.0, 2.0, 0.2);
    let config = LinkConfig {
        anchor: WorldAnchor::FirstPose(start),
        ..LinkConfig::default()
    };
    let mut link = MavlinkLink::open("udpin:127.0.0.1:0", config).unwrap();
    let port = link.local_addr().unwrap().port();
    let mut autopilot = Autopilot(
        Command::new(&python)
            .arg(autopilot_dir().join("standin.py"))
            .args(["--port", &port.to_string(), "--record"])
            .arg(&record)
            .args([
                "--duration",
                "90",
                "--north",
                "5",
                "--east",
                "-3",
                "--yaw",
                "0.3",
                "--start",
                "airborne",
                "--garbage",
            ])
            .stdin(Stdio::null())
            .spawn()
            .unwrap(),
    );

    // 1. The autopilot is heard: PX4, armed, holding at 1.5 m in the air; its first pose is
    // the start pose.
    assert!(
        link.wait_for(Duration::from_secs(30), |l| l.state() == State::Standby
            && l.estimate().is_some()
            && l.autopilot().is_some_and(|a| a.landed.is_some()))
            .unwrap(),
        "no autopilot: {:?}",
        link.stats()
    );
    let ap = *link.autopilot().unwrap();
    assert!(ap.is_px4 && ap.armed && ap.mode == Px4Mode::HOLD, "{ap:?}");
    assert_eq!(
        ap.landed.map(|l| l.0),
        Some(scoutflow_mavlink::LandedState::InAir)
    );
    assert!((link.estimate().unwrap().altitude_m - 1.5).abs() < 1e-3);
    assert_eq!((ap.system_id, ap.component_id), (1, 1));
    assert_pose_near(pose_now(&link), start, "first pose");

    // 2. Engage: prestream, OFFBOARD (taken over, never armed).
    link.engage();
    let t_engage = Instant::now();
    while link.state() != State::Flying {
        assert!(
            t_engage.elapsed() < Duration::from_secs(10),
            "stuck in {:?}",
            link.state()
        );
        fly(&mut link, 0.1, BodyVelocity::default());
    }
    fly(&mut link, 1.2, BodyVelocity::default());
    let ap = *link.autopilot().unwrap();
    assert!(ap.armed && ap.mode.is_offboard(), "{ap:?}");
    let p0 = pose_now(&link);
    assert_pose_near(p0, start, "before the pattern");

    // 3. The pattern: forward 1 m, a quarter turn left, 1 m to the left.
    let forward = BodyVelocity::new(0.5, 0.0, 0.0);
    let turn = BodyVelocity::new(0.0, 0.0, 0.5);
    let left = BodyVelocity::new(0.0, 0.5, 0.0);
    let seen = fly(&mut link, 2.0, forward);
    assert_vel_near(&seen, forward, "forward");
    let p1_want = Pose2::new(
        p0.x_m + p0.yaw_rad.cos(),
        p0.y_m + p0.yaw_rad.sin(),
        p0.yaw_rad,
    );
    assert_pose_near(pose_now(&link), p1_want, "after forward");
    let seen = fly(&mut link, PI, turn);
    assert_vel_near(&seen, turn, "turning left");
    let p2_want = Pose2::new(p1_want.x_m, p1_want.y_m, wrap_angle(p0.yaw_rad + FRAC_PI_2));
    assert_pose_near(pose_now(&link), p2_want, "after the turn");
    let seen = fly(&mut link, 2.0, left);
    assert_vel_near(&seen, left, "sideways left");
    // Left of a vehicle facing p0.yaw + 90 degrees is p0.yaw + 180 degrees.
    let p3_want = Pose2::new(
        p2_want.x_m - p0.yaw_rad.cos(),
        p2_want.y_m - p0.yaw_rad.sin(),
        p2_want.yaw_rad,
    );
    assert_pose_near(pose_now(&link), p3_want, "after sideways");
    link.set_setpoint(left);
    let last_setpoint = link.time_s();

    // 4. The planner stops: hover after 0.5 s, hold after 1.5 s, which the autopilot takes.
    link.take_transitions();
    assert!(
        link.wait_for(Duration::from_secs(3), |l| l.state()
            == State::Hold(HoldReason::SetpointsStopped))
            .unwrap()
    );
    let tr = link.take_transitions();
    let at = |s: State| {
        tr.iter()
            .find(|t| t.to == s)
            .map(|t| t.time_s - last_setpoint)
    };
    let hover = at(State::Hover).expect("hover");
    let hold = at(State::Hold(HoldReason::SetpointsStopped)).expect("hold");
    // Never early; late only by how late this loop got to run.
    assert!(
        (0.5..0.9).contains(&hover),
        "hover {hover:.3} s after the last setpoint"
    );
    assert!(
        (1.5..1.9).contains(&hold),
        "hold {hold:.3} s after the last setpoint"
    );
    let p_hover = pose_now(&link);
    assert!(
        link.wait_for(Duration::from_secs(3), |l| l
            .autopilot()
            .is_some_and(|a| a.mode.is_hold()))
            .unwrap()
    );
    link.spin(Duration::from_millis(500), Duration::from_millis(10))
        .unwrap();
    let p_held = pose_now(&link);
    assert!(
        (p_held.x_m - p_hover.x_m).hypot(p_held.y_m - p_hover.y_m) < 0.02,
        "still after the hover: {p_hover:?} -> {p_held:?}"
    );

    // 5. The autopilot dies: the link goes quiet and the link asks for hold.
    let _ = autopilot.0.kill();
    let _ = autopilot.0.wait();
    assert!(
        link.wait_for(Duration::from_secs(5), |l| l.state()
            == State::Hold(HoldReason::LinkQuiet))
            .unwrap()
    );
    let stats = link.stats();
    assert!(
        stats.bad_frames > 0,
        "the bad-enum heartbeats were counted: {stats:?}"
    );
    assert!(stats.received > 300, "{stats:?}");

    // 6. What the autopilot recorded.
    let text = std::fs::read_to_string(&record).unwrap();
    let events: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let of = |kind: &str| -> Vec<&Value> { events.iter().filter(|e| e["event"] == kind).collect() };
    let heartbeats = of("gcs_heartbeat");
    assert!(heartbeats.len() >= 5);
    for h in &heartbeats {
        assert_eq!(
            (h["type"].as_u64(), h["autopilot"].as_u64()),
            (Some(18), Some(8))
        );
        assert_eq!(h["src"], serde_json::json!([1, 191]));
        assert_eq!(h["v2"], true, "MAVLink 2");
    }
    let setpoints = of("setpoint");
    assert!(setpoints.len() > 80, "{} setpoints", setpoints.len());
    for s in &setpoints {
        assert_eq!(s["frame"].as_u64(), Some(1), "MAV_FRAME_LOCAL_NED: {s}");
        assert_eq!(
            s["type_mask"].as_u64(),
            Some(0x05E3),
            "x/y velocity, z position, yaw rate: {s}"
        );
        assert_eq!(s["target"], serde_json::json!([1, 1]));
        assert_eq!(s["v2"], true);
        assert_eq!(f(s, "vz"), 0.0);
        assert!((f(s, "z") + 1.5).abs() < 1e-6, "the height held: {s}");
    }
    // The body-frame setpoints back from north/east with the heading the stand-in had when
    // each arrived (the link turned them with the heading of its latest ATTITUDE).
    let body = |s: &Value| {
        let (sin, cos) = f(s, "heading").sin_cos();
        let (n, e) = (f(s, "vx"), f(s, "vy"));
        (cos * n + sin * e, -sin * n + cos * e, f(s, "yaw_rate"))
    };
    let near = |a: f64, b: f64| (a - b).abs() < 0.02;
    let commands = of("command");
    let is_cmd = |c: &Value, id: u64, p2: f64| {
        c["command"].as_u64() == Some(id) && c["params"][1].as_f64() == Some(p2)
    };
    let offboard = commands
        .iter()
        .find(|c| is_cmd(c, 176, 6.0) && c["result"].as_u64() == Some(0))
        .expect("OFFBOARD accepted");
    assert_eq!(
        offboard["params"][0].as_f64(),
        Some(1.0),
        "custom mode enabled"
    );
    assert!(
        !commands.iter().any(|c| c["command"].as_u64() == Some(400)),
        "an armed vehicle is never asked to arm"
    );
    let hold_cmd = commands
        .iter()
        .find(|c| is_cmd(c, 176, 4.0))
        .expect("hold requested");
    assert_eq!(
        (hold_cmd["params"][2].as_f64(), hold_cmd["result"].as_u64()),
        (Some(3.0), Some(0))
    );
    let hold_requests = commands.iter().filter(|c| is_cmd(c, 176, 4.0)).count();
    assert_eq!(hold_requests, 1, "accepted at once: asked once");
    let t = |e: &Value| f(e, "t");
    assert!(t(offboard) < t(hold_cmd));
    // PX4's order: setpoints streaming (at 10 Hz, all zero) before OFFBOARD.
    let before: Vec<&&Value> = setpoints.iter().filter(|s| t(s) < t(offboard)).collect();
    assert!(
        before.len() >= 8,
        "{} setpoints before OFFBOARD",
        before.len()
    );
    assert!(
        before
            .iter()
            .all(|s| f(s, "vx") == 0.0 && f(s, "vy") == 0.0 && f(s, "yaw_rate") == 0.0)
    );
    // The pattern in FRD: forward +x, left turn = negative (clockwise) yaw rate, left = -y.
    let has = |fwd: f64, right: f64, r: f64| {
        setpoints.iter().any(|s| {
            let (a, b, c) = body(s);
            near(a, fwd) && near(b, right) && c == r
        })
    };
    assert!(has(0.5, 0.0, 0.0), "forward");
    assert!(has(0.0, 0.0, -0.5), "left turn");
    assert!(has(0.0, -0.5, 0.0), "sideways left");
    assert!(
        !setpoints.iter().any(|s| {
            let (_, right, r) = body(s);
            right > 0.02 || r > 0.0
        }),
        "no sign flips"
    );
    // The failsafe: zero setpoints keep coming after the last moving one, for about a second,
    // then the hold request; and the autopilot never lost its offboard signal.
    let last_moving = setpoints
        .iter()
        .rposition(|s| f(s, "vx") != 0.0 || f(s, "vy") != 0.0)
        .unwrap();
    let hover: Vec<&&Value> = setpoints[last_moving + 1..]
        .iter()
        .filter(|s| t(s) < t(hold_cmd))
        .collect();
    assert!(
        hover.len() >= 7,
        "{} hover setpoints before the hold request",
        hover.len()
    );
    assert!(
        hover
            .iter()
            .all(|s| f(s, "vx") == 0.0 && f(s, "vy") == 0.0 && f(s, "yaw_rate") == 0.0)
    );
    let span = t(hold_cmd) - t(hover[0]);
    assert!(
        (0.7..1.5).contains(&span),
        "hovered {span:.2} s before asking for hold"
    );
    let modes = of("mode");
    assert!(
        modes.iter().all(|m| m["cause"] == "command"),
        "the autopilot's own offboard-loss failsafe never fired: {modes:?}"
    );
    assert!(
        modes
            .iter()
            .any(|m| m["main"].as_u64() == Some(4) && m["sub"].as_u64() == Some(3))
    );
    assert!(!of("garbage").is_empty());
}
