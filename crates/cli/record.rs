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
//! | `/uav0/explored` | believed and true explored cells, once a simulated second | `foxglove.Grid` |
//! | `/uav0/hazards` | the observation's hazard rays, every second tick | `foxglove.LaserScan` |
//!
//! `scoutflow_runner::replay::MessageTap` makes each message; [`EdgeSinks`] writes it once and
//! hands it to its sinks: [`McapSink`] (a file) and [`LiveSink`] (the live view).
//! A metadata record `scoutflow` holds the map (name and its file's sha256), the mission's
//! settings ([`Settings`], also whole as JSON under `settings`), the planner stack and each
//! policy file's sha256; the map file itself is attached as `map.yaml`. The messages are made
//! by `scoutflow_runner::replay::message`, the functions `scoutflow replay` compares with.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use mcap::records::MessageHeader;
use scoutflow_runner::replay::{MessageSink, topic};

/// The channels, in the order above: (topic, schema name, JSON Schema).
pub const CHANNELS: [(&str, &str, &str); 10] = [
    (
        topic::POSE,
        "scoutflow.Pose",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"x":{"type":"number"},"y":{"type":"number"},"yaw":{"type":"number"},"vx":{"type":"number"},"vy":{"type":"number"},"yaw_rate":{"type":"number"}}}"#,
    ),
    (
        topic::TRUTH,
        "foxglove.PoseInFrame",
        scoutflow_launch::live::POSE_IN_FRAME,
    ),
    (
        topic::GLOBAL,
        "scoutflow.GlobalObservation",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"location":{"type":"integer"},"searched":{"type":"array","items":{"type":"boolean"}}}}"#,
    ),
    (
        topic::PLAN,
        "scoutflow.Plan",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"room":{"type":["integer","null"]}}}"#,
    ),
    (
        topic::OBSERVATION,
        "scoutflow.Observation",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"kind":{"type":"string"},"values":{"type":"array","items":{"type":"number"}}}}"#,
    ),
    (
        topic::SETPOINT,
        "scoutflow.Velocity",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"vx":{"type":"number"},"vy":{"type":"number"},"yaw_rate":{"type":"number"}}}"#,
    ),
    (
        topic::COMMAND,
        "scoutflow.Command",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"vx":{"type":"number"},"vy":{"type":"number"},"yaw_rate":{"type":"number"},"room":{"type":"integer"},"mode":{"type":"integer"}}}"#,
    ),
    (
        topic::PROGRESS,
        "scoutflow.Progress",
        r#"{"type":"object","properties":{"tick":{"type":"integer"},"t":{"type":"number"},"rooms":{"type":"array","items":{"type":"object","properties":{"room":{"type":"integer"},"true_pct":{"type":"number"},"belief_pct":{"type":"number"}}}}}}"#,
    ),
    (
        topic::EXPLORED,
        "foxglove.Grid",
        r#"{"title":"foxglove.Grid","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}},"column_count":{"type":"integer"},"cell_size":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"}}},"row_stride":{"type":"integer"},"cell_stride":{"type":"integer"},"fields":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"offset":{"type":"integer"},"type":{"type":"integer"}}}},"data":{"type":"string","contentEncoding":"base64"}}}"#,
    ),
    (
        topic::HAZARDS,
        "foxglove.LaserScan",
        scoutflow_launch::live::LASER_SCAN,
    ),
];

/// The attachment that holds the map file.
pub const MAP_ATTACHMENT: &str = "map.yaml";

/// Everything that defines a recorded one-vehicle mission (metadata key `settings`, JSON): what
/// `scoutflow replay` builds the operators again from. The map file itself is attached
/// (`map.yaml`), so that a recording replays without the checkout it was made in.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// The map's name.
    pub map: String,
    /// The map file flown.
    pub map_file: String,
    /// Its sha256.
    pub map_sha256: String,
    /// Vehicle model.
    pub model: scoutflow_vehicle::ModelKind,
    /// Pose noise.
    pub noisy: bool,
    /// Seed.
    pub seed: u64,
    /// Clock tick, seconds.
    pub dt_s: f64,
    /// Start pose of the map.
    pub start: usize,
    /// Search threshold.
    pub threshold: f64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Time limit, simulated seconds.
    pub time_limit_s: f64,
    /// The optimistic belief rule.
    pub optimistic_belief: bool,
    /// Global planner.
    pub global_planner: scoutflow_global_planner::GlobalPlannerKind,
    /// The local planner stack's name.
    pub local_planner: String,
    /// Search policies, with their sha256.
    pub search_policy: Vec<PolicyFile>,
    /// Transit policy, with its sha256.
    pub transit_policy: Option<PolicyFile>,
    /// The guard.
    pub guard: bool,
    /// The lane search for rooms without a policy.
    pub lanes: bool,
}

