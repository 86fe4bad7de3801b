//! End-to-end tests of the `scoutflow` command line: the real binary on the shipped maps.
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
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

#[test]
fn four_room_mission_searches_every_room_without_collision() {
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case3-four-rooms.yaml",
        "--planner",
        "scripted",
        "--model",
        "iris",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = json(&out);
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["completed"], true);
    let rooms = s["rooms"].as_array().unwrap();
    assert_eq!(rooms.len(), 4);
    for r in rooms {
        let pct = r["area_pct"].as_f64().unwrap();
        assert!(pct >= 50.0, "room {} only {pct}% searched", r["id"]);
    }
    let sim = s["sim_time_s"].as_f64().unwrap();
    let bound = s["bound_s"].as_f64().unwrap();
    assert!(
        sim > bound,
        "no run beats the kinematic bound: {sim} vs {bound}"
    );
    assert!(s["wall_time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn same_seed_same_trace_byte_for_byte() {
    let (a, b) = (tmp("det-a.jsonl"), tmp("det-b.jsonl"));
    for path in [&a, &b] {
        let out = scoutflow(&[
            "run",
            "--map",
            "maps/case3-four-rooms.yaml",
            "--noisy",
            "--seed",
            "7",
            "--trace",
            path.to_str().unwrap(),
        ]);
        assert!(
            out.status.code().is_some(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ta.len() > 10_000, "trace too short: {} bytes", ta.len());
    assert!(ta == tb, "two runs with seed 7 wrote different traces");
    // A different seed draws different noise.
    let c = tmp("det-c.jsonl");
    scoutflow(&[
        "run",
        "--map",
        "maps/case3-four-rooms.yaml",
        "--noisy",
        "--seed",
        "8",
        "--trace",
        c.to_str().unwrap(),
    ]);
    assert!(
        std::fs::read(&c).unwrap() != ta,
        "seed 8 wrote the same trace as seed 7"
    );
}

#[test]
fn render_draws_a_run_and_a_bare_map() {
    let trace = tmp("render.jsonl");
    let png = tmp("render.png");
    scoutflow(&[
        "run",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--time-limit",
        "60",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    let out = scoutflow(&[
        "render",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--trace",
        trace.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let bare = tmp("bare.png");
    let out = scoutflow(&[
        "render",
        "--map",
        "maps/case2-transit.yaml",
        "--out",
        bare.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A trace of another map is refused, naming both.
    let out = scoutflow(&[
        "render",
        "--map",
        "maps/case1-empty.yaml",
        "--trace",
        trace.to_str().unwrap(),
        "--out",
        bare.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is of map"));
}

#[test]
fn check_map_summarises_good_maps_and_fails_on_bad_ones() {
    let out = scoutflow(&["check-map", "maps/case1-empty.yaml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1 rooms") && text.contains("400"), "{text}");
    let bad = tmp("bad.yaml");
    std::fs::write(&bad, "name: x\nrooms: []\nstarts: []\n").unwrap();
    let out = scoutflow(&["check-map", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!out.stderr.is_empty());
}

#[test]
fn bad_command_lines_are_refused_with_a_message() {
    for args in [
        &["run", "--model", "quadrotor"][..],
        &["run", "--threshold", "1.5"][..],
        &["run", "--map", "maps/no-such-map.yaml"][..],
        &["run", "--map", "maps/case1-empty.yaml", "--start", "99"][..],
    ] {
        let out = scoutflow(args);
        assert!(!out.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !err.is_empty() && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}
