//! A swarm vehicle whose host vanishes, with no clean close of its Zenoh session, is reported
//! lost and loses its room claims within the swarm's 2 s: the link lease
//! (`SWARM_LEASE_MS`) notices the silence.
//!
//! A real launched swarm of two: the simulator and vehicle 0 (`scoutflow swarm-node`) on this
//! host, vehicle 1 in a process of its own, all through a router opened here. An observer here
//! listens as a third vehicle id that the two-vehicle swarm ignores (a `SwarmLink` and a
//! `SwarmVehicle` of its own) and sees both join and vehicle 1 take a room. Then vehicle 1 goes
//! silent:
//! - **its link goes down**: vehicle 1 runs in a network namespace, joined to this host by a
//!   veth pair with addresses of the project's own (10.77.x); the namespace's end of the link is
//!   set down, so nothing of its session (no FIN, no RST, no keep-alive) reaches the router.
//!   Where the machine refuses namespaces, the test says so and freezes the process instead;
//! - **its host hangs**: the process is stopped (SIGSTOP); its socket stays open and sends
//!   nothing.
//!
//! Both measure the time from the cut to `Inbound::Lost(1)`, check it is within 2 s and long
//! enough to have come from the lease (a close is seen within milliseconds), that vehicle 1's
//! room is free on the observer's board, and that vehicle 0 is still heard and not lost.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs::File;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod common;
use common::{free_port, sh};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use scoutflow_launch::swarm_link::{Inbound, SwarmLink};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_runner::{MissionConfig, SwarmMessage, SwarmVehicle, room_distances};
use scoutflow_transport::{
    MissionKeys, SWARM_LEASE_MS, VehicleScope, ZenohMode, ZenohOptions, clean_domain,
};
use scoutflow_world::World;

/// The swarm's goal: a vanished vehicle is lost, and its rooms free, within this.
const GOAL: Duration = Duration::from_secs(2);
/// The launched swarm: vehicle 0 stays, vehicle 1 vanishes.
const VEHICLES: u16 = 2;
/// The observer's id (the swarm's processes ignore ids of `VEHICLES` and up).
const OBSERVER: u16 = VEHICLES;
const VANISHING: u16 = 1;
const MAP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/maps/case3-four-rooms.yaml");

/// One swarm at a time: the machine is small, and the times measured should be the lease's.
static SERIAL: Mutex<()> = Mutex::new(());

/// A namespace with a veth link to this host; removed on drop.
struct Netns {
    name: String,
    host_if: String,
    ns_if: String,
    host_ip: String,
}

impl Netns {
    /// A free 10.77.x subnet (one no interface of this host has an address in).
    fn free_subnet(tag: u32) -> Option<u32> {
        let out = Command::new("ip").args(["-o", "addr"]).output().ok()?;
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        (0..250)
            .map(|i| (tag + i) % 250)
            .find(|x| !text.contains(&format!("10.77.{x}.")))
    }

    fn create(tag: u32) -> Option<Self> {
        let x = Self::free_subnet(tag)?;
        let name = format!("sflease{tag}");
        let host_if = format!("sflh{tag}");
        let ns_if = format!("sfln{tag}");
        let host_ip = format!("10.77.{x}.1");
        let ns_ip = format!("10.77.{x}.2");
        if !sh(&["ip", "netns", "add", &name]) {
            return None;
        }
        let ns = Self {
            name: name.clone(),
            host_if: host_if.clone(),
            ns_if: ns_if.clone(),
            host_ip: host_ip.clone(),
        };
        let host_cidr = format!("{host_ip}/24");
        let ns_cidr = format!("{ns_ip}/24");
        let steps: [&[&str]; 7] = [
            &[
                "ip", "link", "add", &host_if, "type", "veth", "peer", "name", &ns_if,
            ],
            &["ip", "link", "set", &ns_if, "netns", &name],
            &["ip", "addr", "add", &host_cidr, "dev", &host_if],
            &["ip", "link", "set", &host_if, "up"],
            &[
                "ip", "netns", "exec", &name, "ip", "addr", "add", &ns_cidr, "dev", &ns_if,
            ],
            &[
                "ip", "netns", "exec", &name, "ip", "link", "set", &ns_if, "up",
            ],
            &[
                "ip", "netns", "exec", &name, "ip", "link", "set", "lo", "up",
            ],
        ];
        // On failure `ns` is dropped here, which removes what was made.
        steps.iter().all(|s| sh(s)).then_some(ns)
    }

    /// The vehicle's radio dies: the namespace's end of the link goes down. Nothing is sent
    /// from it any more, and what the host sends it is dropped (no carrier).
    fn cut(&self) -> bool {
        sh(&[
            "ip",
            "netns",
            "exec",
            &self.name,
            "ip",
            "link",
            "set",
            &self.ns_if,
            "down",
        ])
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        sh(&["ip", "netns", "del", &self.name]);
        sh(&["ip", "link", "del", &self.host_if]);
    }
}