/// A policy file and its sha256.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// The path flown.
    pub path: String,
    /// Its sha256.
    pub sha256: String,
}

impl PolicyFile {
    /// The file at `path`, hashed.
    pub fn of(path: &Path) -> anyhow::Result<Self> {
        Ok(Self {
            path: path.display().to_string(),
            sha256: sha256_of(path)?,
        })
    }

    /// Its path, checked to hold what was recorded.
    pub fn checked(&self) -> anyhow::Result<std::path::PathBuf> {
        let now = sha256_of(Path::new(&self.path)).with_context(|| {
            format!(
                "the recording flew policy {}; replay needs it (run from the checkout it was recorded in)",
                self.path
            )
        })?;
        anyhow::ensure!(
            now == self.sha256,
            "policy {} is not the one recorded (sha256 {now}, recorded {}); to compare another policy, replay with --replace local-planner",
            self.path,
            self.sha256
        );
        Ok(self.path.clone().into())
    }
}

impl Settings {
    /// The metadata record: every setting as its own key (what a reader sees at a glance) and
    /// the whole as JSON under `settings`.
    pub fn metadata(&self) -> anyhow::Result<BTreeMap<String, String>> {
        let mut meta = BTreeMap::new();
        let json = serde_json::to_value(self)?;
        for (k, v) in json.as_object().into_iter().flatten() {
            let text = match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            meta.insert(k.clone(), text);
        }
        for (i, p) in self
            .search_policy
            .iter()
            .chain(self.transit_policy.iter())
            .enumerate()
        {
            meta.insert(
                format!("policy_{i}"),
                format!("{} sha256:{}", p.path, p.sha256),
            );
        }
        meta.insert("settings".into(), serde_json::to_string(self)?);
        Ok(meta)
    }
}

/// The sha256 of a file, hex.
pub fn sha256_of(path: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(scoutflow_policy::sha256_hex(&bytes))
}

/// An MCAP writer at `path` (its folder made): uncompressed, no profile.
fn mcap_writer(path: &Path) -> anyhow::Result<mcap::Writer<BufWriter<File>>> {
    mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .create(crate::run::create_file(path)?)
        .with_context(|| format!("starting the recording {}", path.display()))
}

/// Where [`EdgeSinks`] send each message: channel `ch` of [`CHANNELS`], tick `k`, simulated
/// time `t`, the JSON bytes.
pub trait EdgeSink {
    /// Takes one message.
    fn put(&mut self, ch: usize, k: u64, t: f64, data: &[u8]) -> std::io::Result<()>;
}

/// An MCAP file of every edge.
pub struct McapSink<W: Write + Seek> {
    writer: mcap::Writer<W>,
    ids: Vec<u16>,
}

impl McapSink<BufWriter<File>> {
    /// Creates the recording at `path`: its metadata record `scoutflow` from `settings`, the
    /// map file `map_text` attached as `map.yaml`.
    pub fn create(path: &Path, settings: &Settings, map_text: &[u8]) -> anyhow::Result<Self> {
        let mut writer = mcap_writer(path)?;
        let mut ids = Vec::new();
        for (topic, schema, text) in CHANNELS {
            let schema_id = writer.add_schema(schema, "jsonschema", text.as_bytes())?;
            ids.push(writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?);
        }
        writer.write_metadata(&mcap::records::Metadata {
            name: "scoutflow".into(),
            metadata: settings.metadata()?,
        })?;
        writer.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: MAP_ATTACHMENT.into(),
            media_type: "application/yaml".into(),
            data: std::borrow::Cow::Borrowed(map_text),
        })?;
        Ok(Self { writer, ids })
    }
}

impl<W: Write + Seek> McapSink<W> {
    /// Ends the recording (its summary and index); its size in bytes.
    pub fn finish(mut self) -> anyhow::Result<u64> {
        self.writer.finish().context("ending the recording")?;
        let mut w = self.writer.into_inner();
        w.flush()?;
        Ok(w.stream_position()?)
    }
}

impl<W: Write + Seek> EdgeSink for McapSink<W> {
    fn put(&mut self, ch: usize, k: u64, t: f64, data: &[u8]) -> std::io::Result<()> {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: self.ids[ch],
                    sequence: u32::try_from(k).unwrap_or(u32::MAX),
                    log_time: ns,
                    publish_time: ns,
                },
                data,
            )
            .map_err(std::io::Error::other)
    }
}

/// The live view of every edge (`run --foxglove`): the channels of a recording, served.
pub struct LiveSink {
    server: scoutflow_launch::live::LiveServer,
    ids: Vec<usize>,
}

