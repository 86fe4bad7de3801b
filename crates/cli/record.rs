//! `scoutflow run --record FILE.mcap`: a mission's every edge, tick by tick, as MCAP.
//!
//! Each edge between the operators of the in-process mission is a channel of JSON messages
//! with a JSON Schema (what Foxglove, the `mcap` CLI and the MCAP readers understand), stamped
//! with the simulated time (log and publish time, nanoseconds) and numbered by tick:
//!
//! | topic | from -> to | schema |
//! | --- | --- | --- |
//! | `/uav0/pose` | simulator -> map manager | `scoutflow.Pose` (estimate, velocity) |
//! | `/uav0/truth` | the simulator's true pose (no operator sees it) | `foxglove.PoseInFrame` |
//! | `/uav0/global`, `/uav0/plan` | map manager -> global planner -> map manager | `scoutflow.GlobalObservation`, `scoutflow.Plan` |
//! | `/uav0/observation` | map manager -> local planner | `scoutflow.Observation` |
//! | `/uav0/setpoint` | local planner -> low-level control | `scoutflow.Velocity` |
//! | `/uav0/command` | low-level control -> simulator | `scoutflow.Command` |
//! | `/mission/progress` | per room, true and believed area, once a simulated second | `scoutflow.Progress` |
//!
//! A metadata record `scoutflow` holds the map (name and its file's sha256), the mission's
//! settings, the planner stack and each policy file's sha256.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use anyhow::Context;
use mcap::records::MessageHeader;
use scoutflow_map_manager::LocalObservation;
use scoutflow_msg::{BodyVelocity, GlobalObservation, Pose2};
use scoutflow_runner::MissionTap;
use serde_json::json;

/// The channels, in the order above: (topic, schema name, JSON Schema).
const CHANNELS: [(&str, &str, &str); 8] = [
    (
        "/uav0/pose",
        "scoutflow.Pose",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"x":{"type":"number"},"y":{"type":"number"},"yaw":{"type":"number"},"vx":{"type":"number"},"vy":{"type":"number"},"yaw_rate":{"type":"number"}}}"#,
    ),
    (
        "/uav0/truth",
        "foxglove.PoseInFrame",
        r#"{"title":"foxglove.PoseInFrame","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}"#,
    ),
    (
        "/uav0/global",
        "scoutflow.GlobalObservation",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"location":{"type":"integer"},"searched":{"type":"array","items":{"type":"boolean"}}}}"#,
    ),
    (
        "/uav0/plan",
        "scoutflow.Plan",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"room":{"type":["integer","null"]}}}"#,
    ),
    (
        "/uav0/observation",
        "scoutflow.Observation",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"kind":{"type":"string"},"values":{"type":"array","items":{"type":"number"}}}}"#,
    ),
    (
        "/uav0/setpoint",
        "scoutflow.Velocity",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"vx":{"type":"number"},"vy":{"type":"number"},"yaw_rate":{"type":"number"}}}"#,
    ),
    (
        "/uav0/command",
        "scoutflow.Command",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"vx":{"type":"number"},"vy":{"type":"number"},"yaw_rate":{"type":"number"},"room":{"type":"integer"},"mode":{"type":"integer"}}}"#,
    ),
    (
        "/mission/progress",
        "scoutflow.Progress",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"rooms":{"type":"array","items":{"type":"object","properties":{"room":{"type":"integer"},"true_pct":{"type":"number"},"belief_pct":{"type":"number"}}}}}}"#,
    ),
];

const POSE: usize = 0;
const TRUTH: usize = 1;
const GLOBAL: usize = 2;
const PLAN: usize = 3;
const OBSERVATION: usize = 4;
const SETPOINT: usize = 5;
const COMMAND: usize = 6;
const PROGRESS: usize = 7;

/// What went into a recording.
#[derive(Debug, Clone)]
pub struct RecordStats {
    /// Messages per channel, in [`CHANNELS`] order, with their topics.
    pub messages: Vec<(&'static str, u64)>,
    /// The file's size, bytes.
    pub bytes: u64,
}

/// A [`MissionTap`] that writes every edge to an MCAP file.
pub struct McapTap<W: Write + Seek> {
    writer: mcap::Writer<W>,
    ids: Vec<u16>,
    counts: Vec<u64>,
}

/// The sha256 of a file, hex.
pub fn sha256_of(path: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(scoutflow_policy::sha256_hex(&bytes))
}

impl McapTap<BufWriter<File>> {
    /// Creates the recording at `path`, its metadata record `scoutflow` from `meta`.
    pub fn create(path: &Path, meta: &BTreeMap<String, String>) -> anyhow::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .create(BufWriter::new(file))
            .with_context(|| format!("starting the recording {}", path.display()))?;
        let mut ids = Vec::new();
        for (topic, schema, text) in CHANNELS {
            let schema_id = writer.add_schema(schema, "jsonschema", text.as_bytes())?;
            ids.push(writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?);
        }
        writer.write_metadata(&mcap::records::Metadata {
            name: "scoutflow".into(),
            metadata: meta.clone(),
        })?;
        Ok(Self {
            writer,
            ids,
            counts: vec![0; CHANNELS.len()],
        })
    }
}

