//! End-to-end tests of the launched dataflow: `scoutflow launch` on the real graph, real node
//! processes, real iceoryx2 shared memory, real Zenoh on loopback. Each test uses its own mission
//! name (shared-memory domain, Zenoh keys) and router port, so they run side by side.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use scoutflow_transport::{VehicleScope, leftover_files};
use zenoh::Wait;

mod common;
use common::{assert_trace_is_in_process, exe, free_port, report, root, sigkill, text};

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("launch");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `tmp(name)`, emptied: nothing of an earlier run is left in it.
fn fresh_tmp(name: &str) -> PathBuf {
    let dir = tmp(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn mission(tag: &str) -> String {
    format!("{tag}-{}", std::process::id())
}

/// A launch of the default graph with its own mission name and port; `extra` appended.
fn launch(mission: &str, port: u16, extra: &[&str]) -> Command {
    launch_graph("dataflow.yaml", mission, port, extra)
}

/// A launch of `graph` (relative to the repository) with its own mission name and port;
/// `extra` appended.
fn launch_graph(graph: &str, mission: &str, port: u16, extra: &[&str]) -> Command {
    let mut c = Command::new(exe());
    c.current_dir(root())
        .args(["launch", graph, "--mission", mission, "--listen"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .args(["--health-every", "0"])
        .args(extra);
    c
}

/// Every process whose command line carries `--mission <mission>`.
fn processes_of(mission: &str) -> Vec<(u32, String)> {
    let needle = format!("--mission\0{mission}\0");
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() {
            continue;
        }
        let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).to_string();
        if cmd.contains(&needle) {
            out.push((pid, cmd.replace('\0', " ")));
        }
    }
    out
}

fn assert_nothing_left(mission: &str) {
    scoutflow_transport::init_iceoryx2_logging();
    // A process that was just reaped may linger in /proc for a moment.
    let deadline = Instant::now() + Duration::from_secs(3);
    loop {
        let left = processes_of(mission);
        if left.is_empty() {
            break;
        }
        assert!(Instant::now() < deadline, "processes left: {left:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    let files = leftover_files(&VehicleScope::new(mission, 0).unwrap()).unwrap();
    assert!(files.is_empty(), "shared-memory files left: {files:?}");
}

/// Spawns `cmd` with its stdout and stderr merged into a channel of lines.
fn spawn_lines(cmd: &mut Command) -> (Child, mpsc::Receiver<String>) {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let out = child.stdout.take().unwrap();
    let err = child.stderr.take().unwrap();
    let tx2 = tx.clone();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx2.send(l);
        }
    });
    (child, rx)
}

/// Waits for a line containing `needle`, keeping every line seen in `seen`.
fn wait_for(rx: &mpsc::Receiver<String>, needle: &str, timeout: Duration, seen: &mut Vec<String>) {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
            let hit = l.contains(needle);
            seen.push(l);
            if hit {
                return;
            }
        }
    }
    panic!(
        "no line with {needle:?} within {timeout:?}:\n{}",
        seen.join("\n")
    );
}

/// Every line still to come from an exited process (until its output closes).
fn drain(rx: &mpsc::Receiver<String>) -> Vec<String> {
    let mut out = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(l) => out.push(l),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    out
}

