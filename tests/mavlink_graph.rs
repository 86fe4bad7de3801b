//! The demo graph flown through the MAVLink backend: `tests/graphs/mavlink.yaml` (the demo with
//! low-level control's `backend: mavlink`) is launched against an autopilot stand-in written
//! with pymavlink (crates/mavlink/autopilot/standin.py, a real MAVLink 2 peer over UDP: no
//! MAVLink byte on the autopilot's side comes from our code). Each test plays one situation:
//!
//! - an airborne, armed vehicle in Hold is taken over, flown at its height against a downward
//!   drift (the height held as a z position), handed back to Hold at the end, with `--trace`;
//! - a vehicle on the ground is refused and never armed (and with `takeoff: true`, an autopilot
//!   that refuses to arm ends the launch the same way);
//! - with `takeoff: true` a landed vehicle is armed, taken off with PX4's own take-off, then
//!   switched to OFFBOARD;
//! - the autopilot killed in flight ends the launch with exit 3 and a record naming the lost link;
//! - the launcher killed with SIGKILL in flight leaves no node running within a second, and the
//!   vehicle is told to Hold.
//!
//! Python comes from `SCOUTFLOW_PYTHON` or `$HOME/.cache/scoutflow-venv` (pymavlink installed
//! from crates/mavlink/autopilot/requirements.txt when missing); where that cannot be had the
//! tests fail if `SCOUTFLOW_REQUIRE_MAVLINK` is set (CI) and say "not run" otherwise. The tests
//! run one at a time (each launches six processes and times things).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde_json::Value;

#[path = "../crates/mavlink/tests/support/python.rs"]
mod python;
use python::python_with_pymavlink;

mod common;
use common::{Killed, Running, children_of, free_port, free_udp_port};

/// One launch at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The pymavlink autopilot stand-in's folder.
fn autopilot_dir() -> PathBuf {
    root().join("crates/mavlink/autopilot")
}

/// Python with pymavlink, or `None` (and the test says "not run") where there is none and CI
/// does not require it.
fn python() -> Option<PathBuf> {
    match python_with_pymavlink(&autopilot_dir()) {
        Ok(p) => Some(p),
        Err(e) => {
            assert!(
                std::env::var_os("SCOUTFLOW_REQUIRE_MAVLINK").is_none(),
                "pymavlink is needed: {e}"
            );
            eprintln!("not run: {e}");
            None
        }
    }
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

/// One flight: a folder, the shipped graph on ports of its own, the stand-in.
struct Flight {
    mission: String,
    graph: PathBuf,
    record: PathBuf,
    run_dir: PathBuf,
    port: u16,
    autopilot: Option<Killed>,
}

impl Flight {
    /// The shipped graph with the stand-in's port and the absolute map path, `edit`ed.
    fn new(name: &str, edit: impl Fn(String) -> String) -> Self {
        let mission = format!("mav{name}{}", std::process::id());
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(&mission);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let port = free_udp_port();
        let text = std::fs::read_to_string(root().join("tests/graphs/mavlink.yaml"))
            .unwrap()
            .replace("udpin:0.0.0.0:14540", &format!("udpin:127.0.0.1:{port}"))
            .replace(
                "../../maps/case1-empty.yaml",
                &root().join("maps/case1-empty.yaml").display().to_string(),
            );
        let graph = dir.join("mavlink.yaml");
        std::fs::write(&graph, edit(text)).unwrap();
        Self {
            mission,
            graph,
            record: dir.join("autopilot.jsonl"),
            run_dir: dir.join("run"),
            port,
            autopilot: None,
        }
    }

    /// Starts the stand-in with `args` (it starts elsewhere in its own NED frame; the anchor
    /// puts its first pose at the map's start pose).
    fn start_autopilot(&mut self, python: &Path, args: &[&str]) {
        let child = Command::new(python)
            .arg(autopilot_dir().join("standin.py"))
            .args(["--port", &self.port.to_string(), "--record"])
            .arg(&self.record)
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
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        self.autopilot = Some(Killed(child));
    }

    fn launch(&self, extra: &[&str]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_scoutflow"));
        c.current_dir(root())
            .arg("launch")
            .arg(&self.graph)
            .args(["--mission", &self.mission, "--listen"])
            .arg(format!("tcp/127.0.0.1:{}", free_port()))
            .args(["--health-every", "0", "--run-dir"])
            .arg(&self.run_dir)
            .args(extra);
        c
    }

    /// What the autopilot got, as pymavlink decoded it.
    fn autopilot_record(&self) -> Vec<Value> {
        std::fs::read_to_string(&self.record)
            .unwrap_or_default()
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    }

    /// The node's `mavlink.json`.
    fn mavlink_json(&self) -> Value {
        let path = self.run_dir.join("mavlink.json");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        serde_json::from_str(&text).unwrap()
    }
}

fn events<'a>(lines: &'a [Value], kind: &str) -> Vec<&'a Value> {
    lines.iter().filter(|l| l["event"] == kind).collect()
}