/// The launched swarm's processes: killed (SIGKILL, stopped ones too), their iceoryx2 domains
/// cleaned, on drop.
struct Swarm {
    mission: String,
    children: Vec<(String, Child)>,
    logs: Vec<PathBuf>,
}

impl Swarm {
    fn spawn(&mut self, role: &str, connect: &str, netns: Option<&str>) -> u32 {
        let exe = env!("CARGO_BIN_EXE_scoutflow");
        let mut cmd = match netns {
            // `ip netns exec` execs the command: the child's pid is the vehicle's.
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns, exe]);
                c
            }
            None => Command::new(exe),
        };
        let log = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("swarm_lease-{}-{role}.log", self.mission));
        let child = cmd
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["swarm-node", role, "--map", MAP])
            .args(["--vehicles", &VEHICLES.to_string()])
            .args(["--seed", "0", "--speed", "1", "--time-limit", "300"])
            .args(["--connect", connect, "--mission", &self.mission])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let pid = child.id();
        self.children.push((role.to_string(), child));
        self.logs.push(log);
        pid
    }

    /// What the processes said (the end of each log), for a failure message.
    fn logs(&mut self) -> String {
        let mut text = String::new();
        for ((role, child), log) in self.children.iter_mut().zip(&self.logs) {
            let said = std::fs::read_to_string(log).unwrap_or_default();
            let tail: String = said
                .chars()
                .rev()
                .take(1500)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            let state = match child.try_wait() {
                Ok(Some(s)) => format!("exited ({s})"),
                _ => "running".to_string(),
            };
            text += &format!("\n--- {role}: {state}\n{tail}");
        }
        text
    }
}

