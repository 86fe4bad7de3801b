//! The demo graph flown through the MAVLink backend against PX4 itself: PX4 SITL (v1.16.1 was
//! flown, see docs/mavlink.md) with its headless SIH quadrotor (airframe 10040
//! `sihsim_quadx`), no Gazebo. They run only where `SCOUTFLOW_PX4_BIN` names a PX4 SITL binary
//! (`build/px4_sitl_default/bin/px4` of a PX4 checkout built with `make px4_sitl`; its `etc`
//! folder is taken from beside `bin`, or from `SCOUTFLOW_PX4_ETC`), and say plainly that they
//! did not run otherwise. Nothing of PX4 is in this repository: build it from PX4's source.
//!
//! Each test boots a fresh PX4 (its own working folder, so no parameter survives from another
//! test) as instance 3 (`SCOUTFLOW_PX4_INSTANCE`): its offboard link sends to UDP 14543, where
//! the graph listens. `crates/mavlink/autopilot/px4_pilot.py` (pymavlink) plays the person at
//! the ground station: it takes off where a test needs a vehicle in the air, and records what
//! PX4 says on its GCS link (modes, arming, landed state, its estimate) and the simulator's
//! truth (HIL_STATE_QUATERNION on SIH's display link), so that every check is on PX4's word or
//! on the truth, not on what Scoutflow believes. Parameters: `COM_RCL_EXCEPT = 4` (offboard
//! without RC), `NAV_DLL_ACT = 0`, as issue 19's flights.
//!
//! - an airborne vehicle in Hold is taken over, flies the whole search at its height, and is
//!   handed back to Hold;
//! - on the ground without `takeoff: true`: refused, never armed;
//! - on the ground with `takeoff: true`: armed, PX4's take-off, OFFBOARD, flown at its height;
//! - PX4 killed in flight: the launch ends with exit 3; PX4 booted again is never armed;
//! - the launcher killed with SIGKILL: every node gone within a second, PX4 in Hold, airborne.
//!
//! Run them one at a time with their figures: `SCOUTFLOW_PX4_BIN=... cargo test --test
//! px4_sitl -- --nocapture --test-threads 1`.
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
use common::{Killed, Running, children_of, free_port};

/// One PX4 at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// The height the graph flies (its `hold_altitude_m`), and the pilot's take-off height.
const HOLD_M: f64 = 1.5;
/// Issue 19's goal for the height: within 0.3 m of the target over a whole mission.
const GOAL_M: f64 = 0.3;
/// Truly in the air (PX4's landing ends at 0 m).
const AIRBORNE_M: f64 = 0.3;
const PILOT_TAKEOFF_M: f64 = 1.7;
/// PX4's custom main modes and AUTO sub modes.
const POSCTL: i64 = 3;
const AUTO: i64 = 4;
const OFFBOARD: i64 = 6;
const TAKEOFF: i64 = 2;
const LOITER: i64 = 3;
const MAV_LANDED_STATE_ON_GROUND: i64 = 1;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn autopilot_dir() -> PathBuf {
    root().join("crates/mavlink/autopilot")
}

