//! `scoutflow run --foxglove`: a mission live over Foxglove's WebSocket protocol, received by a
//! WebSocket client that speaks the protocol from its specification (foxglove/ws-protocol):
//! the `foxglove.sdk.v1` subprotocol (the SDK's name for ws-protocol v1, inline schemas), `serverInfo` and `advertise`, `subscribe`, binary
//! message data frames (opcode 1, subscription id, timestamp, payload).
// Helpers outside `#[test]` functions are test code too; clippy.toml only covers `#[test]` bodies.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use base64::Engine as _;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;

mod common;

struct Mission(Child);

impl Drop for Mission {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts a paced mission with a live view on a free loopback port; its port and stderr lines.
fn start(args: &[&str]) -> (Mission, u16, mpsc::Receiver<String>) {
    let mut mission = Mission(
        Command::new(env!("CARGO_BIN_EXE_scoutflow"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the scoutflow binary runs"),
    );
    let stderr = mission.0.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("the run says where it serves Foxglove");
        // `run` says it itself; a launch relays its ground-station node's line, prefixed.
        if let Some((_, url)) = line.split_once("foxglove: serving ws://127.0.0.1:") {
            return (mission, url.trim().parse().unwrap(), rx);
        }
    }
}

fn connect(port: u16) -> tungstenite::WebSocket<TcpStream> {
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let (ws, resp) = tungstenite::client(req, stream).unwrap();
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1")
    );
    ws
}

#[test]
fn a_websocket_client_subscribes_to_a_live_mission_and_receives_its_messages() {
    let (mut mission, port, _stderr) = start(&[
        "run",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--noisy",
        "--time-limit",
        "30",
        "--speed",
        "5",
        "--foxglove",
        "127.0.0.1:0",
        "--json",
    ]);
    let mut ws = connect(port);
    // serverInfo, then the channels advertised.
    let mut channels: HashMap<String, Value> = HashMap::new();
    let mut server_name = None;
    while channels.is_empty() {
        let tungstenite::Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(text.as_str()).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => server_name = v["name"].as_str().map(String::from),
            Some("advertise") => {
                for c in v["channels"].as_array().unwrap() {
                    channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
                }
            }
            _ => {}
        }
    }
    assert_eq!(server_name.as_deref(), Some("scoutflow"));
    for topic in [
        "/uav0/pose",
        "/uav0/truth",
        "/uav0/observation",
        "/uav0/setpoint",
        "/uav0/command",
        "/mission/progress",
        "/uav0/explored",
        "/uav0/hazards",
    ] {
        let c = channels
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {channels:?}"));
        assert_eq!(c["encoding"], "json", "{c}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
        serde_json::from_str::<Value>(c["schema"].as_str().unwrap()).unwrap();
    }
    assert_eq!(
        channels["/uav0/truth"]["schemaName"],
        "foxglove.PoseInFrame"
    );
    assert_eq!(channels["/uav0/explored"]["schemaName"], "foxglove.Grid");
    assert_eq!(
        channels["/uav0/hazards"]["schemaName"],
        "foxglove.LaserScan"
    );
    let subscribed = ["/uav0/truth", "/uav0/explored", "/uav0/hazards"];
    let subs: Vec<Value> = subscribed
        .iter()
        .enumerate()
        .map(|(i, t)| serde_json::json!({"id": i, "channelId": channels[*t]["id"]}))
        .collect();
    ws.send(tungstenite::Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    ))
    .unwrap();
    let mut got: HashMap<u32, Vec<(u64, Value)>> = HashMap::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    while got.get(&1).map_or(0, Vec::len) < 3 && Instant::now() < deadline {
        let tungstenite::Message::Binary(data) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(data[0], 1, "a message data frame");
        let sub = u32::from_le_bytes(data[1..5].try_into().unwrap());
        let ts = u64::from_le_bytes(data[5..13].try_into().unwrap());
        let body: Value = serde_json::from_slice(&data[13..]).unwrap();
        got.entry(sub).or_default().push((ts, body));
    }
    let truth = &got[&0];
    assert!(truth.len() >= 20, "{} truth poses", truth.len());
    for w in truth.windows(2) {
        assert!(w[1].0 > w[0].0, "timestamps advance");
    }
    for (_, b) in truth {
        assert_eq!(b["frame_id"], "map");
        assert!(b["pose"]["position"]["x"].as_f64().unwrap().is_finite());
    }
    // The grid: its data is the cells' bytes, two fields per cell, and something is explored.
    let (_, grid) = got[&1].last().unwrap();
    let data = base64::engine::general_purpose::STANDARD
        .decode(grid["data"].as_str().unwrap())
        .unwrap();
    let cols = grid["column_count"].as_u64().unwrap() as usize;
    assert_eq!(grid["row_stride"].as_u64().unwrap() as usize, 2 * cols);
    assert!(
        cols > 0 && data.len() % (2 * cols) == 0,
        "{} bytes, {cols} columns",
        data.len()
    );
    assert!(
        data.chunks(2).any(|c| c[0] == 2),
        "the belief has explored cells"
    );
    assert!(data.chunks(2).any(|c| c[1] == 1), "and unexplored ones");
    let scans = &got[&2];
    assert!(!scans.is_empty());
    assert_eq!(scans[0].1["ranges"].as_array().unwrap().len(), 36);
    // The mission goes on to its end and reports.
    let status = mission.0.wait().unwrap();
    assert!(matches!(status.code(), Some(0 | 2)), "{status:?}");
    println!(
        "received {} truth poses, {} grids, {} scans",
        truth.len(),
        got[&1].len(),
        scans.len()
    );
}

