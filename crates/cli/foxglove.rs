//! `--foxglove HOST:PORT`: a mission live over Foxglove's WebSocket protocol (the `foxglove`
//! crate's server), the same channels and JSON messages as a recording (`record.rs`).
//!
//! Open Foxglove, "Open connection", `ws://HOST:PORT`. Bound to loopback unless told otherwise:
//! the protocol has no authentication, so serving it on another interface is the user's choice
//! (`--foxglove 0.0.0.0:8765`), with a warning.

use std::net::IpAddr;
use std::sync::Arc;

use anyhow::Context as _;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::record::{CHANNELS, EdgeSink};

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

/// The live view: a WebSocket server and one channel per edge.
pub struct FoxgloveSink {
    server: Option<foxglove::WebSocketServerHandle>,
    channels: Vec<Arc<RawChannel>>,
    /// The channels' context: its channels close when it is dropped.
    _ctx: Arc<Context>,
}

impl FoxgloveSink {
    /// Starts the server at `addr` (name `scoutflow`), its channels advertised; says where on
    /// stderr (`foxglove: serving ws://HOST:PORT`).
    pub fn start(addr: (IpAddr, u16)) -> anyhow::Result<Self> {
        let (ip, port) = addr;
        if !ip.is_loopback() {
            eprintln!(
                "warning: --foxglove {ip}:{port} serves the mission to every host that reaches this one; \
                 the Foxglove protocol has no authentication"
            );
        }
        let ctx = Context::new();
        let mut channels = Vec::new();
        for (topic, schema, text) in CHANNELS {
            channels.push(
                ChannelBuilder::new(topic)
                    .message_encoding("json")
                    .schema(Schema::new(schema, "jsonschema", text.as_bytes()))
                    .context(&ctx)
                    .build_raw()
                    .with_context(|| format!("the Foxglove channel {topic}"))?,
            );
        }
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
            channels,
            _ctx: ctx,
        })
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }
}

impl EdgeSink for FoxgloveSink {
    fn put(&mut self, ch: usize, _k: u64, t: f64, data: &[u8]) -> std::io::Result<()> {
        if let Some(c) = self.channels.get(ch) {
            let ns = (t.max(0.0) * 1e9).round() as u64;
            c.log_with_meta(data, PartialMetadata { log_time: Some(ns) });
        }
        Ok(())
    }
}

impl Drop for FoxgloveSink {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            // Lets each client's queue drain before the connections close.
            s.stop().wait_blocking();
        }
    }
}