fn instance() -> u16 {
    std::env::var("SCOUTFLOW_PX4_INSTANCE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
}

/// The PX4 binary, its `etc` folder and Python with pymavlink; `None` (said plainly) where
/// `SCOUTFLOW_PX4_BIN` is not set.
fn setup(test: &str) -> Option<(PathBuf, PathBuf, PathBuf)> {
    let Some(bin) = std::env::var_os("SCOUTFLOW_PX4_BIN").map(PathBuf::from) else {
        eprintln!(
            "not run: {test}: SCOUTFLOW_PX4_BIN is not set (a PX4 SITL binary, \
             build/px4_sitl_default/bin/px4 of `make px4_sitl`; see docs/mavlink.md)"
        );
        return None;
    };
    assert!(
        bin.is_file(),
        "SCOUTFLOW_PX4_BIN={} is not a file",
        bin.display()
    );
    let etc = std::env::var_os("SCOUTFLOW_PX4_ETC")
        .map(PathBuf::from)
        .unwrap_or_else(|| bin.parent().unwrap().parent().unwrap().join("etc"));
    assert!(
        etc.join("init.d-posix/rcS").is_file(),
        "{} has no init.d-posix/rcS: set SCOUTFLOW_PX4_ETC to PX4's build/px4_sitl_default/etc",
        etc.display()
    );
    let python = python_with_pymavlink(&autopilot_dir())
        .unwrap_or_else(|e| panic!("the PX4 tests need pymavlink: {e}"));
    Some((bin, etc, python))
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

fn read_lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// A PX4 SITL instance with the SIH quadrotor, and the pilot beside it.
struct Px4 {
    dir: PathBuf,
    bin: PathBuf,
    etc: PathBuf,
    python: PathBuf,
    px4: Option<Killed>,
    pilot: Option<Killed>,
    boots: usize,
    /// When the pilot said ready, on this clock and on the pilot's (its record's `t`).
    ready_at: Option<(Instant, f64)>,
}

impl Px4 {
    fn boot(test: &str, name: &str) -> Option<Self> {
        let (bin, etc, python) = setup(test)?;
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("px4-{name}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut px4 = Self {
            dir,
            bin,
            etc,
            python,
            px4: None,
            pilot: None,
            boots: 0,
            ready_at: None,
        };
        px4.start_px4();
        Some(px4)
    }

    /// Starts PX4 (again) in a fresh working folder.
    fn start_px4(&mut self) {
        self.boots += 1;
        let work = self.dir.join(format!("px4-{}", self.boots));
        std::fs::create_dir_all(&work).unwrap();
        let log = std::fs::File::create(work.join("px4.log")).unwrap();
        let child = Command::new(&self.bin)
            .current_dir(&work)
            .args(["-i", &instance().to_string(), "-d"])
            .arg(&self.etc)
            .arg("-w")
            .arg(&work)
            .env("PX4_SYS_AUTOSTART", "10040")
            .env("PX4_SIMULATOR", "sihsim")
            .env("PX4_SIM_MODEL", "sihsim_quadx")
            .env("PX4_PARAM_COM_RCL_EXCEPT", "4")
            .env("PX4_PARAM_NAV_DLL_ACT", "0")
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap();
        self.px4 = Some(Killed(child));
    }

    fn px4_log(&self) -> PathBuf {
        self.dir.join(format!("px4-{}/px4.log", self.boots))
    }

    fn record(&self) -> PathBuf {
        self.dir.join("pilot.jsonl")
    }

    /// Starts the pilot; with `takeoff` it takes off to that height and holds. Waits until
    /// it says the vehicle is ready (pre-arm checks passed, and holding in the air).
    fn pilot(&mut self, takeoff: Option<f64>) -> Value {
        let ready = self.dir.join("ready.json");
        let _ = std::fs::remove_file(&ready);
        let mut c = Command::new(&self.python);
        c.arg(autopilot_dir().join("px4_pilot.py"))
            .args(["--instance", &instance().to_string(), "--record"])
            .arg(self.record())
            .arg("--ready-file")
            .arg(&ready)
            .args(["--duration", "900"]);
        if let Some(h) = takeoff {
            c.args(["--takeoff", &h.to_string()]);
        }
        let child = c
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        self.pilot = Some(Killed(child));
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(150) {
            if let Ok(text) = std::fs::read_to_string(&ready) {
                let v: Value = serde_json::from_str(&text).unwrap();
                self.ready_at = Some((Instant::now(), f(&v, "t")));
                eprintln!(
                    "px4: ready {:.1} s after the pilot started: {v}",
                    start.elapsed().as_secs_f64()
                );
                return v;
            }
            if let Some(status) = self.pilot.as_mut().unwrap().0.try_wait().unwrap() {
                panic!(
                    "the pilot ended ({status}) before the vehicle was ready:\n{}\n--- px4.log\n{}",
                    tail(&self.record(), 30),
                    tail(&self.px4_log(), 40)
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!(
            "not ready in 150 s:\n{}\n--- px4.log\n{}",
            tail(&self.record(), 30),
            tail(&self.px4_log(), 40)
        );
    }

    /// An instant as a time of the pilot's record.
    fn pilot_t(&self, at: Instant) -> f64 {
        let (ready, t) = self.ready_at.expect("the pilot was ready");
        t + at.duration_since(ready).as_secs_f64()
    }

    fn lines(&self) -> Vec<Value> {
        read_lines(&self.record())
    }

    /// SIGKILL: PX4 crashes.
    fn kill_px4(&mut self) {
        drop(self.px4.take());
    }
}

/// What the pilot saw: modes in order, and the truth and estimate samples.
struct Seen {
    lines: Vec<Value>,
}

impl Seen {
    fn events(&self, kind: &str) -> Vec<&Value> {
        self.lines.iter().filter(|l| l["event"] == kind).collect()
    }

    /// (t, main, sub, armed) of every mode change.
    fn modes(&self) -> Vec<(f64, i64, i64, bool)> {
        self.events("mode")
            .iter()
            .map(|l| {
                (
                    f(l, "t"),
                    l["main"].as_i64().unwrap(),
                    l["sub"].as_i64().unwrap(),
                    l["armed"].as_bool().unwrap(),
                )
            })
            .collect()
    }

    /// The mode at time `t`.
    fn mode_at(&self, t: f64) -> Option<(i64, i64, bool)> {
        self.modes()
            .into_iter()
            .rfind(|m| m.0 <= t)
            .map(|m| (m.1, m.2, m.3))
    }

    /// The true heights, (t, h), in OFFBOARD from `settle_s` after it was entered.
    fn offboard_truth(&self, settle_s: f64) -> Vec<(f64, f64)> {
        let Some(t_off) = self.modes().iter().find(|m| m.1 == OFFBOARD).map(|m| m.0) else {
            return Vec::new();
        };
        self.events("truth")
            .iter()
            .map(|s| (f(s, "t"), f(s, "h_m")))
            .filter(|&(t, _)| {
                t > t_off + settle_s && self.mode_at(t).is_some_and(|m| m.0 == OFFBOARD)
            })
            .collect()
    }

    fn texts(&self) -> Vec<String> {
        self.events("text")
            .iter()
            .map(|l| l["text"].as_str().unwrap_or("").to_string())
            .collect()
    }
}

fn band(samples: &[(f64, f64)]) -> (f64, f64, f64) {
    let lo = samples.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
    let hi = samples
        .iter()
        .map(|s| s.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let err = samples
        .iter()
        .map(|s| (s.1 - HOLD_M).abs())
        .fold(0.0, f64::max);
    (lo, hi, err)
}

/// The shipped MAVLink graph on PX4's instance port, `edit`ed, and a launch of it.
struct Graph {
    mission: String,
    graph: PathBuf,
    run_dir: PathBuf,
}

impl Graph {
    fn new(px4: &Px4, edit: impl Fn(String) -> String) -> Self {
        let mission = format!("px4{}{}", px4.boots, std::process::id());
        let text = std::fs::read_to_string(root().join("tests/graphs/mavlink.yaml"))
            .unwrap()
            .replace(
                "udpin:0.0.0.0:14540",
                &format!("udpin:127.0.0.1:{}", 14540 + instance()),
            )
            .replace(
                "../../maps/case1-empty.yaml",
                &root().join("maps/case1-empty.yaml").display().to_string(),
            );
        let graph = px4.dir.join("mavlink.yaml");
        std::fs::write(&graph, edit(text)).unwrap();
        Self {
            mission,
            graph,
            run_dir: px4.dir.join("run"),
        }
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

    fn mavlink_json(&self) -> Value {
        let path = self.run_dir.join("mavlink.json");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        serde_json::from_str(&text).unwrap()
    }
}

/// Runs a launch to its end (at most `limit`); its exit code, output and wall time.
fn run(cmd: Command, limit: Duration) -> (Option<i32>, String, Duration) {
    let start = Instant::now();
    let mut launch = Running::spawn(cmd);
    let status = launch.ended_within(start, limit, "a whole mission");
    std::thread::sleep(Duration::from_millis(200));
    (status.code(), launch.text(), start.elapsed())
}

fn best_coverage(text: &str) -> f64 {
    text.lines()
        .filter_map(|l| l.split("room 0").nth(1))
        .filter_map(|r| r.split('%').next()?.trim().parse::<f64>().ok())
        .fold(0.0, f64::max)
}

/// The heights of one take-over flight: the true band in OFFBOARD and the band of the height
/// held (mavlink.json's), each (lowest, highest, largest error from the target).
struct Heights {
    truth: (f64, f64, f64),
    estimate: (f64, f64, f64),
    /// The true heights 1-5 s after the end (PX4 in Hold).
    after: Vec<f64>,
}

/// An airborne vehicle in Hold (the pilot's take-off) is taken over, searches case 1's empty
/// room to its end, and is handed back to Hold, still in the air.
fn take_over(test: &str, name: &str, edit: impl Fn(String) -> String) -> Option<Heights> {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut px4 = Px4::boot(test, name)?;
    let ready = px4.pilot(Some(PILOT_TAKEOFF_M));
    let graph = Graph::new(&px4, edit);
    let (code, text, took) = run(
        graph.launch(&["--time-limit", "400"]),
        Duration::from_secs(480),
    );
    // The vehicle after the end: in Hold, and still in the air 5 s later.
    std::thread::sleep(Duration::from_secs(5));
    let seen = Seen { lines: px4.lines() };
    let m = graph.mavlink_json();
    let coverage = best_coverage(&text);
    assert!(
        code == Some(0) || code == Some(2),
        "completed or the time limit: {code:?}\n{text}"
    );
    assert!(
        text.contains("in OFFBOARD and armed at"),
        "the mission started:\n{text}"
    );
    assert_eq!(
        m["arm_requests"], 0,
        "an armed vehicle is never armed again"
    );
    assert_eq!(m["held_at_end"], true, "{}", m["final_state"]);
    let modes = seen.modes();
    let t_off = modes
        .iter()
        .find(|m| m.1 == OFFBOARD)
        .map(|m| m.0)
        .unwrap_or_else(|| panic!("PX4 never reported OFFBOARD: {modes:?}"));
    let last = *modes.last().unwrap();
    assert!(
        (last.1, last.2, last.3) == (AUTO, LOITER, true),
        "PX4 in Hold, armed, at the end: {modes:?}"
    );
    assert!(
        !seen
            .events("landed")
            .iter()
            .any(|l| f(l, "t") > t_off && l["state"] == MAV_LANDED_STATE_ON_GROUND),
        "never on the ground after the take-over"
    );
    let truth = seen.offboard_truth(3.0);
    assert!(
        truth.len() >= 50,
        "{} true heights in OFFBOARD",
        truth.len()
    );
    let (lo, hi, err) = band(&truth);
    let after: Vec<f64> = seen
        .events("truth")
        .iter()
        .filter(|s| f(s, "t") > last.0 + 1.0)
        .map(|s| f(s, "h_m"))
        .collect();
    let est = &m["altitude"];
    let estimate = (f(est, "min_m"), f(est, "max_m"), f(est, "max_error_m"));
    eprintln!(
        "px4 take-over ({test}, height held on the {}): exit {code:?} ({}) after {:.1} s of mission, {took:.1?} wall, room 0 \
         {coverage:.1} %, taken over at {:.2} m (true; PX4's estimate {:.2} m); true height in \
         OFFBOARD {lo:.2}-{hi:.2} m (largest error {err:.2} m, {} samples); the height held \
         {:.2}-{:.2} m (largest error {:.2} m); Hold at the end, true height 1-5 s after it \
         {:.2}-{:.2} m",
        m["height_reference"].as_str().unwrap_or("?"),
        m["outcome"],
        f(&m, "time_s"),
        f(&ready, "h_m"),
        f(&ready, "est_h_m"),
        truth.len(),
        estimate.0,
        estimate.1,
        estimate.2,
        after.iter().copied().fold(f64::INFINITY, f64::min),
        after.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    // Completed: the map manager judged room 0 searched (the demo's 50 % threshold), on the
    // poses PX4 reported; the ground station's last progress line may come before that.
    assert!(
        code == Some(0) || coverage >= 50.0,
        "room 0 searched {coverage} %:\n{text}"
    );
    Some(Heights {
        truth: (lo, hi, err),
        estimate,
        after,
    })
}

#[test]
fn px4_an_airborne_vehicle_in_hold_is_taken_over_searches_at_its_height_and_is_handed_back() {
    // The graph's default, `height_reference: auto`: SIH's downward rangefinder places the
    // floor, so the true height is held whatever PX4's estimate does.
    let Some(h) = take_over("take-over", "takeover", |t| t) else {
        return;
    };
    assert!(
        !h.after.is_empty() && h.after.iter().all(|&a| a > AIRBORNE_M),
        "in the air after the end: {:?}",
        h.after
    );
    assert!(
        h.truth.2 <= GOAL_M && h.estimate.2 <= GOAL_M,
        "the true height within {GOAL_M} m of {HOLD_M} m over the mission: {:.2}-{:.2} m \
         (held {:.2}-{:.2} m)",
        h.truth.0,
        h.truth.1,
        h.estimate.0,
        h.estimate.1
    );
}

#[test]
fn px4_held_on_its_own_estimate_the_mission_still_flies_and_ends_in_hold() {
    // `height_reference: estimate`: PX4's estimate (GNSS and barometer, PX4's defaults) is
    // held, and in SIH it wanders from the truth by most of a metre, with the vehicle (issue
    // 19's flights sank to the floor). The protocol is checked by take_over; the heights are
    // PX4's estimator's, reported for docs/mavlink.md, not held to a bound.
    let Some(h) = take_over("take-over, on PX4's estimate", "takeover-estimate", |t| {
        t.replace("height_reference: auto", "height_reference: estimate")
    }) else {
        return;
    };
    assert!(h.truth.0.is_finite() && h.estimate.0.is_finite());
}

#[test]
fn px4_on_the_ground_without_takeoff_is_refused_and_never_armed() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(mut px4) = Px4::boot("on the ground", "ground") else {
        return;
    };
    px4.pilot(None);
    let graph = Graph::new(&px4, |t| t);
    let (code, text, took) = run(
        graph.launch(&["--time-limit", "60"]),
        Duration::from_secs(40),
    );
    std::thread::sleep(Duration::from_secs(2));
    let seen = Seen { lines: px4.lines() };
    let m = graph.mavlink_json();
    eprintln!(
        "px4 on the ground, takeoff: false: exit {code:?} in {took:.1?}: {}",
        m["cause"]
    );
    assert_eq!(code, Some(4), "{text}");
    assert!(
        text.contains("the vehicle is on the ground"),
        "the cause is said:\n{text}"
    );
    assert_eq!(m["outcome"], "would-not-fly");
    assert_eq!(m["arm_requests"], 0);
    assert!(
        seen.modes().iter().all(|m| !m.3),
        "PX4 never armed: {:?}",
        seen.modes()
    );
}

#[test]
fn px4_on_the_ground_with_takeoff_is_armed_takes_off_and_flies_at_its_height() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(mut px4) = Px4::boot("take-off", "takeoff") else {
        return;
    };
    px4.pilot(None);
    let graph = Graph::new(&px4, |t| t.replace("takeoff: false", "takeoff: true"));
    let (code, text, took) = run(
        graph.launch(&["--time-limit", "40"]),
        Duration::from_secs(120),
    );
    std::thread::sleep(Duration::from_secs(3));
    let seen = Seen { lines: px4.lines() };
    let m = graph.mavlink_json();
    let modes = seen.modes();
    assert_eq!(code, Some(2), "the time limit:\n{text}");
    assert_eq!(m["started"], true);
    let armed = modes.iter().find(|m| m.3).map(|m| m.0);
    let takeoff = modes
        .iter()
        .find(|m| (m.1, m.2) == (AUTO, TAKEOFF))
        .map(|m| m.0);
    let offboard = modes.iter().find(|m| m.1 == OFFBOARD).map(|m| m.0);
    assert!(
        armed.is_some() && takeoff.is_some() && offboard.is_some(),
        "armed, AUTO.TAKEOFF, OFFBOARD: {modes:?}"
    );
    assert!(
        takeoff < offboard,
        "PX4's take-off before OFFBOARD: {modes:?}"
    );
    let last = *modes.last().unwrap();
    assert_eq!((last.1, last.2, last.3), (AUTO, LOITER, true), "{modes:?}");
    let truth = seen.offboard_truth(3.0);
    let (lo, hi, err) = band(&truth);
    let climb = offboard.unwrap() - armed.unwrap();
    eprintln!(
        "px4 take-off: exit {code:?} in {took:.1?}, armed to OFFBOARD {climb:.1} s, true height \
         in OFFBOARD {lo:.2}-{hi:.2} m (largest error {err:.2} m, {} samples), room 0 {:.1} %",
        truth.len(),
        best_coverage(&text)
    );
    assert!(truth.len() >= 50, "{} true heights", truth.len());
    assert!(err <= GOAL_M, "{lo:.2}-{hi:.2} m");
}

#[test]
fn px4_killed_in_flight_ends_the_launch_and_px4_booted_again_is_never_armed() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(mut px4) = Px4::boot("PX4 killed", "killed") else {
        return;
    };
    px4.pilot(Some(PILOT_TAKEOFF_M));
    let graph = Graph::new(&px4, |t| t);
    let mut launch = Running::spawn(graph.launch(&["--time-limit", "120"]));
    launch.wait_for("the mission starts", Duration::from_secs(40));
    std::thread::sleep(Duration::from_secs(5));
    px4.kill_px4();
    let killed = Instant::now();
    // PX4 boots again at once, on the ground: a new autopilot, never to be armed by us.
    px4.start_px4();
    let status = launch.ended_within(killed, Duration::from_secs(20), "PX4 died");
    let took = killed.elapsed();
    // Give the new PX4 time to be ready to arm, had anything asked it to.
    std::thread::sleep(Duration::from_secs(15));
    let text = launch.text();
    let seen = Seen { lines: px4.lines() };
    let m = graph.mavlink_json();
    eprintln!(
        "px4 killed in flight: exit {:?} {took:.2?} after the kill: {}",
        status.code(),
        m["cause"]
    );
    assert_eq!(status.code(), Some(3), "{text}");
    assert_eq!(m["outcome"], "autopilot-lost");
    assert!(
        text.contains("ERROR MAVLink backend") && text.contains("launch: MAVLink vehicle at"),
        "{text}"
    );
    let t_kill = px4.pilot_t(killed);
    let rebooted_armed = seen.modes().iter().any(|m| m.0 > t_kill + 0.5 && m.3);
    assert!(
        !rebooted_armed,
        "the rebooted PX4 was armed: {:?}",
        seen.modes()
    );
    assert!(
        !px4.dir.join("px4-2/px4.log").exists()
            || !std::fs::read_to_string(px4.dir.join("px4-2/px4.log"))
                .unwrap()
                .contains("Arming denied"),
        "nothing asked the rebooted PX4 to arm"
    );
}

#[test]
fn px4_the_launcher_killed_leaves_no_node_and_px4_holds_in_the_air() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let Some(mut px4) = Px4::boot("launcher killed", "orphan") else {
        return;
    };
    px4.pilot(Some(PILOT_TAKEOFF_M));
    let graph = Graph::new(&px4, |t| t);
    let mut launch = Running::spawn(graph.launch(&["--time-limit", "120"]));
    launch.wait_for("the mission starts", Duration::from_secs(40));
    std::thread::sleep(Duration::from_secs(5));
    let nodes = children_of(launch.child.id());
    assert_eq!(nodes.len(), 6, "six nodes: {nodes:?}");
    let killed = Instant::now();
    let (took, left) = launch.kill_launcher(&nodes);
    // PX4's own offboard loss would fire 1 s after the stream stops (and land, without RC).
    std::thread::sleep(Duration::from_secs(10));
    let seen = Seen { lines: px4.lines() };
    let modes = seen.modes();
    let last = *modes.last().unwrap();
    let t_kill = px4.pilot_t(killed);
    let after: Vec<f64> = seen
        .events("truth")
        .iter()
        .filter(|s| f(s, "t") > t_kill + 2.0)
        .map(|s| f(s, "h_m"))
        .collect();
    eprintln!(
        "px4 launcher SIGKILL: every node gone {took:.3?} after it; PX4 then {:?}, true height \
         2-10 s after {:.2}-{:.2} m; modes {modes:?}",
        (last.1, last.2, last.3),
        after.iter().copied().fold(f64::INFINITY, f64::min),
        after.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    assert!(left.is_empty(), "nodes left {took:?} after: {left:?}");
    assert!(took < Duration::from_secs(1), "{took:?}");
    assert_eq!(
        (last.1, last.2, last.3),
        (AUTO, LOITER, true),
        "Hold, armed: {modes:?}"
    );
    assert!(
        !modes.iter().any(|m| m.1 == POSCTL && m.0 > t_kill),
        "PX4's offboard-loss failsafe (Position, landing) never fired: {modes:?}"
    );
    assert!(
        after.len() >= 20 && after.iter().all(|&h| h > AIRBORNE_M),
        "still in the air: {after:?}"
    );
    assert!(
        !seen
            .events("landed")
            .iter()
            .any(|l| f(l, "t") > t_kill && l["state"] == MAV_LANDED_STATE_ON_GROUND),
        "PX4 did not land"
    );
    let texts = seen.texts();
    assert!(
        !texts.iter().any(|t| t.contains("Failsafe")),
        "no failsafe: {texts:?}"
    );
}