/// Reads until `topic` is advertised; every channel advertised so far by topic.
fn advertised(ws: &mut tungstenite::WebSocket<TcpStream>, topic: &str) -> HashMap<String, Value> {
    let mut channels: HashMap<String, Value> = HashMap::new();
    while !channels.contains_key(topic) {
        let tungstenite::Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(text.as_str()).unwrap();
        if v["op"] == "advertise" {
            for c in v["channels"].as_array().unwrap() {
                channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
            }
        }
    }
    channels
}

#[test]
fn a_launched_missions_ground_station_serves_each_vehicles_pose_live() {
    let (mut launch, port, _stderr) = start(&[
        "launch",
        "dataflow.yaml",
        "--mission",
        &format!("fox-{}", std::process::id()),
        "--listen",
        &format!("tcp/127.0.0.1:{}", common::free_port()),
        "--health-every",
        "0",
        "--map",
        "tests/graphs/maps/two-small-rooms.yaml",
        "--clock",
        "realtime",
        "--time-limit",
        "12",
        "--foxglove",
        "127.0.0.1:0",
    ]);
    let mut ws = connect(port);
    // The vehicle's channels appear with its first status.
    let channels = advertised(&mut ws, "/uav0/pose");
    assert_eq!(channels["/uav0/pose"]["schemaName"], "foxglove.PoseInFrame");
    ws.send(tungstenite::Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": channels["/uav0/pose"]["id"]}]})
        .to_string(),
    ))
    .unwrap();
    let mut poses = Vec::new();
    while poses.len() < 2 {
        let tungstenite::Message::Binary(data) = ws.read().unwrap() else {
            continue;
        };
        assert_eq!(data[0], 1);
        assert_eq!(u32::from_le_bytes(data[1..5].try_into().unwrap()), 7);
        let body: Value = serde_json::from_slice(&data[13..]).unwrap();
        assert_eq!(body["frame_id"], "map");
        poses.push(body["pose"]["position"]["x"].as_f64().unwrap());
    }
    let status = launch.0.wait().unwrap();
    assert!(matches!(status.code(), Some(0 | 2)), "{status:?}");
    println!(
        "ground station live: {} poses of uav0 received",
        poses.len()
    );
}

#[test]
fn a_foxglove_address_that_is_not_one_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .args(["run", "--foxglove", "localhost"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("write HOST:PORT"), "{err}");
}
