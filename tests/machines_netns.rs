//! One graph over two hosts: the ground's launch (`--machine ground`, the router) in this
//! network namespace, the vehicle's (`--machine uav0 --connect ...`) in a namespace of its own,
//! joined by a veth pair. In lockstep the vehicle's trace is the in-process runner's, byte for
//! byte; in realtime both ends see the mission run and end. Where the machine refuses
//! namespaces, the test says so and uses the distinct loopback address 127.0.0.2 instead.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

mod common;
use common::{Netns, assert_trace_is_in_process, exe, free_port, report, root, text};

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("machines");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The two launches of one mission: the ground here, the vehicle in `ns` (or here).
fn fly(ns: Option<&str>, host_ip: &str, mission: &str, extra: &[&str]) -> (Output, Output) {
    let endpoint = format!("tcp/{host_ip}:{}", free_port());
    let ground = Command::new(exe())
        .current_dir(root())
        .args([
            "launch",
            "dataflow.yaml",
            "--machine",
            "ground",
            "--mission",
            mission,
        ])
        .args(["--listen", &endpoint, "--health-every", "0", "--json"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(800));
    let mut vehicle = match ns {
        Some(ns) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", ns, exe()]);
            c
        }
        None => Command::new(exe()),
    };
    let vehicle = vehicle
        .current_dir(root())
        .args([
            "launch",
            "dataflow.yaml",
            "--machine",
            "uav0",
            "--connect",
            &endpoint,
        ])
        .args(["--mission", mission, "--health-every", "0", "--json"])
        .args(extra)
        .output()
        .unwrap();
    let ground = ground.wait_with_output().unwrap();
    (ground, vehicle)
}

#[test]
fn the_ground_and_the_vehicle_on_two_hosts_fly_one_graph() {
    let tag = 50_000 + std::process::id() % 50_000;
    let netns = Netns::create(tag);
    let (host_ip, ns) = match &netns {
        Some((ns, ip)) => (ip.clone(), Some(ns.name.clone())),
        None => {
            eprintln!(
                "this machine refuses network namespaces (ip netns add failed): the vehicle \
                 joins over the distinct loopback address 127.0.0.2 instead"
            );
            ("127.0.0.2".to_string(), None)
        }
    };

    // Lockstep, noisy pose: the vehicle's trace is the in-process runner's.
    let trace = tmp("two-hosts-noisy.jsonl");
    let inproc = tmp("two-hosts-inproc.jsonl");
    let mission = format!("mach{tag}");
    let t = trace.to_str().unwrap();
    let (ground, vehicle) = fly(
        ns.as_deref(),
        &host_ip,
        &mission,
        &["--pose", "noisy", "--seed", "5", "--trace", t],
    );
    assert_eq!(vehicle.status.code(), Some(0), "{}", text(&vehicle));
    assert_eq!(ground.status.code(), Some(0), "{}", text(&ground));
    let v = report(&vehicle);
    assert_eq!(v["summary"]["completed"], true, "{v}");
    let ids = |r: &serde_json::Value| -> Vec<String> {
        r["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n["id"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(
        ids(&v),
        [
            "simulator",
            "map-manager",
            "local-planner",
            "low-level-control"
        ]
    );
    assert_eq!(ids(&report(&ground)), ["global-planner", "ground-station"]);
    let g = text(&ground);
    assert!(g.contains("[ground-station] uav0 joined"), "{g}");
    assert!(g.contains("room 3 searched"), "{g}");
    assert!(
        g.contains("every vehicle of the mission has left (completed)"),
        "{g}"
    );
    let lines = assert_trace_is_in_process("maps/case3-four-rooms.yaml", 5, &trace, &inproc);
    assert!(lines > 2000);

    // Realtime, 12 simulated seconds: the mission runs across the link and both ends say it
    // did not complete (exit 2).
    let mission = format!("machrt{tag}");
    let (ground, vehicle) = fly(
        ns.as_deref(),
        &host_ip,
        &mission,
        &["--clock", "realtime", "--time-limit", "12"],
    );
    assert_eq!(vehicle.status.code(), Some(2), "{}", text(&vehicle));
    assert_eq!(ground.status.code(), Some(2), "{}", text(&ground));
    let g = text(&ground);
    assert!(
        g.contains("[ground-station] uav0 joined") && g.contains("| room 0"),
        "{g}"
    );
    assert!(
        g.contains("every vehicle of the mission has left (not completed)"),
        "{g}"
    );
}