fn wait_exit(child: &mut Child, timeout: Duration) -> ExitStatus {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            panic!("process did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn launched_lockstep_mission_matches_the_in_process_trace_and_leaves_nothing() {
    let m = mission("trace");
    let launched = tmp("launched-noisy.jsonl");
    let inproc = tmp("inproc-noisy.jsonl");
    let out = launch(
        &m,
        free_port(),
        &[
            "--pose",
            "noisy",
            "--seed",
            "5",
            "--trace",
            launched.to_str().unwrap(),
            "--json",
        ],
    )
    .output()
    .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let r = report(&out);
    assert_eq!(r["summary"]["completed"], true, "{r}");
    assert_eq!(r["summary"]["collisions"], 0, "{r}");
    assert_eq!(r["exit_code"], 0);
    assert!(r["leftover_files"].as_array().unwrap().is_empty(), "{r}");
    for node in r["nodes"].as_array().unwrap() {
        assert!(node["peak_rss_kib"].as_u64().unwrap() > 1000, "{node}");
    }
    assert!(r["loop_stats"]["ticks"].as_u64().unwrap() > 1000, "{r}");
    let all = text(&out);
    assert!(all.contains("[ground-station] uav0 joined"), "{all}");
    assert!(all.contains("room 3 searched"), "{all}");
    assert_nothing_left(&m);

    let lines = assert_trace_is_in_process("maps/case3-four-rooms.yaml", 5, &launched, &inproc);
    assert!(lines > 2000, "a short trace: {lines} lines");
}

/// The vehicle's four nodes as one process group (tests/graphs/onboard-group.yaml): one
/// process, the loop's edges in memory, the same trace as the in-process runner.
#[test]
fn a_process_group_flies_the_same_mission_in_one_process() {
    let m = mission("group");
    let launched = tmp("grouped-noisy.jsonl");
    let inproc = tmp("grouped-inproc-noisy.jsonl");
    let out = launch_graph(
        "tests/graphs/onboard-group.yaml",
        &m,
        free_port(),
        &[
            "--pose",
            "noisy",
            "--seed",
            "6",
            "--trace",
            launched.to_str().unwrap(),
            "--json",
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
    assert_eq!(ids, ["onboard", "global-planner", "ground-station"], "{r}");
    assert!(r["loop_stats"]["ticks"].as_u64().unwrap() > 1000, "{r}");
    assert_nothing_left(&m);
    assert_trace_is_in_process("maps/case3-four-rooms.yaml", 6, &launched, &inproc);
}

#[test]
fn sigterm_mid_mission_stops_every_node_and_a_remote_ground_station_sees_it() {
    let m = mission("term");
    let port = free_port();
    let (mut child, rx) = spawn_lines(&mut launch(&m, port, &["--clock", "realtime"]));
    let mut seen = Vec::new();
    wait_for(
        &rx,
        "[ground-station] uav0 joined",
        Duration::from_secs(60),
        &mut seen,
    );
    // A second ground station joins from outside the graph, over the network.
    let (mut gs, gs_rx) = spawn_lines(
        Command::new(exe())
            .args(["ground-station", "--mission", &m, "--print-every", "1"])
            .args(["--duration", "30", "--connect"])
            .arg(format!("tcp/127.0.0.1:{port}")),
    );
    let mut gs_seen = Vec::new();
    wait_for(&gs_rx, "uav0 joined", Duration::from_secs(30), &mut gs_seen);
    wait_for(&gs_rx, "room 0", Duration::from_secs(30), &mut gs_seen);
    // The launcher, its six nodes, and the remote ground station.
    assert_eq!(processes_of(&m).len(), 8, "{:?}", processes_of(&m));
    // `scoutflow topic` sees the vehicle's status key and its liveliness token, and decodes a
    // status (its frames name their type).
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let list = Command::new(exe())
        .args([
            "topic",
            "list",
            "--mission",
            &m,
            "--for",
            "2.5",
            "--connect",
            &endpoint,
        ])
        .output()
        .unwrap();
    let list = text(&list);
    let status_key = format!("scoutflow/{m}/uav/0/status");
    assert!(
        list.lines()
            .any(|l| l.starts_with(&status_key) && l.contains("VehicleStatus")),
        "{list}"
    );
    assert!(
        list.contains(&format!("scoutflow/{m}/uav/0/alive")),
        "{list}"
    );
    let echo = Command::new(exe())
        .args([
            "topic",
            "echo",
            "uav/0/status",
            "--mission",
            &m,
            "--count",
            "1",
        ])
        .args(["--for", "5", "--connect", &endpoint])
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&echo.stdout);
    let v: serde_json::Value =
        serde_json::from_str(line.trim()).unwrap_or_else(|e| panic!("{e}: {line}"));
    assert_eq!(v["type"], "VehicleStatus");
    assert_eq!(v["message"]["vehicle_id"], 0);
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .unwrap();
    let status = wait_exit(&mut child, Duration::from_secs(20));
    assert_eq!(status.code(), Some(130));
    wait_for(&gs_rx, "uav0 left", Duration::from_secs(20), &mut gs_seen);
    let _ = gs.kill();
    let _ = gs.wait();
    seen.extend(drain(&rx));
    let all = seen.join("\n");
    assert!(all.contains("launch: stop requested"), "{all}");
    assert_nothing_left(&m);
}

/// Finds the pid of node `node` of mission `m`, polling.
/// The bytes of whole entries in a journal (each a u16 length and its body; a zero length is
/// the zeroed room the file grows into).
fn journal_used(path: &Path) -> u64 {
    let bytes = std::fs::read(path).unwrap_or_default();
    let mut at = 0usize;
    while let Some(len) = bytes.get(at..at + 2) {
        let n = usize::from(u16::from_le_bytes([len[0], len[1]]));
        if n == 0 || at + 2 + n > bytes.len() {
            break;
        }
        at += 2 + n;
    }
    at as u64
}

/// Waits until the map manager's journal in `run_dir` holds `bytes` of entries (it appends
/// each tick's pose, about 63 bytes): the mission is ticking.
fn wait_journal(run_dir: &Path, bytes: u64) {
    let path = run_dir.join("journal").join("map-manager.bin");
    let deadline = Instant::now() + Duration::from_secs(60);
    while journal_used(&path) < bytes {
        assert!(
            Instant::now() < deadline,
            "the mission never ticked ({})",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn pid_of(m: &str, node: &str) -> u32 {
    let deadline = Instant::now() + Duration::from_secs(30);
    let needle = format!("--node {node} ");
    loop {
        if let Some((pid, _)) = processes_of(m)
            .into_iter()
            .find(|(_, c)| c.contains(&needle))
        {
            return pid;
        }
        assert!(Instant::now() < deadline, "node {node} never started");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_killed_global_planner_is_restarted_and_the_mission_completes() {
    let m = mission("restart");
    let run_dir = fresh_tmp("restart-run");
    let (mut child, rx) = spawn_lines(&mut launch(
        &m,
        free_port(),
        &["--json", "--run-dir", run_dir.to_str().unwrap()],
    ));
    let pid = pid_of(&m, "global-planner");
    sigkill(pid);
    let status = wait_exit(&mut child, Duration::from_secs(120));
    let lines = drain(&rx);
    let all = lines.join("\n");
    assert_eq!(status.code(), Some(0), "{all}");
    assert!(
        all.contains("node global-planner ended with signal SIGKILL")
            && all.contains("restarting (1/3)"),
        "{all}"
    );
    let r: serde_json::Value = lines
        .iter()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap();
    assert_eq!(r["summary"]["completed"], true);
    let gp = r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["id"] == "global-planner")
        .unwrap();
    assert_eq!(gp["restarts"], 1);
    // Its log holds both starts, and `scoutflow logs` reads it and the merged logs.
    let log = Command::new(exe())
        .args(["logs", run_dir.to_str().unwrap(), "global-planner"])
        .output()
        .unwrap();
    let log = text(&log);
    assert!(log.contains("launch started (pid"), "{log}");
    assert!(
        log.contains("launch restarted (pid") && log.contains("restart 1 of 3"),
        "{log}"
    );
    assert!(log.contains("err ") && log.contains("plan "), "{log}");
    let all = Command::new(exe())
        .args(["logs", run_dir.to_str().unwrap()])
        .output()
        .unwrap();
    let all = text(&all);
    for node in [
        "simulator",
        "map-manager",
        "global-planner",
        "ground-station",
    ] {
        assert!(
            all.contains(&format!("[{node}] launch started")),
            "{node}: {all}"
        );
    }
    let stamps: Vec<f64> = all
        .lines()
        .filter_map(|l| l.split_whitespace().next()?.parse().ok())
        .collect();
    assert!(
        stamps.windows(2).all(|w| w[0] <= w[1]),
        "merged in time order"
    );
    let last = Command::new(exe())
        .args([
            "logs",
            run_dir.to_str().unwrap(),
            "global-planner",
            "--tail",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&last.stdout).lines().count(), 1);
    assert_nothing_left(&m);
}

#[test]
fn a_killed_clock_source_without_a_restart_policy_fails_the_launch() {
    let m = mission("norestart");
    // tests/graphs/realtime.yaml: the demo in realtime, its simulator `restart: never`.
    let (mut child, rx) = spawn_lines(&mut launch_graph(
        "tests/graphs/realtime.yaml",
        &m,
        free_port(),
        &[],
    ));
    let pid = pid_of(&m, "simulator");
    std::thread::sleep(Duration::from_millis(500));
    sigkill(pid);
    let status = wait_exit(&mut child, Duration::from_secs(30));
    let all = drain(&rx).join("\n");
    assert_eq!(status.code(), Some(1), "{all}");
    assert!(
        all.contains("launch: simulator ended with signal SIGKILL"),
        "{all}"
    );
    assert_nothing_left(&m);
}

#[test]
fn bad_graphs_are_refused_naming_the_line_before_anything_starts() {
    for fixture in [
        "unknown-crate",
        "dangling-input",
        "cycle-no-clock",
        "missing-binary",
        "type-mismatch",
    ] {
        let path = format!("tests/graphs/broken/{fixture}.yaml");
        let expect = std::fs::read_to_string(root().join(&path)).unwrap();
        let expect = expect
            .lines()
            .next()
            .unwrap()
            .trim_start_matches("# expect: ");
        let (line, words) = expect.split_once(": ").unwrap();
        let m = mission(&format!("bad-{}", &fixture[..4]));
        let out = Command::new(exe())
            .current_dir(root())
            .args(["launch", &path, "--mission", &m, "--listen"])
            .arg(format!("tcp/127.0.0.1:{}", free_port()))
            .output()
            .unwrap();
        let all = text(&out);
        assert_eq!(out.status.code(), Some(1), "{fixture}: {all}");
        assert!(
            all.contains(&format!("{fixture}.yaml:{line}: ")) && all.contains(words),
            "{fixture}: expected line {line} and {words:?} in\n{all}"
        );
        assert!(!all.contains("launch: mission"), "{fixture} started: {all}");
        assert!(processes_of(&m).is_empty());
    }
}

#[test]
fn garbage_on_the_zenoh_keys_is_dropped_counted_and_the_mission_completes() {
    let m = mission("garbage");
    let port = free_port();
    let (mut child, rx) = spawn_lines(&mut launch(&m, port, &[]));
    // The router is up once the nodes start.
    let mut seen = Vec::new();
    wait_for(&rx, "following mission", Duration::from_secs(60), &mut seen);
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"").unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    config
        .insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let keys = [
        format!("scoutflow/{m}/node/map-manager/global"),
        format!("scoutflow/{m}/node/global-planner/plan"),
        format!("scoutflow/{m}/uav/0/status"),
    ];
    // Garbage of every kind: random bytes, a wrong version, a wrong kind, a truncated frame.
    let frames: Vec<Vec<u8>> = vec![
        vec![0xde, 0xad, 0xbe, 0xef],
        vec![9, 21, 1, 2, 3],
        vec![1, 99, 0, 0],
        vec![1, 21, 5],
        Vec::new(),
    ];
    let mut sent = 0;
    let status = loop {
        for k in &keys {
            for f in &frames {
                session.put(k.clone(), f.clone()).wait().unwrap();
                sent += 1;
            }
        }
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    seen.extend(drain(&rx));
    let all = seen.join("\n");
    assert_eq!(status.code(), Some(0), "sent {sent} bad frames; {all}");
    assert!(
        all.contains("[global-planner]") && all.contains("dropped"),
        "{all}"
    );
    assert!(
        all.lines()
            .any(|l| l.starts_with("[map-manager]") && l.contains("dropped")),
        "{all}"
    );
    assert!(
        all.lines()
            .any(|l| l.starts_with("[ground-station]") && l.contains("dropped")),
        "{all}"
    );
    assert!(all.contains("completed in"), "{all}");
    assert_nothing_left(&m);
}

#[test]
fn a_mission_that_runs_out_of_time_exits_2_and_says_so() {
    let m = mission("timeout");
    let out = launch(&m, free_port(), &["--time-limit", "20", "--json"])
        .output()
        .unwrap();
    let all = text(&out);
    assert_eq!(out.status.code(), Some(2), "{all}");
    let r = report(&out);
    assert_eq!(r["summary"]["completed"], false);
    assert_eq!(r["summary"]["sim_time_s"].as_f64().unwrap(), 20.0, "{r}");
    assert_eq!(r["summary"]["outcome"], "time-limit", "{r}");
    assert!(
        all.contains("NOT completed (time-limit) in 20.0 s"),
        "{all}"
    );
    assert_nothing_left(&m);
}

#[test]
fn learned_policies_fly_the_launched_graph() {
    let m = mission("learned");
    let out = launch_graph("tests/graphs/learned.yaml", &m, free_port(), &["--json"])
        .output()
        .unwrap();
    let all = text(&out);
    assert_eq!(out.status.code(), Some(0), "{all}");
    assert!(all.contains("global planner: policy"), "{all}");
    assert!(
        all.contains("local planner: search-iris-dart (collision prevention on)"),
        "{all}"
    );
    let r = report(&out);
    assert_eq!(r["summary"]["completed"], true);
    assert_eq!(r["summary"]["collisions"], 0);
    assert_eq!(r["summary"]["global_planner"], "policy:global-4room");
    // The whole stack as flown: the guard is named, as is every policy.
    assert_eq!(r["summary"]["planner"], "search-iris-dart+guard");
    let stack = r["summary"]["stack"].as_str().unwrap();
    assert!(
        stack.contains("empty=search-iris-dart")
            && stack.contains("guard")
            && stack.contains("global=policy:global-4room"),
        "{stack}"
    );
    assert_eq!(r["summary"]["inference_errors"], 0);
    assert_nothing_left(&m);
}

/// Issue 18, "no silent stall", with the learned global planner in the launched graph: room r3
/// of the four rooms (both its doors 0.7 m, refused by `check-map` and flown with
/// `--allow-unreachable`) is given up at once by name, the policy plans over the other three,
/// and the mission ends as partial, naming r3 and why, on the tick the last reachable room is
/// searched.
#[test]
fn the_learned_global_planner_flies_the_reachable_rooms_and_the_mission_ends_partial() {
    let map = std::fs::read_to_string(root().join("maps/case3-four-rooms.yaml"))
        .unwrap()
        .replace(
            "center: [15, 10], width_m: 1.5",
            "center: [15, 10], width_m: 0.7",
        )
        .replace(
            "center: [10, 5], width_m: 1.5",
            "center: [10, 5], width_m: 0.7",
        );
    let path = tmp("four-rooms-r3-closed.yaml");
    std::fs::write(&path, map).unwrap();
    let m = mission("partial");
    let trace = tmp("partial-trace.jsonl");
    let out = launch_graph("tests/graphs/learned.yaml", &m, free_port(), &["--json"])
        .arg("--map")
        .arg(&path)
        .arg("--allow-unreachable")
        .arg("--trace")
        .arg(&trace)
        .output()
        .unwrap();
    let all = text(&out);
    assert_eq!(out.status.code(), Some(2), "{all}");
    assert!(all.contains("global planner: policy"), "{all}");
    assert!(
        all.contains("PARTIAL, left r3 (no path with 0.40 m clearance reaches it)"),
        "{all}"
    );
    let r = report(&out);
    let s = &r["summary"];
    assert_eq!(s["outcome"], "partial", "{r}");
    assert_eq!(s["global_planner"], "policy:global-4room");
    assert_eq!(s["left"][0]["id"], "r3", "{r}");
    assert_eq!(s["left"][0]["reason"]["kind"], "no-path", "{r}");
    for room in 0..3 {
        assert_eq!(s["rooms"][room]["searched"], true, "{r}");
    }
    let last = (0..3)
        .map(|i| s["rooms"][i]["searched_at_s"].as_f64().unwrap())
        .fold(0.0, f64::max);
    let end = s["sim_time_s"].as_f64().unwrap();
    println!(
        "learned global planner: last reachable room searched at {last:.1} s; ended {:.2} s later",
        end - last
    );
    assert!(end - last <= 5.0, "{r}");
    let text = std::fs::read_to_string(&trace).unwrap();
    assert!(
        text.lines().any(|l| l.contains(
            r#""what":"stuck","room":3,"reason":"no path with 0.40 m clearance reaches it""#
        )),
        "{text:.2000}"
    );
    assert_nothing_left(&m);
}

#[test]
fn killed_on_board_planner_and_control_are_restarted_in_lockstep_and_the_mission_completes() {
    // floor-12 in lockstep lasts about 6 s of wall time: long enough to kill two nodes in it.
    let m = mission("onboard-restart");
    let run_dir = fresh_tmp("onboard-restart-run");
    let (mut child, rx) = spawn_lines(&mut launch(
        &m,
        free_port(),
        &[
            "--map",
            "maps/floor-12.yaml",
            "--run-dir",
            run_dir.to_str().unwrap(),
            "--json",
        ],
    ));
    let mut seen = Vec::new();
    wait_journal(&run_dir, 20_000);
    for node in ["local-planner", "low-level-control"] {
        let pid = pid_of(&m, node);
        sigkill(pid);
        wait_for(
            &rx,
            &format!("node {node} ended with signal SIGKILL"),
            Duration::from_secs(20),
            &mut seen,
        );
        // The new process is up (a new pid) before the next kill.
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        while processes_of(&m)
            .iter()
            .all(|(p, c)| *p == pid || !c.contains(&format!("--node {node}")))
        {
            assert!(
                std::time::Instant::now() < deadline,
                "{node} did not come back"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let status = wait_exit(&mut child, Duration::from_secs(120));
    seen.extend(drain(&rx));
    let all = seen.join("\n");
    assert_eq!(status.code(), Some(0), "{all}");
    assert!(all.contains("sending its pose again"), "{all}");
    let r: serde_json::Value = seen
        .iter()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap();
    assert_eq!(r["summary"]["completed"], true, "{r}");
    assert_eq!(r["summary"]["collisions"], 0, "{r}");
    for node in ["local-planner", "low-level-control"] {
        let n = r["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["id"] == node)
            .unwrap();
        assert_eq!(n["restarts"], 1, "{node}: {r}");
    }
    assert_nothing_left(&m);
}

#[test]
fn a_killed_map_manager_replays_its_journal_and_the_trace_is_the_uninterrupted_one() {
    let m = mission("mm-restart");
    let run_dir = fresh_tmp("mm-restart-run");
    let launched = tmp("mm-restart.jsonl");
    let inproc = tmp("mm-restart-inproc.jsonl");
    let (mut child, rx) = spawn_lines(&mut launch(
        &m,
        free_port(),
        &[
            "--map",
            "maps/floor-12.yaml",
            "--pose",
            "noisy",
            "--seed",
            "9",
            "--trace",
            launched.to_str().unwrap(),
            "--run-dir",
            run_dir.to_str().unwrap(),
            "--json",
        ],
    ));
    let mut seen = Vec::new();
    // About 1000 ticks in (50 simulated seconds), mid-search.
    wait_journal(&run_dir, 63_000);
    let pid = pid_of(&m, "map-manager");
    sigkill(pid);
    let status = wait_exit(&mut child, Duration::from_secs(120));
    seen.extend(drain(&rx));
    let all = seen.join("\n");
    assert_eq!(status.code(), Some(0), "{all}");
    assert!(
        all.contains("node map-manager ended with signal SIGKILL"),
        "{all}"
    );
    assert!(all.contains("replaying"), "{all}");
    let r: serde_json::Value = seen
        .iter()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap();
    assert_eq!(r["summary"]["completed"], true, "{r}");
    let mm = r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["id"] == "map-manager")
        .unwrap();
    assert_eq!(mm["restarts"], 1, "{r}");
    assert_nothing_left(&m);
    assert_trace_is_in_process("maps/floor-12.yaml", 9, &launched, &inproc);
}

#[test]
fn a_killed_simulator_replays_its_journal_and_the_trace_is_the_uninterrupted_one() {
    let m = mission("sim-restart");
    let run_dir = fresh_tmp("sim-restart-run");
    let launched = tmp("sim-restart.jsonl");
    let inproc = tmp("sim-restart-inproc.jsonl");
    let (mut child, rx) = spawn_lines(&mut launch(
        &m,
        free_port(),
        &[
            "--map",
            "maps/floor-12.yaml",
            "--pose",
            "noisy",
            "--seed",
            "5",
            "--trace",
            launched.to_str().unwrap(),
            "--run-dir",
            run_dir.to_str().unwrap(),
            "--json",
        ],
    ));
    let mut seen = Vec::new();
    // About 800 ticks in (40 simulated seconds): the clock source dies mid-mission.
    wait_journal(&run_dir, 50_000);
    let pid = pid_of(&m, "simulator");
    sigkill(pid);
    let status = wait_exit(&mut child, Duration::from_secs(120));
    seen.extend(drain(&rx));
    let all = seen.join("\n");
    assert_eq!(status.code(), Some(0), "{all}");
    assert!(
        all.contains("node simulator ended with signal SIGKILL"),
        "{all}"
    );
    let r: serde_json::Value = seen
        .iter()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap();
    assert_eq!(r["summary"]["completed"], true, "{r}");
    let sim = r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["id"] == "simulator")
        .unwrap();
    assert_eq!(sim["restarts"], 1, "{r}");
    let log = std::fs::read_to_string(run_dir.join("logs").join("simulator.log")).unwrap();
    assert!(log.contains("replaying"), "{log}");
    assert!(log.contains("recovered to tick"), "{log}");
    assert_nothing_left(&m);
    // The world, its record and the trace as if nothing had happened.
    assert_trace_is_in_process("maps/floor-12.yaml", 5, &launched, &inproc);
}

/// Waits until node `node` of mission `m` runs in a process other than `old`.
fn wait_new_process(m: &str, node: &str, old: u32) -> u32 {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        if let Some((p, _)) = processes_of(m)
            .into_iter()
            .find(|(p, c)| *p != old && c.contains(&format!("--node {node} ")))
        {
            return p;
        }
        assert!(Instant::now() < deadline, "{node} did not come back");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn in_realtime_every_node_killed_in_turn_is_restarted_and_the_mission_completes() {
    // Two 5 m rooms: about half a minute of realtime mission, a kill every two seconds in it.
    let m = mission("rt-kills");
    let run_dir = fresh_tmp("rt-kills-run");
    let (mut child, rx) = spawn_lines(&mut launch(
        &m,
        free_port(),
        &[
            "--clock",
            "realtime",
            "--map",
            "tests/graphs/maps/two-small-rooms.yaml",
            "--run-dir",
            run_dir.to_str().unwrap(),
            "--json",
        ],
    ));
    let mut seen = Vec::new();
    // About 3 s in (60 ticks of poses in the map manager's journal).
    wait_journal(&run_dir, 60 * 60);
    let nodes = [
        "map-manager",
        "local-planner",
        "low-level-control",
        "global-planner",
        "ground-station",
        "simulator",
    ];
    for node in nodes {
        let pid = pid_of(&m, node);
        let killed = Instant::now();
        sigkill(pid);
        wait_for(
            &rx,
            &format!("node {node} ended with signal SIGKILL"),
            Duration::from_secs(20),
            &mut seen,
        );
        wait_new_process(&m, node, pid);
        println!(
            "{node}: killed, a new process up {:.2} s later",
            killed.elapsed().as_secs_f64()
        );
        std::thread::sleep(Duration::from_millis(1500));
    }
    let status = wait_exit(&mut child, Duration::from_secs(180));
    seen.extend(drain(&rx));
    let all = seen.join("\n");
    assert_eq!(status.code(), Some(0), "{all}");
    let r: serde_json::Value = seen
        .iter()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap();
    assert_eq!(r["summary"]["completed"], true, "{r}");
    assert_eq!(r["summary"]["collisions"], 0, "{r}");
    for node in nodes {
        let n = r["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["id"] == node)
            .unwrap();
        assert_eq!(n["restarts"], 1, "{node}: {r}");
    }
    let log = |node: &str| {
        std::fs::read_to_string(run_dir.join("logs").join(format!("{node}.log"))).unwrap()
    };
    // The stateful nodes came back where they were.
    for node in ["map-manager", "simulator"] {
        let l = log(node);
        assert!(l.contains("recovered to tick"), "{node}: {l}");
        for line in l.lines().filter(|l| l.contains("recovered to tick")) {
            println!("{node}: {line}");
        }
    }
    println!("{}", r["summary"]);
    assert_nothing_left(&m);
}
