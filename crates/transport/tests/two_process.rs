//! Two real processes talking over iceoryx2 and over Zenoh on loopback.
//!
//! The test binary re-executes itself: with `SCOUTFLOW_TRANSPORT_ROLE` set, the `child_role`
//! test runs an echo side instead of doing nothing. Every wait is bounded.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use scoutflow_msg::{BodyVelocity, LocalAction, Pose2};
use scoutflow_transport::probe::{self, ProbeCommand, ProbePose, STOP_SEQ};
use scoutflow_transport::{
    ActionCommand, DropCounter, MissionKeys, MissionPhase, MissionState, OnboardNode, PoseSample,
    StateQueryable, VehicleScope, VehicleWatcher, WirePublisher, WireSubscriber, ZenohOptions,
    clean_domain, declare_alive, leftover_files, query_state,
};

const ROLE: &str = "SCOUTFLOW_TRANSPORT_ROLE";
const MISSION: &str = "SCOUTFLOW_TRANSPORT_MISSION";
const PORT: &str = "SCOUTFLOW_TRANSPORT_PORT";
const IDLE: Duration = Duration::from_secs(20);
const CONNECT: Duration = Duration::from_secs(30);

/// Entry point of the child process; a no-op in a normal test run.
#[test]
fn child_role() {
    let Ok(role) = std::env::var(ROLE) else {
        return;
    };
    scoutflow_transport::init_iceoryx2_logging();
    let mission = std::env::var(MISSION).unwrap();
    let scope = VehicleScope::new(&mission, 1).unwrap();
    let report = match role.as_str() {
        "ipc" => probe::ipc_echo(&scope, IDLE).unwrap(),
        "zenoh" => {
            let port = std::env::var(PORT).unwrap();
            let options = ZenohOptions {
                mode: Default::default(),
                listen: vec![format!("tcp/127.0.0.1:{port}")],
                ..ZenohOptions::default()
            };
            // The vehicle side: liveliness token and mission-state queryable beside the echo.
            let session = options.open().unwrap();
            let keys = MissionKeys::new(&mission).unwrap();
            let _alive = declare_alive(&session, &keys, 1).unwrap();
            let _state =
                StateQueryable::declare(&session, &keys.state(), mission_state(&mission)).unwrap();
            probe::zenoh_echo(&session, &scope, IDLE).unwrap()
        }
        other => panic!("unknown role {other}"),
    };
    println!(
        "probe-result answered={} dropped={}",
        report.answered, report.dropped
    );
}

fn mission_state(mission: &str) -> MissionState {
    MissionState {
        mission: mission.to_string(),
        time_s: 12.5,
        phase: MissionPhase::Running,
        searched: vec![true, false, true, false],
        vehicles: vec![1],
    }
}

fn unique_mission(tag: &str) -> String {
    format!("t{}{tag}", std::process::id())
}

fn spawn(role: &str, mission: &str, port: Option<u16>) -> Child {
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.args(["child_role", "--exact", "--nocapture", "--test-threads=1"])
        .env(ROLE, role)
        .env(MISSION, mission)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if let Some(p) = port {
        cmd.env(PORT, p.to_string());
    }
    cmd.spawn().unwrap()
}

