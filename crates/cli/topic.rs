//! `scoutflow topic list|echo|hz`: what travels over Zenoh in a running mission, decoded.

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, Subcommand};
use scoutflow_transport::inspect::{RawSubscriber, alive_tokens, decode_any};
use scoutflow_transport::{ZenohMode, ZenohOptions, ZenohSession};

/// Look at a running mission's Zenoh traffic (the help text is the `Topic` command's).
#[derive(Args, Debug)]
pub struct TopicArgs {
    #[command(subcommand)]
    pub command: TopicCommand,
}

/// The topic subcommands.
#[derive(Subcommand, Debug)]
pub enum TopicCommand {
    /// Every key that carries frames, with its message type, rate and size, and the liveliness
    /// tokens alive.
    List(ListArgs),
    /// Print each message on a key, decoded, as one JSON object a line.
    Echo(EchoArgs),
    /// The rate of messages on a key, each second and over the whole window.
    Hz(HzArgs),
}

/// How to reach the mission.
#[derive(Args, Debug, Clone)]
pub struct Link {
    /// The launcher's Zenoh router (its graph's network.listen).
    #[arg(long, default_value = "tcp/127.0.0.1:7447", value_name = "ENDPOINT")]
    pub connect: String,
    /// The mission (a key that does not start with `scoutflow/` is taken under
    /// `scoutflow/MISSION/`; `*`: any mission).
    #[arg(long, default_value = "*")]
    pub mission: String,
    /// Seconds to listen.
    #[arg(long = "for", default_value_t = 3.0, value_name = "SECONDS", value_parser = seconds)]
    pub for_s: f64,
}

/// `topic list`.
#[derive(Args, Debug)]
pub struct ListArgs {
    #[command(flatten)]
    pub link: Link,
}

/// `topic echo`.
#[derive(Args, Debug)]
pub struct EchoArgs {
    /// The key expression (wildcards allowed): `uav/0/status`, `node/map-manager/*`,
    /// `scoutflow/demo/**`.
    pub key: String,
    #[command(flatten)]
    pub link: Link,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: Option<usize>,
}

/// `topic hz`.
#[derive(Args, Debug)]
pub struct HzArgs {
    /// The key expression (wildcards allowed; all its keys counted together).
    pub key: String,
    #[command(flatten)]
    pub link: Link,
}

fn seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if v.is_finite() && v > 0.0 && v <= 86_400.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not a number of seconds in (0, 86400]"))
    }
}

impl Link {
    fn session(&self) -> anyhow::Result<ZenohSession> {
        ZenohOptions {
            mode: ZenohMode::Client,
            listen: Vec::new(),
            connect: vec![self.connect.clone()],
            multicast_scouting: false,
            lease_ms: None,
        }
        .open()
        .with_context(|| {
            format!(
                "cannot reach a Zenoh router at {} (is a mission launched? pass --connect)",
                self.connect
            )
        })
    }

    /// The full key expression of `key`.
    fn key(&self, key: &str) -> String {
        if key.starts_with("scoutflow/") {
            key.to_string()
        } else {
            format!("scoutflow/{}/{}", self.mission, key.trim_start_matches('/'))
        }
    }

    /// A session and a subscriber on the full key `key`, said on stderr (`topic: WHAT KEY ...`).
    /// The session must outlive the subscriber's use.
    fn subscribe(&self, key: &str, what: &str) -> anyhow::Result<(ZenohSession, RawSubscriber)> {
        let session = self.session()?;
        let sub = RawSubscriber::declare(&session, key)?;
        eprintln!(
            "topic: {what} {key} through {} for {} s",
            self.connect, self.for_s
        );
        Ok((session, sub))
    }

    fn window(&self) -> Duration {
        Duration::from_secs_f64(self.for_s)
    }
}

/// Runs `scoutflow topic`.
pub fn run(args: &TopicArgs) -> anyhow::Result<ExitCode> {
    match &args.command {
        TopicCommand::List(a) => list(a),
        TopicCommand::Echo(a) => echo(a),
        TopicCommand::Hz(a) => hz(a),
    }
}

#[derive(Default)]
struct KeyStats {
    messages: u64,
    bytes: u64,
    types: BTreeMap<&'static str, u64>,
    refused: u64,
    first: Option<Instant>,
    last: Option<Instant>,
}

