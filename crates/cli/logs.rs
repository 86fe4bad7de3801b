//! `scoutflow logs RUN [NODE]`: the per-node logs of a launch's run folder (`RUN/logs/NODE.log`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use scoutflow_launch::supervisor::logs_dir;

/// Read a run's logs (the help text is the `Logs` command's in `main.rs`).
#[derive(clap::Args, Debug)]
pub struct LogsArgs {
    /// The run folder (`scoutflow launch --run-dir DIR`; the launch names it on its first line).
    pub run: PathBuf,
    /// One node's log; without it, every node's, merged in time order, each line behind
    /// `[NODE]`.
    pub node: Option<String>,
    /// Only the last N lines.
    #[arg(long, value_name = "N")]
    pub tail: Option<usize>,
}

/// One line of a log: seconds since the launch began, and the rest (`out TEXT`, `err TEXT`,
/// `launch started ...`).
struct Line {
    t_s: f64,
    node: String,
    rest: String,
}

/// Runs `scoutflow logs`.
pub fn run(args: &LogsArgs) -> anyhow::Result<ExitCode> {
    let dir = logs_dir(&args.run);
    if !dir.is_dir() {
        bail!(
            "{} has no logs/ folder: is it a launch's run folder? (`scoutflow launch ... --run-dir DIR` \
             writes DIR/logs/NODE.log for every node; the launch prints its folder when it starts)",
            args.run.display()
        );
    }
    let nodes = node_logs(&dir)?;
    let chosen: Vec<&(String, PathBuf)> = match &args.node {
        Some(want) => {
            let Some(n) = nodes.iter().find(|(id, _)| id == want) else {
                let known: Vec<&str> = nodes.iter().map(|(id, _)| id.as_str()).collect();
                bail!(
                    "no log of node {want:?} in {} (nodes: {})",
                    dir.display(),
                    known.join(", ")
                );
            };
            vec![n]
        }
        None => nodes.iter().collect(),
    };
    let mut lines = Vec::new();
    for (id, path) in &chosen {
        lines.extend(read_log(id, path)?);
    }
    // Merged in time order; one node's lines keep their order (a stable sort).
    lines.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let skip = args.tail.map_or(0, |n| lines.len().saturating_sub(n));
    let one = args.node.is_some();
    for l in &lines[skip..] {
        if one {
            println!("{:10.3} {}", l.t_s, l.rest);
        } else {
            println!("{:10.3} [{}] {}", l.t_s, l.node, l.rest);
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Every `NODE.log` in the folder, sorted by node id.
fn node_logs(dir: &Path) -> anyhow::Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "log")
            && let Some(stem) = path.file_stem().and_then(|s| s.to_str())
        {
            out.push((stem.to_string(), path));
        }
    }
    out.sort();
    Ok(out)
}

/// A log's lines; a line without a time (not written by the launcher) takes the one before's.
fn read_log(node: &str, path: &Path) -> anyhow::Result<Vec<Line>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let text = String::from_utf8_lossy(&bytes);
    let mut t_s = 0.0;
    let mut out = Vec::new();
    for raw in text.lines() {
        let trimmed = raw.trim_start();
        let (stamp, rest) = trimmed.split_once(' ').unwrap_or((trimmed, ""));
        let rest = match stamp.parse::<f64>() {
            Ok(t) if t.is_finite() => {
                t_s = t;
                rest.to_string()
            }
            _ => raw.to_string(),
        };
        out.push(Line {
            t_s,
            node: node.to_string(),
            rest,
        });
    }
    Ok(out)
}
