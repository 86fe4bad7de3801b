//! The ground station on another host than the vehicles: it runs in a network namespace of its
//! own, joined to the vehicles' host by a veth pair with addresses of the project's own, and
//! follows a launched swarm across that link. Where the machine refuses namespaces, the test
//! says so and uses a distinct loopback address instead.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Stdio};

mod common;
use common::Netns;

#[test]
fn a_ground_station_in_another_network_namespace_follows_the_swarm() {
    let tag = std::process::id() % 100_000;
    let netns = Netns::create(tag);
    let (host_ip, ns_name) = match &netns {
        Some((ns, ip)) => (ip.clone(), Some(ns.name.clone())),
        None => {
            eprintln!(
                "this machine refuses network namespaces (ip netns add failed): the ground \
                 station uses the distinct loopback address 127.0.0.2 instead"
            );
            ("127.0.0.2".to_string(), None)
        }
    };
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/{host_ip}:{port}");
    let mission = format!("gsns{tag}");
    let exe = env!("CARGO_BIN_EXE_scoutflow");
    let mut swarm = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "swarm",
            "--vehicles",
            "3",
            "--speed",
            "4",
            "--time-limit",
            "60",
            "--mission",
            &mission,
            "--listen",
            &endpoint,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let mut gs = match &ns_name {
        Some(ns) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", ns, exe]);
            c
        }
        None => Command::new(exe),
    };
    let out = gs
        .args([
            "ground-station",
            "--connect",
            &endpoint,
            "--mission",
            &mission,
            "--duration",
            "6",
        ])
        .output()
        .unwrap();
    // SIGTERM: the launcher stops its simulator and vehicle processes itself.
    let pid = nix::unistd::Pid::from_raw(i32::try_from(swarm.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    let status = swarm.wait().unwrap();
    assert_eq!(status.code(), Some(130), "interrupted launcher exit status");
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(&mission))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "left behind: {left:?}");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    for v in 0..3 {
        assert!(text.contains(&format!("uav{v} joined")), "{text}");
    }
    assert!(
        text.contains("| room 0"),
        "no progress line across the link: {text}"
    );
}
