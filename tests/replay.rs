//! `scoutflow replay` and `render --mcap`: recordings replayed node by node, the real binary.
//!
//! The committed recordings (tests/recordings/README.md says how they were made) are the
//! regression test: every operator, fed its recorded inputs, must give its recorded outputs bit
//! for bit on this machine, whatever machine recorded them; a learned policy among them (on the
//! policy runtime's exact path, the same bits on every CPU), so that inference is held to it too.
// Helpers outside `#[test]` functions are test code too; clippy.toml only covers `#[test]` bodies.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scoutflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the scoutflow binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("replay");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn report(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {text}\nstderr: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn node<'a>(r: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == name)
        .unwrap_or_else(|| panic!("no node {name} in {r}"))
}

fn assert_identical(r: &serde_json::Value) {
    assert_eq!(r["identical"], true, "{r:#}");
    let nodes = r["nodes"].as_array().unwrap();
    assert_eq!(nodes.len(), 5, "{r}");
    for n in nodes {
        assert!(n["inputs"].as_u64().unwrap() > 0, "{n}");
        assert!(n["equal"].as_u64().unwrap() > 0, "{n}");
        assert_eq!(n["first_difference"], serde_json::Value::Null, "{n}");
    }
}

#[test]
fn the_committed_recordings_replay_bit_for_bit() {
    for file in [
        "tests/recordings/case1-noisy-scripted.mcap",
        "tests/recordings/case1-noisy-learned.mcap",
    ] {
        let out = scoutflow(&["replay", file, "--json"]);
        assert!(
            out.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r = report(&out);
        assert!(r["ticks"].as_u64().unwrap() >= 200, "{file}: {r}");
        assert_identical(&r);
    }
}

#[test]
fn a_recording_replays_identically_and_a_replaced_local_planner_departs_where_it_differs() {
    let rec = tmp("four-rooms.mcap");
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case3-four-rooms.yaml",
        "--noisy",
        "--seed",
        "3",
        "--time-limit",
        "60",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(
        matches!(out.status.code(), Some(0 | 2)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = rec.to_str().unwrap();
    let same = scoutflow(&["replay", rec, "--json"]);
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stderr)
    );
    let r = report(&same);
    assert!((1199..=1201).contains(&r["ticks"].as_u64().unwrap()), "{r}");
    assert_identical(&r);

    let other = scoutflow(&[
        "replay",
        rec,
        "--replace",
        "local-planner",
        "--search-policy",
        "policies/search-iris-dart.onnx",
        "--json",
    ]);
    assert!(
        other.status.success(),
        "a replaced node may depart: {}",
        String::from_utf8_lossy(&other.stderr)
    );
    let r = report(&other);
    let lp = node(&r, "local-planner");
    assert_eq!(lp["replaced"], true, "{lp}");
    let d = &lp["first_difference"];
    assert_eq!(d["edge"], "/uav0/setpoint", "{lp}");
    assert!(
        ["vx", "vy", "yaw_rate"].contains(&d["field"].as_str().unwrap()),
        "{d}"
    );
    assert_ne!(d["recorded"], d["replayed"], "{d}");
    // Fed the recorded observations, not its own flight, it is compared at every step.
    let (differing, equal) = (
        lp["differing"].as_u64().unwrap(),
        lp["equal"].as_u64().unwrap(),
    );
    assert!(differing > 100, "{lp}");
    assert_eq!(differing + equal, lp["inputs"].as_u64().unwrap(), "{lp}");
    assert_eq!(
        d["tick"].as_u64().unwrap() % 2,
        0,
        "the planner steps every second tick: {d}"
    );
    for name in [
        "simulator",
        "map-manager",
        "global-planner",
        "low-level-control",
    ] {
        assert_eq!(node(&r, name)["identical"], true, "{name}: {r:#}");
    }
    let text = scoutflow(&[
        "replay",
        rec,
        "--replace",
        "local-planner",
        "--search-policy",
        "policies/search-iris-dart.onnx",
    ]);
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(
        stdout.contains("local-planner (search-iris-dart)")
            && stdout.contains("/uav0/setpoint field"),
        "{stdout}"
    );
}

#[test]
fn render_draws_a_recording_at_a_time_as_the_trace_of_the_same_run_draws_it() {
    let rec = tmp("case1.mcap");
    let trace = tmp("case1.jsonl");
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--noisy",
        "--seed",
        "1",
        "--time-limit",
        "40",
        "--record",
        rec.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(
        matches!(out.status.code(), Some(0 | 2)),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (from_mcap, from_trace) = (tmp("mcap-20s.png"), tmp("trace-20s.png"));
    let a = scoutflow(&[
        "render",
        "--mcap",
        rec.to_str().unwrap(),
        "--at",
        "20",
        "--out",
        from_mcap.to_str().unwrap(),
    ]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let b = scoutflow(&[
        "render",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--trace",
        trace.to_str().unwrap(),
        "--at",
        "20",
        "--out",
        from_trace.to_str().unwrap(),
    ]);
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let (pa, pb) = (
        std::fs::read(&from_mcap).unwrap(),
        std::fs::read(&from_trace).unwrap(),
    );
    assert_eq!(&pa[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        pa == pb,
        "the recording and the trace of one run draw the same picture at 20 s"
    );
    let end = tmp("mcap-end.png");
    let c = scoutflow(&[
        "render",
        "--mcap",
        rec.to_str().unwrap(),
        "--out",
        end.to_str().unwrap(),
    ]);
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    assert!(std::fs::read(&end).unwrap() != pa, "the end is not 20 s");
}

#[test]
fn bad_recordings_and_flags_get_clear_errors() {
    let junk = tmp("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let out = scoutflow(&["replay", junk.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("is not a readable MCAP recording"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let out = scoutflow(&[
        "replay",
        "tests/recordings/case1-noisy-scripted.mcap",
        "--guard",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("add --replace local-planner"), "{err}");
    let out = scoutflow(&[
        "replay",
        "tests/recordings/case1-noisy-scripted.mcap",
        "--replace",
        "camera",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("\"camera\" is not a node; the nodes are simulator"),
        "{err}"
    );
    // Replayed away from the checkout it was made in, a recording that flew a policy says which
    // file it needs (the map travels with it; a policy does not).
    let elsewhere = tmp("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let learned =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/recordings/case1-noisy-learned.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .arg("replay")
        .arg(&learned)
        .current_dir(&elsewhere)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the recording flew policy policies/search-iris-cover-obstacle.onnx"),
        "{err}"
    );
    // The scripted one needs nothing but itself.
    let scripted =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/recordings/case1-noisy-scripted.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .arg("replay")
        .arg(&scripted)
        .current_dir(&elsewhere)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A truncated recording (its summary cut off) is refused, not half read.
    let whole = std::fs::read("tests/recordings/case1-noisy-scripted.mcap").unwrap();
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    let out = scoutflow(&["replay", cut.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