impl LiveSink {
    /// Starts the server at `addr` with every channel of [`CHANNELS`].
    pub fn start(addr: (std::net::IpAddr, u16)) -> anyhow::Result<Self> {
        let mut server = scoutflow_launch::live::LiveServer::start(addr)?;
        let ids = CHANNELS
            .iter()
            .map(|(topic, schema, text)| server.channel(topic, schema, text))
            .collect::<anyhow::Result<_>>()?;
        Ok(Self { server, ids })
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.clients()
    }
}

impl EdgeSink for LiveSink {
    fn put(&mut self, ch: usize, _k: u64, t: f64, data: &[u8]) -> std::io::Result<()> {
        if let Some(&id) = self.ids.get(ch) {
            self.server.log(id, t, data);
        }
        Ok(())
    }
}

/// The sinks of a [`MessageTap`] (`run --record`, `run --foxglove`): each message written once
/// to JSON and handed to every sink on its channel of [`CHANNELS`]; with a speed, the mission
/// is paced on the wall clock (a live view at that many times real time).
pub struct EdgeSinks<'a> {
    sinks: Vec<&'a mut dyn EdgeSink>,
    counts: Vec<u64>,
    pace: Option<(f64, std::time::Instant)>,
}

impl<'a> EdgeSinks<'a> {
    /// These sinks; `speed`: simulated seconds per wall second, none: unpaced.
    pub fn new(sinks: Vec<&'a mut dyn EdgeSink>, speed: Option<f64>) -> Self {
        Self {
            sinks,
            counts: vec![0; CHANNELS.len()],
            pace: speed.map(|s| (s, std::time::Instant::now())),
        }
    }

    /// Messages per channel so far, with their topics.
    pub fn counts(&self) -> Vec<(&'static str, u64)> {
        CHANNELS
            .iter()
            .zip(&self.counts)
            .map(|((topic, _, _), n)| (*topic, *n))
            .collect()
    }
}

impl MessageSink for EdgeSinks<'_> {
    fn put(
        &mut self,
        topic: &'static str,
        k: u64,
        t: f64,
        msg: &serde_json::Value,
    ) -> std::io::Result<()> {
        // The pose opens each tick: the tick waits here for its time.
        if topic == topic::POSE
            && let Some((speed, start)) = self.pace
        {
            let due = std::time::Duration::from_secs_f64((t / speed).max(0.0));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let ch = CHANNELS
            .iter()
            .position(|(c, _, _)| *c == topic)
            .ok_or_else(|| std::io::Error::other(format!("{topic} is not a recorded channel")))?;
        let data = serde_json::to_vec(msg).map_err(std::io::Error::other)?;
        for s in &mut self.sinks {
            s.put(ch, k, t, &data)?;
        }
        self.counts[ch] += 1;
        Ok(())
    }
}

