//! The fleet in the graph (`dataflow-fleet.yaml`): four vehicles launched in lockstep, each
//! vehicle a node, give the in-process swarm's trace (`scoutflow run --vehicles 4`) byte for
//! byte with noisy pose; a vehicle killed mid-mission is lost to the others, who finish; the
//! fleet simulator killed mid-mission is restarted and the trace is still the in-process one;
//! in realtime two vehicles fly, one is killed, the other searches both rooms.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

mod common;
use common::{assert_same_trace_as_run, exe, free_port, report, root, sigkill, text};

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fleet");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn launch(mission: &str, extra: &[&str]) -> Command {
    launch_graph("dataflow-fleet.yaml", mission, extra)
}

fn launch_graph(graph: &str, mission: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(exe());
    c.current_dir(root())
        .args(["launch", graph, "--mission", mission])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .args(["--health-every", "0", "--quiet", "--json"])
        .args(extra);
    c
}

/// The pid of node `node`'s process (`scoutflow node --node NODE ...`) under `launch`.
fn node_process(launch: &std::process::Child, node: &str) -> u32 {
    common::children_of(launch.id())
        .into_iter()
        .find(|p| {
            std::fs::read_to_string(format!("/proc/{p}/cmdline")).is_ok_and(|c| {
                let args: Vec<&str> = c.split('\0').collect();
                args.windows(2).any(|w| w == ["--node", node])
            })
        })
        .unwrap_or_else(|| panic!("{node}'s process"))
}