/// Waits at most `timeout` for the child to exit; kills it and fails otherwise.
fn wait_bounded(mut child: Child, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut out = String::new();
            child
                .stdout
                .take()
                .unwrap()
                .read_to_string(&mut out)
                .unwrap();
            assert!(status.success(), "child failed: {out}");
            return out;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("child did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// Sends poses on iceoryx2 until the echo answers, then checks the content of `n` answers.
fn ipc_exchange(node: &OnboardNode, n: u64) {
    let poses = node.publisher::<PoseSample>().unwrap();
    let commands = node.subscriber::<ActionCommand>().unwrap();
    let pose = Pose2::new(2.0, -1.0, 0.5);
    let vel = BodyVelocity::new(0.3, 0.0, 0.0);
    let start = Instant::now();
    let mut seq = 0;
    loop {
        poses.send(PoseSample::new(0.0, 1, seq, pose, vel)).unwrap();
        if let Some(c) = commands.recv_timeout(Duration::from_millis(50)).unwrap() {
            seq = c.pose_seq + 1;
            break;
        }
        assert!(start.elapsed() < CONNECT, "the echo never answered");
        seq += 1;
    }
    while commands
        .recv_timeout(Duration::from_millis(50))
        .unwrap()
        .is_some()
    {}
    for k in 0..n {
        let s = seq + k;
        poses
            .send(PoseSample::new(s as f64, 1, s, pose, vel))
            .unwrap();
        let c = commands
            .recv_timeout(Duration::from_secs(5))
            .unwrap()
            .unwrap();
        assert_eq!((c.pose_seq, c.vehicle_id, c.time_s), (s, 1, s as f64));
        // The echo answers -0.1 per metre: x = 2 -> -0.2, y = -1 -> +0.1.
        let expected = LocalAction {
            dvx_mps: -0.2,
            dvy_mps: 0.1,
            dyaw_rate_radps: 0.0,
        };
        assert_eq!(c.action(), expected);
    }
    poses
        .send(PoseSample::new(0.0, 1, STOP_SEQ, pose, vel))
        .unwrap();
}

#[test]
fn iceoryx2_between_two_processes_leaves_no_files() {
    let mission = unique_mission("ipc");
    let scope = VehicleScope::new(&mission, 1).unwrap();
    let child = spawn("ipc", &mission, None);
    let node = OnboardNode::create(&scope, "test_parent").unwrap();
    ipc_exchange(&node, 5);
    let out = wait_bounded(child, Duration::from_secs(30));
    assert!(out.contains("probe-result answered="), "{out}");
    drop(node);
    let report = clean_domain(&scope).unwrap();
    assert_eq!(report.alive_nodes, 0);
    assert_eq!(
        leftover_files(&scope).unwrap(),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn killed_iceoryx2_node_is_cleaned_up() {
    let mission = unique_mission("kill");
    let scope = VehicleScope::new(&mission, 1).unwrap();
    let mut child = spawn("ipc", &mission, None);
    {
        let node = OnboardNode::create(&scope, "test_parent").unwrap();
        let poses = node.publisher::<PoseSample>().unwrap();
        let commands = node.subscriber::<ActionCommand>().unwrap();
        let start = Instant::now();
        let mut seq = 0;
        while commands
            .recv_timeout(Duration::from_millis(50))
            .unwrap()
            .is_none()
        {
            poses
                .send(PoseSample::new(
                    0.0,
                    1,
                    seq,
                    Pose2::default(),
                    BodyVelocity::default(),
                ))
                .unwrap();
            seq += 1;
            assert!(start.elapsed() < CONNECT, "the echo never answered");
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !leftover_files(&scope).unwrap().is_empty(),
        "a killed node leaves files behind"
    );
    let report = clean_domain(&scope).unwrap();
    assert_eq!(report.alive_nodes, 0);
    assert!(report.dead_nodes_removed >= 1, "{report:?}");
    assert_eq!(
        leftover_files(&scope).unwrap(),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn zenoh_between_two_processes() {
    let mission = unique_mission("zenoh");
    let keys = MissionKeys::new(&mission).unwrap();
    let port = free_port();
    let child = spawn("zenoh", &mission, Some(port));
    let options = ZenohOptions {
        mode: Default::default(),
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..ZenohOptions::default()
    };
    let session = options.open().unwrap();
    let watcher = VehicleWatcher::declare(&session, &keys).unwrap();
    let scope = VehicleScope::new(&mission, 1).unwrap();
    let (pose_key, command_key) = probe::probe_keys(&scope);
    let poses = WirePublisher::<ProbePose>::declare(&session, &pose_key).unwrap();
    let commands = WireSubscriber::<ProbeCommand>::declare(&session, &command_key).unwrap();
    let garbage = session.declare_publisher(pose_key.clone());
    let garbage = zenoh::Wait::wait(garbage).unwrap();

    // The vehicle comes up.
    let presence = watcher.recv_timeout(CONNECT).unwrap().unwrap();
    assert_eq!((presence.vehicle_id, presence.alive), (1, true));

    // Handshake, then a few exchanges with checked content; garbage in between is dropped.
    let pose = Pose2::new(-3.0, 1.0, 0.0);
    let vel = BodyVelocity::default();
    let start = Instant::now();
    let mut seq = 0;
    loop {
        poses
            .send(&ProbePose {
                seq,
                time_s: 0.0,
                pose,
                vel,
            })
            .unwrap();
        if commands
            .recv_timeout(Duration::from_millis(100))
            .unwrap()
            .is_some()
        {
            break;
        }
        assert!(start.elapsed() < CONNECT, "the echo never answered");
        seq += 1;
    }
    while commands
        .recv_timeout(Duration::from_millis(100))
        .unwrap()
        .is_some()
    {}
    zenoh::Wait::wait(garbage.put(vec![0xde, 0xad, 0xbe, 0xef])).unwrap();
    for k in 1..=4 {
        let s = seq + k;
        poses
            .send(&ProbePose {
                seq: s,
                time_s: 0.0,
                pose,
                vel,
            })
            .unwrap();
        let (key, c) = commands
            .recv_timeout(Duration::from_secs(5))
            .unwrap()
            .unwrap();
        assert_eq!(key, command_key);
        assert_eq!(c.pose_seq, s);
        assert_eq!(c.action.dvx_mps, 0.3f32);
        assert_eq!(c.action.dvy_mps, -0.1f32);
    }

    // The mission-state queryable answers.
    let drops = DropCounter::default();
    let state: MissionState = query_state(&session, &keys.state(), Duration::from_secs(5), &drops)
        .unwrap()
        .unwrap();
    assert_eq!(state, mission_state(&mission));

    poses
        .send(&ProbePose {
            seq: STOP_SEQ,
            time_s: 0.0,
            pose,
            vel,
        })
        .unwrap();
    let out = wait_bounded(child, Duration::from_secs(30));
    assert!(out.contains("dropped=1"), "{out}");

    // The vehicle goes away.
    let gone = watcher
        .recv_timeout(Duration::from_secs(10))
        .unwrap()
        .unwrap();
    assert_eq!((gone.vehicle_id, gone.alive), (1, false));
}
