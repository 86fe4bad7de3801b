//! `scoutflow launch --record`: every output of every built-in node of the launched graph, over
//! whichever transport it went (iceoryx2 on board, Zenoh to the ground), in one MCAP; in
//! lockstep the recorded poses are, number for number, those of the in-process mission.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{exe, free_port, report, root, text};

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("launch-record");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Per topic, the messages' JSON, in the file's order.
fn messages(path: &Path) -> (BTreeMap<String, Vec<serde_json::Value>>, mcap::Summary) {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let mut out: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        out.entry(m.channel.topic.clone())
            .or_default()
            .push(serde_json::from_slice(&m.data).unwrap());
    }
    (out, summary)
}

#[test]
fn a_launched_mission_records_every_edge_and_its_poses_are_the_in_process_ones() {
    let (rec, run_rec) = (tmp("demo.mcap"), tmp("run.mcap"));
    let map = "tests/graphs/maps/two-small-rooms.yaml";
    let out = Command::new(exe())
        .current_dir(root())
        .args(["launch", "dataflow.yaml", "--mission"])
        .arg(format!("rec-{}", std::process::id()))
        .arg("--listen")
        .arg(format!("tcp/127.0.0.1:{}", free_port()))
        .args(["--health-every", "0", "--quiet", "--json", "--map", map])
        .args(["--pose", "noisy", "--seed", "4", "--record"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let r = report(&out);
    assert!(text(&out).contains("recorded "), "{}", text(&out));
    let ticks = (r["summary"]["sim_time_s"].as_f64().unwrap() / 0.05).round() as usize;
    let (topics, summary) = messages(&rec);
    // Every output of every node of the graph that sends.
    for t in [
        "/simulator/pose",
        "/map-manager/observation",
        "/map-manager/global",
        "/map-manager/status",
        "/local-planner/setpoint",
        "/low-level-control/command",
        "/global-planner/plan",
    ] {
        assert!(topics.contains_key(t), "{t} missing: {:?}", topics.keys());
    }
    let n = |t: &str| topics[t].len();
    assert!(
        n("/simulator/pose").abs_diff(ticks) <= 1,
        "{} poses, {ticks} ticks",
        n("/simulator/pose")
    );
    assert!(n("/map-manager/observation").abs_diff(ticks) <= 1);
    assert!(n("/low-level-control/command").abs_diff(ticks) <= 1);
    // In lockstep the local planner answers every tick (its last setpoint between steps).
    assert!(n("/local-planner/setpoint").abs_diff(ticks) <= 1);
    assert_eq!(n("/global-planner/plan"), n("/map-manager/global"));
    for c in summary.channels.values() {
        let schema = c.schema.as_ref().unwrap();
        assert!(schema.name.starts_with("scoutflow."), "{}", schema.name);
        assert_eq!(schema.encoding, "jsonschema");
    }
    // The same mission in process, recorded by `run`: the launched poses are its poses.
    let run = Command::new(exe())
        .current_dir(root())
        .args(["run", "--map", map, "--noisy", "--seed", "4", "--record"])
        .arg(&run_rec)
        .output()
        .unwrap();
    assert!(matches!(run.status.code(), Some(0 | 2)), "{}", text(&run));
    let (inproc, _) = messages(&run_rec);
    let launched = &topics["/simulator/pose"];
    let poses = &inproc["/uav0/pose"];
    assert_eq!(launched.len(), poses.len());
    for (a, b) in launched.iter().zip(poses) {
        assert_eq!(a["x_m"].as_f64(), b["x"].as_f64(), "{a} vs {b}");
        assert_eq!(a["y_m"].as_f64(), b["y"].as_f64(), "{a} vs {b}");
        assert_eq!(a["yaw_rad"].as_f64(), b["yaw"].as_f64(), "{a} vs {b}");
    }
}

#[test]
fn a_launched_fleet_records_its_swarm_traffic_per_vehicle() {
    let rec = tmp("fleet.mcap");
    let mission = format!("recf-{}", std::process::id());
    let out = Command::new(exe())
        .current_dir(root())
        .args([
            "launch",
            "dataflow-fleet.yaml",
            "--mission",
            &mission,
            "--listen",
        ])
        .arg(format!("tcp/127.0.0.1:{}", free_port()))
        .args([
            "--health-every",
            "0",
            "--quiet",
            "--json",
            "--vehicles",
            "2",
        ])
        .args([
            "--map",
            "tests/graphs/maps/two-small-rooms.yaml",
            "--record",
        ])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("per simulated minute per vehicle (2)"),
        "{}",
        text(&out)
    );
    let (topics, _) = messages(&rec);
    let key = |rest: &str| format!("/scoutflow/{mission}/{rest}");
    for v in 0..2 {
        let ticks = topics[&key(&format!("node/simulator/tick/vehicle{v}"))].len();
        let frames = &topics[&key(&format!("node/vehicle{v}/swarm"))];
        let reports = topics[&key(&format!("node/vehicle{v}/report"))].len();
        assert!(ticks > 100, "{ticks} ticks");
        // A swarm frame and a report per tick flown; the last ticks may go unanswered when
        // the mission ends.
        assert!(
            frames.len().abs_diff(ticks) <= 3,
            "{} frames, {ticks} ticks",
            frames.len()
        );
        assert!(
            reports <= ticks && ticks - reports <= 3,
            "{reports} reports, {ticks} ticks"
        );
        assert!(
            topics.contains_key(&key(&format!("uav/{v}/status"))),
            "{:?}",
            topics.keys()
        );
    }
}
