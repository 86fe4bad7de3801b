//! The launched swarm: a simulator process and one process per vehicle, iceoryx2 to the
//! simulator, Zenoh between the vehicles. Kill -9 one vehicle's process mid-mission: the others
//! finish every room, and nothing is left behind.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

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