fn list(args: &ListArgs) -> anyhow::Result<ExitCode> {
    let link = &args.link;
    let all = link.key("**");
    let (session, sub) = link.subscribe(&all, "listening on")?;
    let mut keys: BTreeMap<String, KeyStats> = BTreeMap::new();
    let end = Instant::now() + link.window();
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        let Some(s) = sub.recv_timeout(left) else {
            break;
        };
        let k = keys.entry(s.key).or_default();
        k.messages += 1;
        k.bytes += s.bytes.len() as u64;
        k.first.get_or_insert(s.at);
        k.last = Some(s.at);
        match decode_any(&s.bytes) {
            Ok(m) => *k.types.entry(m.name).or_default() += 1,
            Err(_) => k.refused += 1,
        }
    }
    let tokens = alive_tokens(&session, &all, Duration::from_secs(1))?;
    let width = keys.keys().map(String::len).max().unwrap_or(3).max(3);
    println!(
        "{:width$}  {:<18} {:>8} {:>8} {:>10}",
        "key", "type", "messages", "Hz", "bytes/msg"
    );
    for (key, k) in &keys {
        let types: Vec<&str> = k.types.keys().copied().collect();
        let ty = match (types.as_slice(), k.refused) {
            ([], _) => "(undecodable)".to_string(),
            (t, 0) => t.join(","),
            (t, r) => format!("{} +{r} refused", t.join(",")),
        };
        println!(
            "{key:width$}  {ty:<18} {:>8} {:>8} {:>10.0}",
            k.messages,
            rate(k.messages, k.first, k.last, link.for_s),
            k.bytes as f64 / k.messages.max(1) as f64
        );
    }
    if keys.is_empty() {
        println!("(no frames in {} s)", link.for_s);
    }
    println!("liveliness tokens alive: {}", tokens.len());
    for t in &tokens {
        println!("  {t}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Messages per second: over the span between the first and the last when there are several,
/// else over the whole window.
fn rate(n: u64, first: Option<Instant>, last: Option<Instant>, window_s: f64) -> String {
    match (first, last) {
        (Some(a), Some(b)) if n > 1 && b > a => {
            format!("{:.2}", (n - 1) as f64 / (b - a).as_secs_f64())
        }
        _ => format!("{:.2}", n as f64 / window_s),
    }
}

fn echo(args: &EchoArgs) -> anyhow::Result<ExitCode> {
    let link = &args.link;
    let key = link.key(&args.key);
    let (_session, sub) = link.subscribe(&key, "echo")?;
    let end = Instant::now() + link.window();
    let mut printed = 0;
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        if args.count.is_some_and(|n| printed >= n) {
            break;
        }
        let Some(s) = sub.recv_timeout(left) else {
            break;
        };
        let line = match decode_any(&s.bytes) {
            Ok(m) => serde_json::json!({"key": s.key, "type": m.name, "message": m.json}),
            Err(e) => {
                serde_json::json!({"key": s.key, "refused": e.to_string(), "bytes": s.bytes.len()})
            }
        };
        println!("{line}");
        printed += 1;
    }
    if printed == 0 {
        eprintln!("topic: no message on {key} in {} s", link.for_s);
    }
    Ok(ExitCode::SUCCESS)
}

fn hz(args: &HzArgs) -> anyhow::Result<ExitCode> {
    let link = &args.link;
    let key = link.key(&args.key);
    let (_session, sub) = link.subscribe(&key, "rate of")?;
    let start = Instant::now();
    let end = start + link.window();
    let (mut total, mut bytes) = (0u64, 0u64);
    let (mut first, mut last) = (None, None);
    let mut gaps: Vec<f64> = Vec::new();
    let mut second = (start, 0u64);
    loop {
        let now = Instant::now();
        if now >= end {
            break;
        }
        let tick = (second.0 + Duration::from_secs(1)).min(end);
        if let Some(s) = sub.recv_timeout(tick.saturating_duration_since(now)) {
            if let Some(prev) = last {
                gaps.push(s.at.saturating_duration_since(prev).as_secs_f64());
            }
            first.get_or_insert(s.at);
            last = Some(s.at);
            total += 1;
            bytes += s.bytes.len() as u64;
            second.1 += 1;
        }
        if Instant::now() >= second.0 + Duration::from_secs(1) {
            println!(
                "{:6.1} s  {:4} msgs in the last second",
                start.elapsed().as_secs_f64(),
                second.1
            );
            second = (Instant::now(), 0);
        }
    }
    let (lo, hi) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), g| {
        (lo.min(*g), hi.max(*g))
    });
    if total == 0 {
        println!("{key}: no message in {} s", link.for_s);
    } else {
        println!(
            "{key}: {total} msgs, {} Hz, {:.0} bytes/msg{}",
            rate(total, first, last, link.for_s),
            bytes as f64 / total as f64,
            if gaps.is_empty() {
                String::new()
            } else {
                format!(", interval {:.3}-{:.3} s", lo, hi)
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
