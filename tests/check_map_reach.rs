//! Issue 18, "reachability checked before flight": `scoutflow check-map` refuses a map with a
//! room a start cannot reach, naming the door, its width and the width needed;
//! `--allow-unreachable` accepts it with the same words as a warning; `run` and `launch` make
//! the same check before they fly; every shipped map passes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scoutflow_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the scoutflow binary runs")
}

/// A folder of its own (tests run in parallel) for `test`, holding `maps/x.yaml`: three rooms
/// in a row, the second door `door_m` wide.
fn x_map(test: &str, door_m: f64) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("check-map-reach")
        .join(format!("{test}-{door_m:.2}"));
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::write(
        dir.join("maps/x.yaml"),
        format!(
            "name: x\nrooms:\n  - {{id: r0, min: [0, 0], max: [6, 6]}}\n  - {{id: r1, min: [6, 0], max: [12, 6]}}\n  \
             - {{id: r4, min: [12, 0], max: [18, 6]}}\ndoors:\n  - {{id: d1, rooms: [r0, r1], center: [6, 3], width_m: 1.5}}\n  \
             - {{id: d3, rooms: [r1, r4], center: [12, 3], width_m: {door_m}}}\nstarts:\n  - {{position: [3, 3]}}\n"
        ),
    )
    .unwrap();
    dir
}

const MESSAGE: &str = "maps/x.yaml: door \"d3\": 0.90 m wide; a vehicle of radius 0.30 m needs \
                       1.00 m, so room \"r4\" cannot be reached from start 0";

#[test]
fn a_map_with_a_0_9_m_door_is_refused_naming_the_door() {
    let dir = x_map("refused", 0.9);
    let out = scoutflow_in(&dir, &["check-map", "maps/x.yaml"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert_eq!(err.trim(), MESSAGE);
    assert!(out.stdout.is_empty(), "no summary for a refused map");
}

#[test]
fn allow_unreachable_accepts_it_with_the_same_words_as_a_warning() {
    let dir = x_map("allowed", 0.9);
    let out = scoutflow_in(&dir, &["check-map", "maps/x.yaml", "--allow-unreachable"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert_eq!(err.trim(), format!("warning: {MESSAGE}"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("3 rooms, 2 doors"));
}

#[test]
fn a_1_0_m_door_passes_and_a_smaller_vehicle_passes_the_0_9_m_one() {
    let dir = x_map("passes", 1.0);
    let out = scoutflow_in(&dir, &["check-map", "maps/x.yaml"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(
            "every room is reached from every start by a vehicle of radius 0.30 m (doors of 1.00 m or more)"
        )
    );
    let dir = x_map("smaller", 0.9);
    let out = scoutflow_in(&dir, &["check-map", "maps/x.yaml", "--body-radius", "0.25"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = scoutflow_in(&dir, &["check-map", "maps/x.yaml", "--margin", "0.3"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs 1.20 m"));
}

#[test]
fn run_and_launch_check_before_they_fly() {
    let dir = x_map("run", 0.9);
    let out = scoutflow_in(&dir, &["run", "--map", "maps/x.yaml"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(MESSAGE), "{err}");
    assert!(
        out.stdout.is_empty(),
        "nothing flew: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    // Flown anyway: the warning, then the mission's summary.
    let out = scoutflow_in(
        &dir,
        &[
            "run",
            "--map",
            "maps/x.yaml",
            "--allow-unreachable",
            "--time-limit",
            "30",
            "--json",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("warning: {MESSAGE}")), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    assert_eq!(summary["map"], "x");
    // The launched graph, with the map replaced: refused before any node starts.
    let graph = Path::new(env!("CARGO_MANIFEST_DIR")).join("dataflow.yaml");
    let out = scoutflow_in(
        &dir,
        &[
            "launch",
            graph.to_str().unwrap(),
            "--map",
            "maps/x.yaml",
            "--quiet",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(MESSAGE), "{err}");
    // A swarm from the same start set.
    let out = scoutflow_in(&dir, &["run", "--map", "maps/x.yaml", "--vehicles", "2"]);
    assert!(!out.status.success());
}

#[test]
fn every_shipped_map_passes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<String> = Vec::new();
    for dir in [root.join("maps")].into_iter().chain(
        std::fs::read_dir(root.join("maps/generalise"))
            .unwrap()
            .map(|e| e.unwrap().path()),
    ) {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "yaml") {
                files.push(p.strip_prefix(root).unwrap().display().to_string());
            }
        }
    }
    files.sort();
    assert!(files.len() >= 14, "{files:?}");
    let mut args = vec!["check-map"];
    args.extend(files.iter().map(String::as_str));
    let out = scoutflow_in(root, &args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.trim().is_empty(), "{err}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.matches("every room is reached from every start")
            .count(),
        files.len(),
        "{text}"
    );
}

#[test]
fn bad_reach_flags_are_refused_and_odd_ones_do_not_panic() {
    let dir = x_map("flags", 0.9);
    for bad in [
        &["--body-radius", "0"][..],
        &["--body-radius=-1"],
        &["--body-radius", "inf"],
        &["--margin=-0.1"],
        &["--margin", "x"],
    ] {
        let mut args = vec!["check-map", "maps/x.yaml"];
        args.extend_from_slice(bad);
        let out = scoutflow_in(&dir, &args);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: clap refuses it");
        assert!(String::from_utf8_lossy(&out.stderr).contains("invalid value"));
    }
    // A vehicle too big for anything: every other room is named, and nothing panics.
    let out = scoutflow_in(&dir, &["check-map", "maps/x.yaml", "--body-radius", "4"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("room \"r1\"") && err.contains("room \"r4\""),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