impl Drop for Swarm {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        for v in 0..VEHICLES {
            if let Ok(scope) = VehicleScope::new(&self.mission, u32::from(v)) {
                let _ = clean_domain(&scope);
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cut {
    /// The network namespace's link goes down.
    LinkDown,
    /// The process is stopped (SIGSTOP).
    Freeze,
}

/// The observer's end: a link and a swarm vehicle that takes what arrives.
struct Observer {
    link: SwarmLink,
    vehicle: SwarmVehicle,
    got: Vec<Inbound>,
}

impl Observer {
    /// Polls for `wait`; feeds messages to the observer's vehicle, returns what arrived.
    fn poll(&mut self, wait: Duration) -> Vec<Inbound> {
        self.got.clear();
        self.link.poll(wait, &mut self.got).unwrap();
        for item in &self.got {
            match item {
                // A stale claim or the like is refused by the vehicle and changes nothing.
                Inbound::Message(m) => {
                    let _ = self.vehicle.receive(m);
                }
                Inbound::Lost(v) => self.vehicle.lose(*v, None),
                Inbound::Joined(_) => {}
            }
        }
        self.got.clone()
    }
}

fn sender(m: &SwarmMessage) -> u16 {
    match m {
        SwarmMessage::Delta(d) => d.vehicle,
        SwarmMessage::Claim(c) => c.vehicle,
        SwarmMessage::Pose { vehicle, .. } => *vehicle,
    }
}

fn vanish(wanted: Cut) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // The domains are cleaned from here at the end: iceoryx2 quiet but for errors.
    scoutflow_transport::init_iceoryx2_logging();
    let tag = std::process::id() % 100_000;
    // Declared before the swarm, so dropped after it: the processes go first.
    let netns = match wanted {
        Cut::LinkDown => {
            let ns = Netns::create(tag);
            if ns.is_none() {
                eprintln!(
                    "this machine refuses network namespaces (ip netns add or the veth pair \
                     failed): vehicle 1 runs on this host and is frozen (SIGSTOP) instead of \
                     having its link cut"
                );
            }
            ns
        }
        Cut::Freeze => None,
    };
    let cut = if netns.is_some() {
        Cut::LinkDown
    } else {
        Cut::Freeze
    };
    let port = free_port();
    let local = format!("tcp/127.0.0.1:{port}");
    let mut listen = vec![local.clone()];
    let remote = match &netns {
        Some(ns) => {
            let e = format!("tcp/{}:{port}", ns.host_ip);
            listen.push(e.clone());
            e
        }
        None => local.clone(),
    };
    let _router = ZenohOptions {
        mode: ZenohMode::Router,
        listen,
        lease_ms: Some(SWARM_LEASE_MS),
        ..ZenohOptions::default()
    }
    .open()
    .unwrap();
    let session = ZenohOptions {
        mode: ZenohMode::Client,
        connect: vec![local.clone()],
        lease_ms: Some(SWARM_LEASE_MS),
        ..ZenohOptions::default()
    }
    .open()
    .unwrap();
    let mission_name = format!(
        "lease{tag}{}",
        if wanted == Cut::LinkDown { "n" } else { "s" }
    );
    let keys = MissionKeys::new(&mission_name).unwrap();
    let map = scoutflow_map::load_map(std::path::Path::new(MAP)).unwrap();
    let mission = MissionConfig::new(map.clone());
    let world = Arc::new(World::new(map.clone(), mission.world));
    let starts: Vec<[f64; 2]> = map
        .starts
        .iter()
        .take(usize::from(OBSERVER) + 1)
        .map(|s| s.position)
        .collect();
    let mut obs = Observer {
        link: SwarmLink::open(&session, &keys, OBSERVER, OBSERVER + 1, &world).unwrap(),
        vehicle: SwarmVehicle::new(
            OBSERVER,
            world.clone(),
            &mission,
            map.room_at(starts[usize::from(OBSERVER)]).unwrap(),
            &starts,
            room_distances(&world),
            LocalPlanner::scripted(mission.limits),
            10,
        )
        .unwrap(),
        got: Vec::new(),
    };

    let mut swarm = Swarm {
        mission: mission_name.clone(),
        children: Vec::new(),
        logs: Vec::new(),
    };
    swarm.spawn("0", &local, None);
    let pid = swarm.spawn(
        &VANISHING.to_string(),
        &remote,
        netns.as_ref().map(|n| n.name.as_str()),
    );
    swarm.spawn("sim", &local, None);

    // Both join, both are heard, and vehicle 1 holds a room.
    let mut joined = [false; VEHICLES as usize];
    let mut heard = [false; VEHICLES as usize];
    let deadline = Instant::now() + Duration::from_secs(60);
    let room = loop {
        for item in obs.poll(Duration::from_millis(20)) {
            match item {
                Inbound::Joined(v) => joined[usize::from(v)] = true,
                Inbound::Message(m) => heard[usize::from(sender(&m))] = true,
                Inbound::Lost(v) => panic!("vehicle {v} lost before the cut{}", swarm.logs()),
            }
        }
        if let Some(room) = obs.vehicle.board().held_by(VANISHING)
            && joined.iter().chain(&heard).all(|b| *b)
        {
            break room;
        }
        assert!(
            Instant::now() < deadline,
            "no start within 60 s: joined {joined:?}, heard {heard:?}, vehicle 1 holds {:?}{}",
            obs.vehicle.board().held_by(VANISHING),
            swarm.logs()
        );
    };

    // The cut.
    let t0 = Instant::now();
    match cut {
        Cut::LinkDown => assert!(netns.as_ref().unwrap().cut(), "could not set the link down"),
        Cut::Freeze => kill(Pid::from_raw(i32::try_from(pid).unwrap()), Signal::SIGSTOP).unwrap(),
    }
    let mut lost_at = None;
    while lost_at.is_none() && t0.elapsed() < GOAL * 3 {
        for item in obs.poll(Duration::from_millis(5)) {
            match item {
                Inbound::Lost(VANISHING) => lost_at = Some(t0.elapsed()),
                Inbound::Lost(v) => panic!("vehicle {v} lost, not vehicle 1{}", swarm.logs()),
                _ => {}
            }
        }
    }
    let Some(took) = lost_at else {
        panic!(
            "vehicle 1 ({cut:?}) not reported lost within {:?}{}",
            GOAL * 3,
            swarm.logs()
        );
    };
    eprintln!(
        "{cut:?}: vehicle 1 (room {room}) reported lost {:.0} ms after the cut (lease {SWARM_LEASE_MS} ms, goal {} ms)",
        took.as_secs_f64() * 1e3,
        GOAL.as_millis()
    );
    assert!(
        took <= GOAL,
        "{cut:?}: lost after {took:?}, more than {GOAL:?}"
    );
    assert!(
        took >= Duration::from_millis(SWARM_LEASE_MS / 3),
        "{cut:?}: lost after only {took:?}: the cut closed the session instead of silencing it"
    );
    let board = obs.vehicle.board();
    assert!(board.is_lost(VANISHING));
    assert_eq!(board.held_by(VANISHING), None);
    assert_ne!(
        board.holder(room),
        Some(VANISHING),
        "room {room} still held"
    );
    assert!(!board.claimants(room).contains(&VANISHING));

    // The rest of the swarm goes on: vehicle 0 is still heard and not lost.
    let mut heard0 = false;
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        for item in obs.poll(Duration::from_millis(20)) {
            match item {
                Inbound::Message(m) if sender(&m) == 0 => heard0 = true,
                Inbound::Lost(0) => panic!("vehicle 0 lost too{}", swarm.logs()),
                _ => {}
            }
        }
    }
    assert!(heard0, "vehicle 0 not heard after the loss{}", swarm.logs());
}

#[test]
fn a_vehicle_whose_link_goes_down_is_lost_within_two_seconds() {
    vanish(Cut::LinkDown);
}

#[test]
fn a_vehicle_whose_host_hangs_is_lost_within_two_seconds() {
    vanish(Cut::Freeze);
}
