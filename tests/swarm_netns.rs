//! The ground station on another host than the vehicles: it runs in a network namespace of its
//! own, joined to the vehicles' host by a veth pair with addresses of the project's own, and
//! follows a launched swarm across that link. Where the machine refuses namespaces, the test
//! says so and uses a distinct loopback address instead.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Stdio};

mod common;
use common::sh;

/// A namespace with a veth link to this host; removed on drop.
struct Netns {
    name: String,
    host_if: String,
}

impl Netns {
    fn create(tag: u32) -> Option<(Self, String)> {
        let name = format!("sfgs{tag}");
        let host_if = format!("sfh{tag}");
        let ns_if = format!("sfn{tag}");
        let net = format!("10.77.{}", tag % 250);
        let host_ip = format!("{net}.1");
        let ok = sh(&["ip", "netns", "add", &name]);
        if !ok {
            return None;
        }
        let ns = Self {
            name: name.clone(),
            host_if: host_if.clone(),
        };
        let steps: Vec<Vec<String>> = vec![
            vec![
                "ip", "link", "add", &host_if, "type", "veth", "peer", "name", &ns_if,
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec!["ip", "link", "set", &ns_if, "netns", &name]
                .into_iter()
                .map(String::from)
                .collect(),
            vec![
                "ip".into(),
                "addr".into(),
                "add".into(),
                format!("{host_ip}/24"),
                "dev".into(),
                host_if.clone(),
            ],
            vec!["ip", "link", "set", &host_if, "up"]
                .into_iter()
                .map(String::from)
                .collect(),
            vec![
                "ip".into(),
                "netns".into(),
                "exec".into(),
                name.clone(),
                "ip".into(),
                "addr".into(),
                "add".into(),
                format!("{net}.2/24"),
                "dev".into(),
                ns_if.clone(),
            ],
            vec![
                "ip", "netns", "exec", &name, "ip", "link", "set", &ns_if, "up",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec![
                "ip", "netns", "exec", &name, "ip", "link", "set", "lo", "up",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
        ];
        for step in &steps {
            let args: Vec<&str> = step.iter().map(String::as_str).collect();
            if !sh(&args) {
                return None;
            }
        }
        Some((ns, host_ip))
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        sh(&["ip", "netns", "del", &self.name]);
        sh(&["ip", "link", "del", &self.host_if]);
    }
}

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
