//! One fleet graph over four hosts: the ground's launch (`--machine ground`: the router and the
//! fleet simulator) in this network namespace, each of three vehicles' launches (`--machine
//! uavK --connect ...`) in a namespace of its own, each joined to this one by a veth pair. In
//! lockstep the ground's trace is the in-process swarm's byte for byte; with one vehicle's
//! link cut mid-mission, that vehicle is lost, its rooms go to the others and the mission
//! completes. Where the machine refuses namespaces, the test says so and runs the four launches
//! side by side on loopback.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

mod common;
use common::{Netns, assert_same_trace_as_run, exe, free_port, report, root, text};

const VEHICLES: usize = 3;

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fleet-netns");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The vehicles' hosts: a namespace each with the address of this host on its link, or, where
/// namespaces are refused, this host on loopback.
fn hosts(tag: u32) -> Vec<(Option<Netns>, String)> {
    (0..VEHICLES as u32)
        .map(|k| match Netns::create(tag + k) {
            Some((ns, ip)) => (Some(ns), ip),
            None => {
                eprintln!(
                    "this machine refuses network namespaces (ip netns add failed): vehicle {k} \
                     joins over loopback instead"
                );
                (None, "127.0.0.1".to_string())
            }
        })
        .collect()
}

/// Starts the ground's launch on `port` (every address) and each vehicle's in its host, all with
/// the mission's `settings`; `ground` only on the ground's.
fn start(
    hosts: &[(Option<Netns>, String)],
    port: u16,
    mission: &str,
    settings: &[&str],
    extra: &[&str],
) -> (Child, Vec<Child>) {
    let common = |c: &mut Command| {
        c.current_dir(root())
            .args(["--mission", mission, "--vehicles", &VEHICLES.to_string()])
            .args(settings)
            .args(["--health-every", "0", "--quiet", "--json"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
    };
    let mut g = Command::new(exe());
    g.args(["launch", "dataflow-fleet.yaml", "--machine", "ground"])
        .args(["--listen", &format!("tcp/0.0.0.0:{port}")])
        .args(extra);
    common(&mut g);
    let ground = g.spawn().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let vehicles = hosts
        .iter()
        .enumerate()
        .map(|(k, (ns, ip))| {
            let mut c = match ns {
                Some(ns) => {
                    let mut c = Command::new("ip");
                    c.args(["netns", "exec", &ns.name, exe()]);
                    c
                }
                None => Command::new(exe()),
            };
            c.args([
                "launch",
                "dataflow-fleet.yaml",
                "--machine",
                &format!("uav{k}"),
            ])
            .args(["--connect", &format!("tcp/{ip}:{port}")]);
            common(&mut c);
            c.spawn().unwrap()
        })
        .collect();
    (ground, vehicles)
}

fn wait_all(ground: Child, vehicles: Vec<Child>) -> (Output, Vec<Output>) {
    let g = ground.wait_with_output().unwrap();
    let v = vehicles
        .into_iter()
        .map(|c| c.wait_with_output().unwrap())
        .collect();
    (g, v)
}

#[test]
fn a_fleet_across_four_hosts_flies_one_graph_byte_for_byte() {
    // Each test's links get /24s of their own (Netns: 10.77.<tag % 250>.0/24).
    let tag = 60_000 + (std::process::id() % 15) * 8;
    let hosts = hosts(tag);
    let mission = format!("fnet{tag}");
    let trace = tmp("fleet3-hosts.jsonl");
    let inproc = tmp("fleet3-hosts-inproc.jsonl");
    let (ground, vehicles) = start(
        &hosts,
        free_port(),
        &mission,
        &["--pose", "noisy", "--seed", "7"],
        &["--trace", trace.to_str().unwrap()],
    );
    let (g, vs) = wait_all(ground, vehicles);
    assert_eq!(g.status.code(), Some(0), "{}", text(&g));
    for (k, v) in vs.iter().enumerate() {
        assert_eq!(v.status.code(), Some(0), "vehicle {k}: {}", text(v));
        let ids: Vec<String> = report(v)["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n["id"].as_str().unwrap().to_string())
            .collect();
        assert_eq!(ids, [format!("vehicle{k}")]);
    }
    let r = report(&g);
    assert_eq!(r["summary"]["completed"], true, "{r}");
    assert_eq!(r["nodes"].as_array().unwrap().len(), 1, "{r}");
    let lines = assert_same_trace_as_run(
        &[
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "3",
            "--noisy",
            "--seed",
            "7",
        ],
        &trace,
        &inproc,
    );
    assert!(lines > 500, "{lines}");
}

#[test]
fn a_vehicle_whose_link_is_cut_is_lost_and_the_others_finish() {
    let tag = 60_120 + (std::process::id() % 15) * 8;
    let hosts = hosts(tag);
    let Some(cut) = hosts[1].0.as_ref() else {
        eprintln!("no network namespaces here: no link to cut; the test proves nothing more");
        return;
    };
    let mission = format!("fcut{tag}");
    let run_dir = tmp("fleet-cut-run");
    let _ = std::fs::remove_dir_all(&run_dir);
    let (ground, mut vehicles) = start(
        &hosts,
        free_port(),
        &mission,
        &["--pose", "noisy", "--seed", "7"],
        &["--run-dir", run_dir.to_str().unwrap()],
    );
    common::wait_fleet_ticking(&run_dir);
    std::thread::sleep(Duration::from_millis(300));
    assert!(cut.cut(), "ip link set down");
    let g = ground.wait_with_output().unwrap();
    // The cut vehicle's launch hears nothing more; it is stopped here.
    let _ = vehicles[1].kill();
    let vs: Vec<Output> = vehicles
        .drain(..)
        .map(|c| c.wait_with_output().unwrap())
        .collect();
    assert_eq!(g.status.code(), Some(0), "{}", text(&g));
    let all = text(&g);
    let s = &report(&g)["summary"];
    assert_eq!(s["completed"], true, "{s}\n{all}");
    let per = s["per_vehicle"].as_array().unwrap();
    assert!(
        per[1]["silent_at_s"].is_number(),
        "vehicle 1 was not lost: {s}"
    );
    assert!(
        per[0]["silent_at_s"].is_null() && per[2]["silent_at_s"].is_null(),
        "{s}"
    );
    for k in [0, 2] {
        assert_eq!(
            vs[k].status.code(),
            Some(0),
            "vehicle {k}: {}",
            text(&vs[k])
        );
    }
    let log = std::fs::read_to_string(run_dir.join("logs").join("simulator.log")).unwrap();
    assert!(log.contains("from vehicle1 within 5 s: lost"), "{log}");
}
