//! The demo graph flown through the MAVLink backend: `tests/graphs/mavlink.yaml` (the demo with
//! low-level control's `backend: mavlink`) is launched against an autopilot stand-in written
//! with pymavlink (crates/mavlink/autopilot/standin.py: no MAVLink byte on the autopilot's side
//! comes from our code). The mission's planners fly the stand-in's vehicle over MAVLink 2 in
//! OFFBOARD mode with body-frame velocity setpoints; at the end the vehicle is handed to the
//! autopilot's hold mode. Python comes from `SCOUTFLOW_PYTHON` or `$HOME/.cache/scoutflow-venv`
//! (pymavlink installed from crates/mavlink/autopilot/requirements.txt when missing); where that
//! cannot be had the test fails if `SCOUTFLOW_REQUIRE_MAVLINK` is set (CI) and says "not run"
//! otherwise.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../crates/mavlink/tests/support/python.rs"]
mod python;
use python::python_with_pymavlink;

/// The pymavlink autopilot stand-in's folder.
fn autopilot_dir() -> PathBuf {
    root().join("crates/mavlink/autopilot")
}

mod common;
use common::{Killed, free_port, free_udp_port};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_demo_graph_flies_a_pymavlink_autopilot_in_offboard() {
    let python = match python_with_pymavlink(&autopilot_dir()) {
        Ok(p) => p,
        Err(e) => {
            assert!(
                std::env::var_os("SCOUTFLOW_REQUIRE_MAVLINK").is_none(),
                "pymavlink is needed: {e}"
            );
            eprintln!("not run: {e}");
            return;
        }
    };
    let mission = format!("mavg{}", std::process::id());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(&mission);
    std::fs::create_dir_all(&dir).unwrap();
    // The shipped graph, with the stand-in's port and an absolute map path.
    let port = free_udp_port();
    let text = std::fs::read_to_string(root().join("tests/graphs/mavlink.yaml"))
        .unwrap()
        .replace("udpin:0.0.0.0:14540", &format!("udpin:127.0.0.1:{port}"))
        .replace(
            "../../maps/case1-empty.yaml",
            &root().join("maps/case1-empty.yaml").display().to_string(),
        );
    let graph = dir.join("mavlink.yaml");
    std::fs::write(&graph, text).unwrap();
    let record = dir.join("autopilot.jsonl");
    // The stand-in's vehicle starts elsewhere in its own NED frame (the anchor puts its first
    // pose at the map's start pose), disarmed in position mode.
    let _autopilot = Killed(
        Command::new(&python)
            .arg(autopilot_dir().join("standin.py"))
            .args(["--port", &port.to_string(), "--record"])
            .arg(&record)
            .args([
                "--duration",
                "60",
                "--north",
                "3",
                "--east",
                "-2",
                "--yaw",
                "0.4",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let run_dir = dir.join("run");
    let started = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .current_dir(root())
        .arg("launch")
        .arg(&graph)
        .args(["--mission", &mission, "--listen"])
        .arg(format!("tcp/127.0.0.1:{}", free_port()))
        .args(["--time-limit", "12", "--health-every", "0", "--run-dir"])
        .arg(&run_dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "the launch took {:?}",
        started.elapsed()
    );
    // 12 s of a 10 m room is not the whole search: the mission ends at its time limit (2).
    assert_eq!(out.status.code(), Some(2), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("in OFFBOARD and armed; the mission starts"),
        "{stdout}\n{stderr}"
    );

    // What the node saw: poses and commands both ways, the hold at the end.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("mavlink.json")).unwrap())
            .unwrap();
    assert!(summary["poses"].as_u64().unwrap() >= 150, "{summary}");
    assert!(summary["commands"].as_u64().unwrap() >= 50, "{summary}");
    assert!(
        summary["final_state"].as_str().unwrap().starts_with("Hold"),
        "{summary}"
    );

    // What the autopilot got, as pymavlink decoded it.
    std::thread::sleep(Duration::from_millis(300));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&record)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let setpoints: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l["event"] == "setpoint").collect();
    assert!(setpoints.len() >= 100, "{} setpoints", setpoints.len());
    for s in &setpoints {
        assert_eq!(s["frame"], 8, "MAV_FRAME_BODY_NED: {s}");
        assert_eq!(s["type_mask"], 0x05C7, "velocity and yaw rate only: {s}");
        assert_eq!(s["v2"], true, "MAVLink 2: {s}");
    }
    let moving = setpoints
        .iter()
        .filter(|s| s["vx"].as_f64().unwrap().hypot(s["vy"].as_f64().unwrap()) > 0.2)
        .count();
    assert!(
        moving >= 50,
        "the planners flew the vehicle: {moving} of {} setpoints over 0.2 m/s",
        setpoints.len()
    );
    let modes: Vec<(i64, i64, bool)> = lines
        .iter()
        .filter(|l| l["event"] == "mode")
        .map(|l| {
            (
                l["main"].as_i64().unwrap(),
                l["sub"].as_i64().unwrap(),
                l["armed"].as_bool().unwrap(),
            )
        })
        .collect();
    // PX4 main mode 6 = OFFBOARD, armed; then 4/3 = AUTO.LOITER (hold) at the end.
    let offboard = modes.iter().position(|m| m.0 == 6);
    let armed = modes.iter().position(|m| m.2);
    let hold = modes.iter().rposition(|m| m.0 == 4 && m.1 == 3);
    assert!(offboard.is_some() && armed.is_some(), "{modes:?}");
    assert!(hold > offboard, "the hold came after OFFBOARD: {modes:?}");
    // The map manager explored the room from the autopilot's poses.
    let best = stdout
        .lines()
        .filter_map(|l| l.split("room 0").nth(1))
        .filter_map(|r| r.split('%').next()?.trim().parse::<f64>().ok())
        .fold(0.0, f64::max);
    assert!(best >= 10.0, "room 0 explored {best} %:\n{stdout}");
    eprintln!(
        "mavlink graph: {} poses, {} commands, {} setpoints at the autopilot ({moving} moving), room 0 {best:.0} %, {}",
        summary["poses"],
        summary["commands"],
        setpoints.len(),
        summary["final_state"]
    );
}