/// The commands the autopilot got with this MAV_CMD id.
fn commands_with(lines: &[Value], id: u64) -> Vec<&Value> {
    events(lines, "command")
        .into_iter()
        .filter(|c| c["command"].as_u64() == Some(id))
        .collect()
}

/// (main mode, sub mode, armed, cause) of every mode change of the autopilot.
fn modes(lines: &[Value]) -> Vec<(i64, i64, bool, String)> {
    events(lines, "mode")
        .iter()
        .map(|l| {
            (
                l["main"].as_i64().unwrap(),
                l["sub"].as_i64().unwrap(),
                l["armed"].as_bool().unwrap(),
                l["cause"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn an_airborne_vehicle_in_hold_is_taken_over_flown_at_its_height_and_handed_back() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(python) = python() else { return };
    let mut flight = Flight::new("take", |t| t);
    // Armed, holding at 1.5 m; in OFFBOARD it drifts down 0.15 m/s unless its height is held.
    flight.start_autopilot(&python, &["--start", "airborne", "--sink", "0.15"]);
    let trace = flight.run_dir.join("trace.jsonl");
    let started = Instant::now();
    let out = flight
        .launch(&["--time-limit", "12", "--trace"])
        .arg(&trace)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        started.elapsed() < Duration::from_secs(50),
        "the launch took {:?}",
        started.elapsed()
    );
    // 12 s of a 10 m room is not the whole search: the mission ends at its time limit (2).
    assert_eq!(out.status.code(), Some(2), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("in OFFBOARD and armed at 1.50 m; the mission starts"),
        "{stdout}\n{stderr}"
    );
    assert!(
        stderr.contains("launch: MAVLink vehicle at udpin:127.0.0.1"),
        "{stderr}"
    );

    // The node's record: every pose and command, the hold at the end, the height band.
    let m = flight.mavlink_json();
    assert_eq!(m["outcome"], "time-limit", "{}", m["cause"]);
    let poses = m["poses"].as_array().unwrap();
    let commands = m["commands"].as_array().unwrap();
    assert!(poses.len() >= 150, "{} poses", poses.len());
    assert!(commands.len() >= 50, "{} commands", commands.len());
    assert_eq!(m["poses_sent"].as_u64(), Some(poses.len() as u64));
    assert_eq!(m["commands_received"].as_u64(), Some(commands.len() as u64));
    for p in poses {
        for key in [
            "t",
            "x_m",
            "y_m",
            "yaw_rad",
            "vx_mps",
            "vy_mps",
            "altitude_m",
        ] {
            assert!(f(p, key).is_finite(), "{key} in {p}");
        }
    }
    let moved = poses
        .iter()
        .map(|p| (f(p, "x_m") - f(&poses[0], "x_m")).hypot(f(p, "y_m") - f(&poses[0], "y_m")))
        .fold(0.0, f64::max);
    assert!(moved > 1.0, "the recorded poses moved {moved:.2} m");
    assert!(
        m["final_state"].as_str().unwrap().starts_with("Hold"),
        "{}",
        m["final_state"]
    );
    assert_eq!(m["held_at_end"], true);
    assert_eq!(m["arm_requests"], 0, "an armed vehicle is never armed");
    let band = &m["altitude"];
    assert!(
        f(band, "max_error_m") <= 0.3 && band["samples"].as_u64().unwrap() >= 150,
        "height within 0.3 m of 1.5 m over the mission: {band}"
    );

    // What the autopilot got.
    std::thread::sleep(Duration::from_millis(300));
    let lines = flight.autopilot_record();
    let setpoints = events(&lines, "setpoint");
    assert!(setpoints.len() >= 100, "{} setpoints", setpoints.len());
    for s in &setpoints {
        assert_eq!(s["frame"], 1, "MAV_FRAME_LOCAL_NED: {s}");
        assert_eq!(
            s["type_mask"], 0x05E3,
            "x/y velocity, z position, yaw rate: {s}"
        );
        assert!((f(s, "z") + 1.5).abs() < 1e-6, "the height held: {s}");
        assert_eq!(s["v2"], true, "MAVLink 2: {s}");
    }
    let moving = setpoints
        .iter()
        .filter(|s| f(s, "vx").hypot(f(s, "vy")) > 0.2)
        .count();
    assert!(
        moving >= 50,
        "the planners flew the vehicle: {moving} of {} setpoints over 0.2 m/s",
        setpoints.len()
    );
    assert!(commands_with(&lines, 400).is_empty(), "no arming request");
    let modes = modes(&lines);
    let offboard = modes.iter().position(|m| m.0 == 6);
    let hold = modes.iter().rposition(|m| m.0 == 4 && m.1 == 3);
    assert!(offboard.is_some() && hold > offboard, "{modes:?}");
    assert!(modes.iter().all(|m| m.3 == "command"), "{modes:?}");
    // The autopilot's own height (its truth) while in OFFBOARD, after the first 2 s.
    let t_offboard = events(&lines, "mode")
        .iter()
        .find(|l| l["main"] == 6)
        .map(|l| f(l, "t"))
        .unwrap();
    let heights: Vec<f64> = events(&lines, "state")
        .iter()
        .filter(|s| s["main"] == 6 && f(s, "t") > t_offboard + 2.0)
        .map(|s| -f(s, "down"))
        .collect();
    assert!(heights.len() >= 10, "{heights:?}");
    assert!(
        heights.iter().all(|h| (h - 1.5).abs() <= 0.3),
        "sinking at 0.15 m/s, the vehicle held 1.5 m: {heights:?}"
    );

    // The map manager explored the room from the autopilot's poses.
    let best = stdout
        .lines()
        .filter_map(|l| l.split("room 0").nth(1))
        .filter_map(|r| r.split('%').next()?.trim().parse::<f64>().ok())
        .fold(0.0, f64::max);
    assert!(best >= 10.0, "room 0 explored {best} %:\n{stdout}");

    // --trace: the runner's format, a sample per pose, the link's changes, a summary.
    let trace_lines: Vec<Value> = std::fs::read_to_string(&trace)
        .unwrap_or_else(|e| panic!("{}: {e}", trace.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(trace_lines[0]["type"], "header");
    assert_eq!(trace_lines[0]["model"], "mavlink");
    let samples = trace_lines.iter().filter(|l| l["type"] == "sample").count();
    assert_eq!(samples, poses.len());
    assert!(
        trace_lines
            .iter()
            .any(|l| l["type"] == "event" && l["what"] == "link Prestream -> SwitchingToOffboard")
    );
    let last = trace_lines.last().unwrap();
    assert_eq!(
        (&last["type"], &last["outcome"]),
        (&Value::from("summary"), &Value::from("time-limit"))
    );
    eprintln!(
        "mavlink take-over: {} poses, {} commands, {} setpoints ({moving} moving), height {:.2}-{:.2} m, room 0 {best:.0} %",
        poses.len(),
        commands.len(),
        setpoints.len(),
        f(band, "min_m"),
        f(band, "max_m")
    );
}

#[test]
fn a_drifting_height_estimate_is_corrected_by_the_downward_rangefinder() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(python) = python() else { return };
    let mut flight = Flight::new("range", |t| t);
    // The estimate climbs away from the truth at 0.1 m/s (PX4's in SIH did about that): held
    // on the estimate the vehicle would sink 1.2 m in 12 s. The rangefinder sees the truth.
    flight.start_autopilot(
        &python,
        &[
            "--start",
            "airborne",
            "--estimate-drift",
            "0.1",
            "--rangefinder",
        ],
    );
    let out = flight.launch(&["--time-limit", "12"]).output().unwrap();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.status.code(), Some(2), "{text}");
    let m = flight.mavlink_json();
    assert_eq!(m["height_reference"], "rangefinder", "{text}");
    let band = &m["altitude"];
    assert!(f(band, "max_error_m") <= 0.3, "the height held: {band}");
    let ranged = m["poses"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["range_m"].is_number())
        .count();
    assert!(ranged >= 100, "{ranged} poses with a range");
    std::thread::sleep(Duration::from_millis(300));
    let lines = flight.autopilot_record();
    let t_offboard = events(&lines, "mode")
        .iter()
        .find(|l| l["main"] == 6)
        .map(|l| f(l, "t"))
        .unwrap();
    let states: Vec<(f64, f64)> = events(&lines, "state")
        .iter()
        .filter(|s| s["main"] == 6 && f(s, "t") > t_offboard + 2.0)
        .map(|s| (-f(s, "down"), f(s, "bias")))
        .collect();
    assert!(states.len() >= 10, "{states:?}");
    assert!(
        states.iter().all(|(h, _)| (h - 1.5).abs() <= 0.3),
        "the true height held at 1.5 m: {states:?}"
    );
    let drift = states.last().unwrap().1;
    assert!(drift > 0.8, "the estimate drifted {drift:.2} m");
    eprintln!(
        "mavlink rangefinder: estimate drifted {drift:.2} m, true height {:.2}-{:.2} m",
        states.iter().map(|s| s.0).fold(f64::INFINITY, f64::min),
        states.iter().map(|s| s.0).fold(f64::NEG_INFINITY, f64::max)
    );
}

#[test]
fn a_vehicle_on_the_ground_is_refused_and_never_armed() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(python) = python() else { return };
    // On the ground, disarmed; the graph says takeoff: false.
    let mut flight = Flight::new("ground", |t| t);
    flight.start_autopilot(&python, &["--start", "landed"]);
    let started = Instant::now();
    let out = flight.launch(&["--time-limit", "30"]).output().unwrap();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(started.elapsed() < Duration::from_secs(25), "{text}");
    assert_eq!(out.status.code(), Some(4), "{text}");
    assert!(
        text.contains("the vehicle is on the ground (disarmed)") && text.contains("takeoff: true"),
        "{text}"
    );
    let m = flight.mavlink_json();
    assert_eq!(m["outcome"], "would-not-fly");
    assert_eq!(
        (&m["started"], &m["arm_requests"]),
        (&Value::from(false), &Value::from(0))
    );
    assert!(
        m["cause"].as_str().unwrap().contains("on the ground"),
        "{m}"
    );
    std::thread::sleep(Duration::from_millis(200));
    let lines = flight.autopilot_record();
    assert!(
        events(&lines, "command").is_empty(),
        "no command at all: no ARM"
    );
    assert!(events(&lines, "setpoint").is_empty(), "no setpoint either");
    assert!(
        events(&lines, "state").iter().all(|s| s["armed"] == false),
        "never armed"
    );

    // With takeoff: true, an autopilot that refuses to arm ends the launch the same way.
    let mut flight = Flight::new("refuse", |t| t.replace("takeoff: false", "takeoff: true"));
    flight.start_autopilot(&python, &["--start", "landed", "--refuse-arming"]);
    let out = flight.launch(&["--time-limit", "30"]).output().unwrap();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.status.code(), Some(4), "{text}");
    assert!(
        text.contains("refused arming") && text.contains("denied"),
        "{text}"
    );
    let lines = flight.autopilot_record();
    let arms = commands_with(&lines, 400);
    assert!(
        !arms.is_empty() && arms.iter().all(|c| c["result"] == 2),
        "{arms:?}"
    );
    assert!(commands_with(&lines, 22).is_empty(), "no take-off");
    assert!(commands_with(&lines, 176).is_empty(), "no mode change");
}

#[test]
fn with_takeoff_a_landed_vehicle_is_armed_taken_off_then_switched_to_offboard() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(python) = python() else { return };
    let mut flight = Flight::new("takeoff", |t| t.replace("takeoff: false", "takeoff: true"));
    flight.start_autopilot(&python, &["--start", "landed"]);
    let out = flight.launch(&["--time-limit", "5"]).output().unwrap();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.status.code(), Some(2), "{text}");
    let m = flight.mavlink_json();
    assert_eq!(
        (&m["outcome"], &m["started"]),
        (&Value::from("time-limit"), &Value::from(true))
    );
    assert!(m["arm_requests"].as_u64().unwrap() >= 1);
    std::thread::sleep(Duration::from_millis(200));
    let lines = flight.autopilot_record();
    let t = |e: &Value| f(e, "t");
    let arm = commands_with(&lines, 400);
    let takeoff = commands_with(&lines, 22);
    let offboard: Vec<&Value> = commands_with(&lines, 176)
        .into_iter()
        .filter(|c| c["params"][1].as_f64() == Some(6.0))
        .collect();
    assert!(
        arm.len() == 1 && arm[0]["result"] == 0 && arm[0]["params"][0].as_f64() == Some(1.0),
        "{arm:?}"
    );
    assert!(
        takeoff.len() == 1 && takeoff[0]["result"] == 0,
        "{takeoff:?}"
    );
    // To the hold altitude above sea level: the stand-in's origin is at 488 m.
    assert!(
        (takeoff[0]["params"][6].as_f64().unwrap() - 489.5).abs() < 0.01,
        "{}",
        takeoff[0]
    );
    assert!(
        !offboard.is_empty() && offboard[0]["result"] == 0,
        "{offboard:?}"
    );
    let done = events(&lines, "mode")
        .into_iter()
        .find(|l| l["cause"] == "takeoff_done")
        .expect("the take-off ended");
    assert!(
        t(arm[0]) < t(takeoff[0]) && t(takeoff[0]) < t(done) && t(done) < t(offboard[0]),
        "arm, take off, then OFFBOARD"
    );
    let setpoints = events(&lines, "setpoint");
    assert!(
        setpoints.iter().all(|s| t(s) > t(done) - 0.5),
        "no setpoint before the take-off is done"
    );
    // In OFFBOARD the vehicle stays at the hold altitude.
    let heights: Vec<f64> = events(&lines, "state")
        .iter()
        .filter(|s| s["main"] == 6)
        .map(|s| -f(s, "down"))
        .collect();
    assert!(
        !heights.is_empty() && heights.iter().all(|h| (h - 1.5).abs() <= 0.3),
        "{heights:?}"
    );
}