#[test]
fn a_launched_fleet_in_lockstep_is_the_in_process_swarm_byte_for_byte() {
    let trace = tmp("fleet4-noisy.jsonl");
    let inproc = tmp("fleet4-noisy-inproc.jsonl");
    let mission = format!("fleet{}", std::process::id());
    let out = launch(
        &mission,
        &[
            "--pose",
            "noisy",
            "--seed",
            "3",
            "--trace",
            trace.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let r = report(&out);
    let ids: Vec<&str> = r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        ["simulator", "vehicle0", "vehicle1", "vehicle2", "vehicle3"]
    );
    let s = &r["summary"];
    assert_eq!(s["completed"], true, "{s}");
    assert_eq!(s["vehicles"], 4);
    assert_eq!(s["noisy"], true);
    let searched: usize = s["per_vehicle"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["searched"].as_array().unwrap().len())
        .sum();
    assert!(searched >= 4, "{s}");
    let lines = assert_same_trace_as_run(
        &[
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "4",
            "--noisy",
            "--seed",
            "3",
        ],
        &trace,
        &inproc,
    );
    assert!(lines > 1000, "{lines} lines");
}

#[test]
fn a_fleet_vehicle_killed_mid_mission_is_lost_and_the_others_finish() {
    let run_dir = tmp("fleet-kill-run");
    let _ = std::fs::remove_dir_all(&run_dir);
    let mission = format!("fleetk{}", std::process::id());
    // Vehicles that are not restarted (the shipped graph restarts them).
    let child = launch_graph(
        "tests/graphs/fleet-lose.yaml",
        &mission,
        &[
            "--pose",
            "noisy",
            "--seed",
            "3",
            "--run-dir",
            run_dir.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    // Once the simulator has ticked for a while, vehicle 2's process dies (SIGKILL).
    common::wait_fleet_ticking(&run_dir);
    std::thread::sleep(Duration::from_millis(400));
    let victim = node_process(&child, "vehicle2");
    sigkill(victim);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let all = text(&out);
    assert!(
        all.contains("node vehicle2 ended with signal SIGKILL"),
        "{all}"
    );
    assert!(all.contains("the fleet flies on without it"), "{all}");
    let s = &report(&out)["summary"];
    assert_eq!(s["completed"], true, "{s}");
    let v = s["per_vehicle"].as_array().unwrap();
    let silent = v[2]["silent_at_s"].as_f64().expect("vehicle 2 went silent");
    assert!(
        silent > 0.0 && silent < s["sim_time_s"].as_f64().unwrap(),
        "{s}"
    );
    for (i, x) in v.iter().enumerate().filter(|(i, _)| *i != 2) {
        assert!(x["silent_at_s"].is_null(), "vehicle {i}: {x}");
    }
    // Every room was declared, by the three that flew on.
    let declared = s["room_searched_at_s"].as_array().unwrap();
    assert!(declared.iter().all(|d| d.is_number()), "{s}");
}

/// A vehicle launched with other settings than the ground's (here clean pose on one host,
/// noisy on the other) is refused by name before the first tick.
#[test]
fn a_vehicle_launched_with_other_settings_is_refused_by_name() {
    let mission = format!("fleetfp{}", std::process::id());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let base = |machine: &str, extra: &[&str]| {
        let mut c = Command::new(exe());
        c.current_dir(root())
            .args(["launch", "dataflow-fleet.yaml", "--machine", machine])
            .args(["--mission", &mission, "--vehicles", "2"])
            .args(["--health-every", "0"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    };
    let ground = base("ground", &["--listen", &endpoint, "--pose", "noisy"])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut good = base("uav0", &["--connect", &endpoint, "--pose", "noisy"])
        .spawn()
        .unwrap();
    let mut odd = base("uav1", &["--connect", &endpoint]).spawn().unwrap();
    let g = ground.wait_with_output().unwrap();
    let _ = good.kill();
    let _ = odd.kill();
    let _ = good.wait();
    let _ = odd.wait();
    assert_eq!(g.status.code(), Some(1), "{}", text(&g));
    let all = text(&g);
    assert!(
        all.contains("vehicle1 flies another mission than this simulator"),
        "{all}"
    );
}

#[test]
fn in_realtime_a_killed_fleet_vehicle_and_simulator_come_back_and_the_mission_completes() {
    // Two vehicles, two 5 m rooms, the wall clock: some 12-20 s. Vehicle 1 dies 3 s in; it is
    // restarted, replays its journal and flies on, held by its autopilot meanwhile. Two seconds
    // later the fleet simulator dies: restarted, it replays its journal and the clock goes on.
    let run_dir = tmp("fleet-realtime-run");
    let _ = std::fs::remove_dir_all(&run_dir);
    let mission = format!("fleetrt{}", std::process::id());
    let child = launch(
        &mission,
        &[
            "--clock",
            "realtime",
            "--vehicles",
            "2",
            "--map",
            "tests/graphs/maps/two-small-rooms.yaml",
            "--run-dir",
            run_dir.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    common::wait_fleet_ticking(&run_dir);
    std::thread::sleep(Duration::from_secs(3));
    let victim = node_process(&child, "vehicle1");
    sigkill(victim);
    std::thread::sleep(Duration::from_secs(2));
    let world = node_process(&child, "simulator");
    sigkill(world);
    let out = child.wait_with_output().unwrap();
    let all = text(&out);
    assert_eq!(out.status.code(), Some(0), "{all}");
    assert!(
        all.contains("node vehicle1 ended with signal SIGKILL")
            && all.contains("node simulator ended with signal SIGKILL"),
        "{all}"
    );
    let log = std::fs::read_to_string(run_dir.join("logs").join("simulator.log")).unwrap();
    assert!(log.contains("fleet: realtime:"), "{log}");
    assert!(log.contains("recovered to tick"), "{log}");
    for line in log
        .lines()
        .filter(|l| l.contains("launch restarted") || l.contains("recovered"))
    {
        println!("simulator: {line}");
    }
    let log = std::fs::read_to_string(run_dir.join("logs").join("vehicle1.log")).unwrap();
    assert!(log.contains("recovered to tick"), "{log}");
    let s = &report(&out)["summary"];
    assert_eq!(s["completed"], true, "{s}");
    assert_eq!(s["collisions_static"], 0, "{s}");
    assert_eq!(s["collisions_vehicle"], 0, "{s}");
    // On the wall clock: a simulated second took about a second.
    let rt = s["realtime_factor"].as_f64().unwrap();
    assert!((0.8..1.05).contains(&rt), "{s}");
    let v = s["per_vehicle"].as_array().unwrap();
    assert!(v.iter().all(|v| v["silent_at_s"].is_null()), "{s}");
    let clock = &s["realtime"];
    // Ticks flown live by the restarted simulator.
    assert!(clock["ticks"].as_u64().unwrap() > 50, "{s}");
    println!(
        "realtime fleet: {clock}, {:.1} s simulated",
        s["sim_time_s"]
    );
}

#[test]
fn a_killed_fleet_simulator_replays_its_journal_and_the_trace_is_the_uninterrupted_one() {
    let run_dir = tmp("fleet-sim-kill-run");
    let _ = std::fs::remove_dir_all(&run_dir);
    let trace = tmp("fleet-sim-kill.jsonl");
    let inproc = tmp("fleet-sim-kill-inproc.jsonl");
    let mission = format!("fleetsk{}", std::process::id());
    let child = launch(
        &mission,
        &[
            "--pose",
            "noisy",
            "--seed",
            "4",
            "--trace",
            trace.to_str().unwrap(),
            "--run-dir",
            run_dir.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    // Mid-mission (the 4-vehicle lockstep mission lasts about 2 s of wall time), the world's
    // process dies.
    common::wait_fleet_ticking(&run_dir);
    std::thread::sleep(Duration::from_millis(400));
    let victim = node_process(&child, "simulator");
    sigkill(victim);
    let out = child.wait_with_output().unwrap();
    let all = text(&out);
    assert_eq!(out.status.code(), Some(0), "{all}");
    assert!(
        all.contains("node simulator ended with signal SIGKILL"),
        "{all}"
    );
    let r = report(&out);
    assert_eq!(r["summary"]["completed"], true, "{r}");
    assert_eq!(r["nodes"][0]["id"], "simulator");
    assert_eq!(r["nodes"][0]["restarts"], 1, "{r}");
    let log = std::fs::read_to_string(run_dir.join("logs").join("simulator.log")).unwrap();
    assert!(log.contains("replaying"), "{log}");
    assert!(log.contains("recovered to tick"), "{log}");
    // The world, its record and the trace as if nothing had happened.
    assert_same_trace_as_run(
        &[
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "4",
            "--noisy",
            "--seed",
            "4",
        ],
        &trace,
        &inproc,
    );
}

#[test]
fn a_killed_fleet_vehicle_rejoins_and_the_trace_is_the_uninterrupted_one() {
    let run_dir = tmp("fleet-rejoin-run");
    let _ = std::fs::remove_dir_all(&run_dir);
    let trace = tmp("fleet-rejoin.jsonl");
    let inproc = tmp("fleet-rejoin-inproc.jsonl");
    let mission = format!("fleetrj{}", std::process::id());
    let child = launch(
        &mission,
        &[
            "--pose",
            "noisy",
            "--seed",
            "6",
            "--trace",
            trace.to_str().unwrap(),
            "--run-dir",
            run_dir.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    common::wait_fleet_ticking(&run_dir);
    std::thread::sleep(Duration::from_millis(400));
    let victim = node_process(&child, "vehicle2");
    sigkill(victim);
    let out = child.wait_with_output().unwrap();
    let all = text(&out);
    assert_eq!(out.status.code(), Some(0), "{all}");
    assert!(
        all.contains("node vehicle2 ended with signal SIGKILL"),
        "{all}"
    );
    let r = report(&out);
    let s = &r["summary"];
    assert_eq!(s["completed"], true, "{s}");
    let v2 = r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["id"] == "vehicle2")
        .unwrap();
    assert_eq!(v2["restarts"], 1, "{r}");
    assert!(
        s["per_vehicle"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v["silent_at_s"].is_null()),
        "{s}"
    );
    let log = std::fs::read_to_string(run_dir.join("logs").join("vehicle2.log")).unwrap();
    assert!(log.contains("recovered to tick"), "{log}");
    // Back within the simulator's patience, where it was: the mission of no kill.
    assert_same_trace_as_run(
        &[
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "4",
            "--noisy",
            "--seed",
            "6",
        ],
        &trace,
        &inproc,
    );
}