impl<W: Write + Seek> McapTap<W> {
    fn put(&mut self, ch: usize, k: u64, t: f64, msg: serde_json::Value) -> std::io::Result<()> {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let data = serde_json::to_vec(&msg).map_err(std::io::Error::other)?;
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: self.ids[ch],
                    sequence: u32::try_from(k).unwrap_or(u32::MAX),
                    log_time: ns,
                    publish_time: ns,
                },
                &data,
            )
            .map_err(std::io::Error::other)?;
        self.counts[ch] += 1;
        Ok(())
    }

    /// Ends the recording (its summary and index); what went into it.
    pub fn finish(mut self) -> anyhow::Result<(RecordStats, W)> {
        self.writer.finish().context("ending the recording")?;
        let messages = CHANNELS
            .iter()
            .zip(&self.counts)
            .map(|((topic, _, _), n)| (*topic, *n))
            .collect();
        let mut w = self.writer.into_inner();
        w.flush()?;
        let bytes = w.stream_position()?;
        Ok((RecordStats { messages, bytes }, w))
    }
}

impl<W: Write + Seek> MissionTap for McapTap<W> {
    fn pose(
        &mut self,
        k: u64,
        t: f64,
        estimate: &Pose2,
        vel: &BodyVelocity,
        truth: &Pose2,
    ) -> std::io::Result<()> {
        self.put(
            POSE,
            k,
            t,
            json!({"tick": k, "t": t, "x": estimate.x_m, "y": estimate.y_m, "yaw": estimate.yaw_rad,
                "vx": vel.vx_mps, "vy": vel.vy_mps, "yaw_rate": vel.yaw_rate_radps}),
        )?;
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let half = 0.5 * truth.yaw_rad;
        self.put(
            TRUTH,
            k,
            t,
            json!({"timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
                "frame_id": "map",
                "pose": {"position": {"x": truth.x_m, "y": truth.y_m, "z": 0.0},
                         "orientation": {"x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos()}}}),
        )
    }

    fn plan(
        &mut self,
        k: u64,
        t: f64,
        obs: &GlobalObservation,
        decision: Option<usize>,
    ) -> std::io::Result<()> {
        self.put(
            GLOBAL,
            k,
            t,
            json!({"tick": k, "t": t, "location": obs.location, "searched": obs.searched}),
        )?;
        self.put(PLAN, k, t, json!({"tick": k, "t": t, "room": decision}))
    }

    fn observation(&mut self, k: u64, t: f64, local: &LocalObservation) -> std::io::Result<()> {
        let (kind, values): (String, &[f32]) = match local {
            LocalObservation::Search { kind, obs } => {
                (format!("search-{kind:?}").to_lowercase(), obs)
            }
            LocalObservation::Transit { obs } => ("transit".into(), obs),
            LocalObservation::Hover => ("hover".into(), &[]),
        };
        self.put(
            OBSERVATION,
            k,
            t,
            json!({"tick": k, "t": t, "kind": kind, "values": values}),
        )
    }

    fn setpoint(&mut self, k: u64, t: f64, sp: &BodyVelocity) -> std::io::Result<()> {
        self.put(
            SETPOINT,
            k,
            t,
            json!({"tick": k, "t": t, "vx": sp.vx_mps, "vy": sp.vy_mps, "yaw_rate": sp.yaw_rate_radps}),
        )
    }

    fn command(
        &mut self,
        k: u64,
        t: f64,
        cmd: &BodyVelocity,
        room: usize,
        mode: u8,
    ) -> std::io::Result<()> {
        self.put(
            COMMAND,
            k,
            t,
            json!({"tick": k, "t": t, "vx": cmd.vx_mps, "vy": cmd.vy_mps,
                "yaw_rate": cmd.yaw_rate_radps, "room": room, "mode": mode}),
        )
    }

    fn progress(&mut self, k: u64, t: f64, rooms: &[(f64, usize, usize)]) -> std::io::Result<()> {
        let rooms: Vec<serde_json::Value> = rooms
            .iter()
            .enumerate()
            .map(|(r, &(truth, believed, explorable))| {
                json!({"room": r, "true_pct": 100.0 * truth,
                    "belief_pct": 100.0 * believed as f64 / explorable.max(1) as f64})
            })
            .collect();
        self.put(PROGRESS, k, t, json!({"tick": k, "t": t, "rooms": rooms}))
    }
}