#[test]
fn a_lost_autopilot_ends_the_launch_with_its_own_exit_and_a_record() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(python) = python() else { return };
    let mut flight = Flight::new("lost", |t| t);
    flight.start_autopilot(&python, &["--start", "airborne"]);
    let mut launch = Running::spawn(flight.launch(&["--time-limit", "60"]));
    launch.wait_for("the mission starts", Duration::from_secs(40));
    std::thread::sleep(Duration::from_secs(2));
    // The autopilot dies (SIGKILL): no goodbye.
    drop(flight.autopilot.take());
    let killed = Instant::now();
    let status = launch.ended_within(killed, Duration::from_secs(15), "the autopilot died");
    let took = killed.elapsed();
    std::thread::sleep(Duration::from_millis(200));
    let text = launch.text();
    assert_eq!(status.code(), Some(3), "{text}");
    assert!(
        text.contains("ERROR MAVLink backend: the autopilot at udpin:127.0.0.1")
            && text.contains("is lost: no heartbeat for 3.0 s"),
        "{text}"
    );
    assert!(
        text.contains("launch: MAVLink vehicle at udpin:127.0.0.1"),
        "{text}"
    );
    let m = flight.mavlink_json();
    assert_eq!(m["outcome"], "autopilot-lost");
    assert_eq!(m["exit_code"], 3);
    assert!(m["cause"].as_str().unwrap().contains("no heartbeat"), "{m}");
    assert!(
        m["poses"].as_array().unwrap().len() >= 20,
        "the poses before the loss"
    );
    assert!(!m["commands"].as_array().unwrap().is_empty());
    eprintln!("mavlink lost autopilot: the launch ended {took:?} after the autopilot died");
}

