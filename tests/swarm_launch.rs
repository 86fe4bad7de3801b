//! The launched swarm: a simulator process and one process per vehicle, iceoryx2 to the
//! simulator, Zenoh between the vehicles. Kill -9 one vehicle's process mid-mission: the others
//! finish every room, and nothing is left behind.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

mod common;
use common::http_get;

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
}

#[test]
fn four_vehicle_processes_finish_the_four_rooms_after_one_is_killed() {
    let mission = format!("swl{}", std::process::id());
    let out = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "swarm",
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "4",
            "--noisy",
            "--seed",
            "3",
            "--speed",
            "10",
            "--time-limit",
            "400",
            "--kill",
            "1@20",
            "--json",
            "--mission",
            &mission,
            "--listen",
            &free_endpoint(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("killed vehicle 1 (SIGKILL)"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    assert_eq!(report["completed"], true, "{report}");
    assert_eq!(report["collisions"], 0, "{report}");
    let status: Vec<&str> = report["status"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(status, vec!["flying", "landed", "flying", "flying"]);
    assert_eq!(report["refused"], 0);
    // No shared-memory file of the mission is left.
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(&mission))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// Lines of a child's stdout, through a channel.
fn lines_of(child: &mut std::process::Child) -> std::sync::mpsc::Receiver<String> {
    use std::io::BufRead;
    let out = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// The first number after `prefix` in a line, for lines that start with it.
fn number_after(line: &str, prefix: &str) -> Option<usize> {
    let rest = line.strip_prefix(prefix)?;
    rest.split(|c: char| !c.is_ascii_digit())
        .find(|t| !t.is_empty())?
        .parse()
        .ok()
}

#[test]
fn a_killed_ground_station_gets_the_whole_map_back_from_the_vehicles() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let mission = format!("gsk{}", std::process::id());
    let endpoint = free_endpoint();
    let exe = env!("CARGO_BIN_EXE_scoutflow");
    let mut swarm = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "swarm",
            "--vehicles",
            "3",
            "--speed",
            "3",
            "--time-limit",
            "200",
            "--mission",
            &mission,
            "--listen",
            &endpoint,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let station = || {
        Command::new(exe)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "ground-station",
                "--connect",
                &endpoint,
                "--mission",
                &mission,
                "--map",
                "maps/case3-four-rooms.yaml",
                "--vehicles",
                "3",
                "--duration",
                "30",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    // The router comes up with the launcher; a client that finds none gives up at once.
    std::thread::sleep(Duration::from_secs(2));
    // The first station follows the map until it holds a good part of it, then dies (SIGKILL).
    let mut first = station();
    let rx = lines_of(&mut first);
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut held = 0;
    while held < 150 {
        assert!(
            Instant::now() < deadline,
            "the first station held {held} cells"
        );
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(200))
            && let Some(n) = number_after(&l, "merged map: ")
        {
            held = held.max(n);
        }
    }
    first.kill().unwrap();
    first.wait().unwrap();
    // A new station gets at least as much back at once from the vehicles' map queryables.
    let mut second = station();
    let rx = lines_of(&mut second);
    let deadline = Instant::now() + Duration::from_secs(20);
    let recovered = loop {
        assert!(
            Instant::now() < deadline,
            "the new station recovered nothing"
        );
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(200))
            && l.starts_with("merged map: recovered")
            && let Some(all) = l.rsplit(", ").next().and_then(|t| number_after(t, ""))
        {
            break all;
        }
    };
    second.kill().unwrap();
    second.wait().unwrap();
    let pid = nix::unistd::Pid::from_raw(i32::try_from(swarm.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    swarm.wait().unwrap();
    assert!(
        recovered >= held,
        "the restarted station recovered {recovered} cells, the killed one held {held}"
    );
}

/// One HTTP GET, the whole answer.
#[test]
fn the_ground_station_serves_the_swarm_as_json_and_a_live_page() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let mission = format!("gsh{}", std::process::id());
    let endpoint = free_endpoint();
    let http = free_endpoint().replace("tcp/", "");
    let exe = env!("CARGO_BIN_EXE_scoutflow");
    let mut swarm = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "swarm",
            "--vehicles",
            "3",
            "--speed",
            "3",
            "--time-limit",
            "200",
            "--mission",
            &mission,
            "--listen",
            &endpoint,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let mut gs = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "ground-station",
            "--connect",
            &endpoint,
            "--mission",
            &mission,
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "3",
            "--http",
            &http,
            "--duration",
            "30",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The JSON status fills in: three live vehicles with poses, and cells in the merged map.
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        assert!(Instant::now() < deadline, "no full status within 20 s");
        std::thread::sleep(Duration::from_millis(200));
        let Some(answer) = http_get(&http, "/status") else {
            continue;
        };
        let Some((_, body)) = answer.split_once("\r\n\r\n") else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(body) else {
            continue;
        };
        let ready = v["vehicles"].as_array().is_some_and(|vs| {
            vs.len() == 3
                && vs
                    .iter()
                    .all(|x| x["alive"] == true && x["status"].is_object())
        }) && v["merged_cells"].as_u64().is_some_and(|c| c > 0);
        if ready {
            break v;
        }
    };
    assert_eq!(status["mission"], mission.as_str());
    for v in status["vehicles"].as_array().unwrap() {
        assert!(v["status"]["pose"]["x_m"].is_number(), "{v}");
        assert!(
            v["status"]["rooms"]
                .as_array()
                .is_some_and(|r| r.len() == 4),
            "{v}"
        );
    }
    let page = http_get(&http, "/").unwrap();
    assert!(page.starts_with("HTTP/1.1 200 OK") && page.contains("new EventSource("));
    gs.kill().unwrap();
    gs.wait().unwrap();
    let pid = nix::unistd::Pid::from_raw(i32::try_from(swarm.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    swarm.wait().unwrap();
}

/// The processes whose parent is `pid` (from /proc).
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: the command name may hold spaces, so split after ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push(child);
        }
    }
    out
}

// A launcher killed with SIGKILL cannot stop its children: each swarm node watches its parent
// and stops by itself once it is gone, so no vehicle flies on without its swarm.
#[test]
fn the_nodes_of_a_swarm_killed_with_sigkill_stop_by_themselves() {
    let mission = format!("swo{}", std::process::id());
    let mut swarm = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["swarm", "--vehicles", "2", "--hold", "--mission", &mission])
        .args(["--listen", &free_endpoint()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    let nodes = loop {
        let nodes = children_of(swarm.id());
        if nodes.len() == 3 {
            break nodes;
        }
        assert!(
            started.elapsed() < std::time::Duration::from_secs(20),
            "the swarm never started its simulator and 2 vehicles: {nodes:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    std::thread::sleep(std::time::Duration::from_secs(1));
    swarm.kill().unwrap();
    swarm.wait().unwrap();
    let killed = std::time::Instant::now();
    let alive = |p: &u32| {
        std::fs::read_to_string(format!("/proc/{p}/stat")).is_ok_and(|s| {
            !s.rsplit_once(')')
                .is_some_and(|(_, r)| r.trim_start().starts_with('Z'))
        })
    };
    while nodes.iter().any(alive) {
        if killed.elapsed() > std::time::Duration::from_secs(10) {
            let left: Vec<_> = nodes.iter().copied().filter(alive).collect();
            for p in &left {
                let _ = Command::new("kill").args(["-9", &p.to_string()]).status();
            }
            panic!("swarm nodes {left:?} still run 10 s after their launcher was killed");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    eprintln!(
        "orphaned swarm nodes stopped {:?} after the launcher's SIGKILL",
        killed.elapsed()
    );
}
