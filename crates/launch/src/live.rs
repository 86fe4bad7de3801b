//! `--foxglove HOST:PORT`: a mission live over Foxglove's WebSocket protocol, with the
//! `foxglove` crate's own server (subprotocol `foxglove.sdk.v1`): `scoutflow run` serves every
//! edge of its in-process mission (the channels of a recording), the ground station (and
//! `launch --foxglove`, through the graph's ground-station node) what it hears of each vehicle.
//!
//! Open Foxglove, "Open connection", `ws://HOST:PORT`. Bound to loopback unless told otherwise:
//! the protocol has no authentication, so serving it on another interface is the user's choice
//! (`--foxglove 0.0.0.0:8765`), with a warning.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Arc;

use anyhow::Context as _;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use scoutflow_runner::replay::message;
use scoutflow_transport::VehicleStatus;

/// Where to serve: `HOST:PORT` (port 0: any free port).
pub fn parse_addr(s: &str) -> Result<(IpAddr, u16), String> {
    let (host, port) = s
        .rsplit_once(':')
        .ok_or_else(|| format!("{s:?}: write HOST:PORT, for example 127.0.0.1:8765"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let ip: IpAddr = host.parse().map_err(|_| {
        format!("{host:?} is not an IP address (127.0.0.1 serves this machine only)")
    })?;
    let port: u16 = port
        .parse()
        .map_err(|_| format!("{port:?} is not a port number"))?;
    Ok((ip, port))
}

/// The live view: a WebSocket server and its channels, each JSON with a JSON Schema.
pub struct LiveServer {
    server: Option<foxglove::WebSocketServerHandle>,
    channels: Vec<Arc<RawChannel>>,
    by_topic: HashMap<String, usize>,
    /// The channels' context: its channels close when it is dropped.
    ctx: Arc<Context>,
}

impl LiveServer {
    /// Starts the server at `addr` (name `scoutflow`); says where on stderr (`foxglove:
    /// serving ws://HOST:PORT`).
    pub fn start(addr: (IpAddr, u16)) -> anyhow::Result<Self> {
        let (ip, port) = addr;
        if !ip.is_loopback() {
            eprintln!(
                "warning: --foxglove {ip}:{port} serves the mission to every host that reaches this one; \
                 the Foxglove protocol has no authentication"
            );
        }
        let ctx = Context::new();
        let server = WebSocketServer::new()
            .name("scoutflow")
            .bind(ip.to_string(), port)
            .context(&ctx)
            .start_blocking()
            .with_context(|| format!("serving Foxglove at {ip}:{port}"))?;
        let host = match ip {
            IpAddr::V6(_) => format!("[{ip}]"),
            IpAddr::V4(_) => ip.to_string(),
        };
        eprintln!("foxglove: serving ws://{host}:{}", server.port());
        Ok(Self {
            server: Some(server),
            channels: Vec::new(),
            by_topic: HashMap::new(),
            ctx,
        })
    }

    /// The channel of `topic` (made, and advertised to the clients, on first use).
    pub fn channel(
        &mut self,
        topic: &str,
        schema: &str,
        schema_text: &str,
    ) -> anyhow::Result<usize> {
        if let Some(&i) = self.by_topic.get(topic) {
            return Ok(i);
        }
        let c = ChannelBuilder::new(topic)
            .message_encoding("json")
            .schema(Schema::new(
                schema,
                "jsonschema",
                schema_text.as_bytes().to_vec(),
            ))
            .context(&self.ctx)
            .build_raw()
            .with_context(|| format!("the Foxglove channel {topic}"))?;
        self.channels.push(c);
        self.by_topic
            .insert(topic.to_string(), self.channels.len() - 1);
        Ok(self.channels.len() - 1)
    }

    /// Sends one message on channel `ch`, stamped `t` seconds.
    pub fn log(&self, ch: usize, t: f64, data: &[u8]) {
        if let Some(c) = self.channels.get(ch) {
            let ns = (t.max(0.0) * 1e9).round() as u64;
            c.log_with_meta(data, PartialMetadata { log_time: Some(ns) });
        }
    }

    /// What the ground station hears of a vehicle: its status (`/uav<id>/status`), its pose
    /// estimate (`/uav<id>/pose`, `foxglove.PoseInFrame`) and its last hazard rays
    /// (`/uav<id>/hazards`, `foxglove.LaserScan`), in frame `map`.
    pub fn vehicle_status(&mut self, s: &VehicleStatus) -> anyhow::Result<()> {
        let id = s.vehicle_id;
        let status = self.channel(
            &format!("/uav{id}/status"),
            "scoutflow.VehicleStatus",
            r#"{"title":"scoutflow.VehicleStatus","type":"object"}"#,
        )?;
        self.log(status, s.time_s, &serde_json::to_vec(s)?);
        let pose = self.channel(
            &format!("/uav{id}/pose"),
            "foxglove.PoseInFrame",
            POSE_IN_FRAME,
        )?;
        let frame = message::truth(s.time_s, &s.pose);
        self.log(pose, s.time_s, &serde_json::to_vec(&frame)?);
        if !s.rays_m.is_empty() {
            let scan = self.channel(
                &format!("/uav{id}/hazards"),
                "foxglove.LaserScan",
                LASER_SCAN,
            )?;
            let msg = message::hazards(s.time_s, &s.pose, &s.rays_m);
            self.log(scan, s.time_s, &serde_json::to_vec(&msg)?);
        }
        Ok(())
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}

/// The JSON Schema of `foxglove.PoseInFrame`.
pub const POSE_IN_FRAME: &str = r#"{"title":"foxglove.PoseInFrame","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}"#;

/// The JSON Schema of `foxglove.LaserScan`.
pub const LASER_SCAN: &str = r#"{"title":"foxglove.LaserScan","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}},"start_angle":{"type":"number"},"end_angle":{"type":"number"},"ranges":{"type":"array","items":{"type":"number"}},"intensities":{"type":"array","items":{"type":"number"}}}}"#;