#[test]
fn a_killed_launcher_leaves_no_node_running_and_the_vehicle_holds() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(python) = python() else { return };
    let mut flight = Flight::new("orphan", |t| t);
    // As PX4 without RC: offboard loss lands (so a hold must come from us).
    flight.start_autopilot(
        &python,
        &["--start", "airborne", "--offboard-loss-action", "land"],
    );
    let mut launch = Running::spawn(flight.launch(&["--time-limit", "60"]));
    launch.wait_for("the mission starts", Duration::from_secs(40));
    std::thread::sleep(Duration::from_secs(2));
    let nodes = children_of(launch.child.id());
    assert_eq!(nodes.len(), 6, "six nodes: {nodes:?}");
    let (took, left) = launch.kill_launcher(&nodes);
    assert!(
        left.is_empty(),
        "nodes still running {took:?} after the launcher: {left:?}"
    );
    assert!(
        took < Duration::from_secs(1),
        "the nodes took {took:?} to stop"
    );
    // The vehicle was told to hold before the node went; its own offboard loss never fired.
    std::thread::sleep(Duration::from_millis(300));
    let lines = flight.autopilot_record();
    let modes = modes(&lines);
    assert!(
        modes
            .last()
            .is_some_and(|m| m.0 == 4 && m.1 == 3 && m.3 == "command"),
        "{modes:?}"
    );
    assert!(modes.iter().all(|m| m.3 != "offboard_lost"), "{modes:?}");
    let m = flight.mavlink_json();
    assert_eq!(
        (&m["outcome"], &m["held_at_end"]),
        (&Value::from("interrupted"), &Value::from(true))
    );
    assert!(!m["poses"].as_array().unwrap().is_empty());
    eprintln!("mavlink orphans: every node gone {took:?} after the launcher's SIGKILL");
}