/// `launch --record FILE.mcap`: the run's send logs ([`scoutflow_launch::sendlog`]) merged
/// into one MCAP: a channel per output (`/<node>/<output>`), each message the JSON of its wire
/// frame (schema named `scoutflow.<Kind>`), log and publish time the send's wall time, sequence
/// the channel's count; the metadata `scoutflow` (graph, its sha256, exit code, summary) and
/// the graph file attached (`graph.yaml`), the map (`map.yaml`); the settings, the planners
/// and each policy's sha256 as metadata.
pub fn write_launch(
    path: &Path,
    report: &scoutflow_launch::supervisor::LaunchReport,
    graph: &Path,
    loaded: &scoutflow_graph::Graph,
) -> anyhow::Result<()> {
    let dir = scoutflow_launch::sendlog::dir(&report.run_dir);
    let (sent, mut bad) = scoutflow_launch::sendlog::read(&dir)
        .with_context(|| format!("reading the nodes' send logs in {}", dir.display()))?;
    let mut writer = mcap_writer(path)?;
    let mut schemas: BTreeMap<&'static str, u16> = BTreeMap::new();
    let mut channels: BTreeMap<String, (u16, u32)> = BTreeMap::new();
    for s in &sent {
        let Ok(m) = scoutflow_transport::inspect::decode_any(&s.frame) else {
            bad += 1;
            continue;
        };
        let schema = match schemas.get(m.name) {
            Some(id) => *id,
            None => {
                let text = format!(r#"{{"title":"scoutflow.{}","type":"object"}}"#, m.name);
                let id = writer.add_schema(
                    &format!("scoutflow.{}", m.name),
                    "jsonschema",
                    text.as_bytes(),
                )?;
                schemas.insert(m.name, id);
                id
            }
        };
        let (channel, seq) = match channels.get_mut(&s.topic) {
            Some(c) => c,
            None => {
                let id = writer.add_channel(schema, &s.topic, "json", &BTreeMap::new())?;
                channels.entry(s.topic.clone()).or_insert((id, 0))
            }
        };
        let data = serde_json::to_vec(&m.json)?;
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: *channel,
                sequence: *seq,
                log_time: s.ns,
                publish_time: s.ns,
            },
            &data,
        )?;
        *seq += 1;
    }
    let mut meta = BTreeMap::new();
    meta.insert("graph".to_string(), graph.display().to_string());
    meta.insert("graph_sha256".to_string(), sha256_of(graph)?);
    meta.insert("exit_code".to_string(), report.exit_code.to_string());
    if let Some(s) = &report.summary {
        meta.insert("summary".to_string(), s.to_string());
    }
    meta.insert("cut_entries".to_string(), bad.to_string());
    let w = &loaded.world;
    meta.insert("mission".to_string(), loaded.mission.clone());
    meta.insert(
        "clock".to_string(),
        format!("{:?}", loaded.clock.mode).to_lowercase(),
    );
    meta.insert("dt_s".to_string(), loaded.clock.dt_s.to_string());
    meta.insert("map".to_string(), loaded.map.name.clone());
    meta.insert("map_file".to_string(), w.map.display().to_string());
    meta.insert("map_sha256".to_string(), sha256_of(&w.map)?);
    meta.insert("model".to_string(), w.model.clone());
    meta.insert(
        "noisy".to_string(),
        (w.pose == scoutflow_graph::PoseKind::Noisy).to_string(),
    );
    meta.insert("seed".to_string(), w.seed.to_string());
    meta.insert("start".to_string(), w.start.to_string());
    meta.insert("threshold".to_string(), w.threshold.to_string());
    meta.insert("view_radius_m".to_string(), w.view_radius_m.to_string());
    meta.insert("time_limit_s".to_string(), w.time_limit_s.to_string());
    if let Some(n) = loaded.fleet {
        meta.insert("vehicles".to_string(), n.to_string());
    }
    let mut policies: Vec<(String, PathBuf)> = Vec::new();
    for n in &loaded.nodes {
        match &n.config {
            scoutflow_graph::NodeConfig::LocalPlanner {
                search_policies,
                transit_policy,
                guard,
            } => {
                let mut stack: Vec<String> = Vec::new();
                for p in search_policies.iter().chain(transit_policy.iter()) {
                    policies.push((n.id.clone(), p.clone()));
                    stack.push(p.display().to_string());
                }
                if stack.is_empty() {
                    stack.push("scripted".into());
                }
                if *guard {
                    stack.push("guard".into());
                }
                meta.insert(format!("{}.stack", n.id), stack.join("+"));
            }
            scoutflow_graph::NodeConfig::GlobalPlanner { planner, policy } => {
                meta.insert(format!("{}.planner", n.id), planner.clone());
                if let Some(p) = policy {
                    policies.push((n.id.clone(), p.clone()));
                }
            }
            _ => {}
        }
    }
    for (i, (node, p)) in policies.iter().enumerate() {
        let file = if p.is_absolute() {
            p.clone()
        } else {
            loaded.dir.join(p)
        };
        let sha = sha256_of(&file).or_else(|_| sha256_of(p))?;
        meta.insert(
            format!("policy_{i}"),
            format!("{node} {} sha256:{sha}", p.display()),
        );
    }
    writer.write_metadata(&mcap::records::Metadata {
        name: "scoutflow".into(),
        metadata: meta,
    })?;
    let graph_text =
        std::fs::read(graph).with_context(|| format!("reading {}", graph.display()))?;
    writer.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "graph.yaml".into(),
        media_type: "application/yaml".into(),
        data: std::borrow::Cow::Borrowed(&graph_text),
    })?;
    let map_text = std::fs::read(&w.map).with_context(|| format!("reading {}", w.map.display()))?;
    writer.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: MAP_ATTACHMENT.into(),
        media_type: "application/yaml".into(),
        data: std::borrow::Cow::Borrowed(&map_text),
    })?;
    writer.finish().context("ending the recording")?;
    let mut w = writer.into_inner();
    w.flush()?;
    let bytes = w.stream_position()?;
    let total: u32 = channels.values().map(|(_, n)| n).sum();
    let sim_s = report
        .summary
        .as_ref()
        .and_then(|s| s["sim_time_s"].as_f64())
        .unwrap_or(0.0);
    let vehicles = loaded.fleet.map_or(1, |n| n as usize).max(1);
    let per = if sim_s > 0.0 {
        format!(
            ", {:.1} KiB per simulated minute per vehicle ({vehicles})",
            bytes as f64 / 1024.0 / (sim_s / 60.0) / vehicles as f64
        )
    } else {
        String::new()
    };
    eprintln!(
        "recorded {}: {total} messages on {} channels, {:.1} KiB{per}{}",
        path.display(),
        channels.len(),
        bytes as f64 / 1024.0,
        if bad > 0 {
            format!("; {bad} cut or unreadable entries left out")
        } else {
            String::new()
        }
    );
    Ok(())
}
