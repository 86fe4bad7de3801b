//! `scoutflow replay FILE.mcap`: every operator of a recorded mission fed its recorded inputs
//! again, its outputs compared with the recording (`scoutflow_runner::replay`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use scoutflow_global_planner::GlobalPlannerKind;
use scoutflow_runner::replay::{Node, Recording, ReplayReport, replay};
use scoutflow_vehicle::ModelKind;

use crate::record::{MAP_ATTACHMENT, Settings};

/// Replay a recording: each node fed its recorded inputs, its outputs compared.
///
/// Builds fresh operators from the recording's settings and map (attached to the recording),
/// gives each one, tick by tick, what it received in the recording (open loop: the simulator
/// the recorded commands, the map manager the recorded poses and plans, the global planner the
/// recorded questions, the local planner the recorded observations, low-level control the
/// recorded setpoints) and compares every output with the recorded one, bit for bit. Prints per
/// node the inputs given, the outputs equal and the first difference (tick, edge, field, both
/// values); a node stops at its first difference.
///
/// With nothing replaced every node must reproduce the recording: exit status 1 if one does
/// not. `--replace NODE` runs that node with other settings (the flags below) and shows where
/// it departs; the others must still be identical.
///
/// Examples:
///   scoutflow run --map maps/case1-one-obstacle.yaml --noisy --record out/case1.mcap
///   scoutflow replay out/case1.mcap
///   scoutflow replay out/case1.mcap --replace local-planner --guard
///   scoutflow replay out/case1.mcap --replace local-planner \
///       --search-policy policies/search-iris-dart-obstacle.onnx
///   scoutflow replay out/case1.mcap --replace global-planner --global greedy
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct ReplayArgs {
    /// The recording (`scoutflow run --record`).
    pub file: PathBuf,
    /// Run this node with other settings: local-planner (--search-policy, --transit-policy,
    /// --guard, --lanes), global-planner (--global), map-manager (--threshold), simulator
    /// (--model). Repeat for more nodes.
    #[arg(long, value_parser = Node::parse)]
    pub replace: Vec<Node>,
    /// The replaced local planner's search policies (ONNX with sidecar); none: scripted.
    #[arg(long)]
    pub search_policy: Vec<PathBuf>,
    /// The replaced local planner's transit policy; none: scripted.
    #[arg(long)]
    pub transit_policy: Option<PathBuf>,
    /// The replaced local planner with the guard.
    #[arg(long)]
    pub guard: bool,
    /// The replaced local planner with the lane search for rooms without a policy.
    #[arg(long)]
    pub lanes: bool,
    /// The replaced global planner.
    #[arg(long)]
    pub global: Option<GlobalPlannerKind>,
    /// The replaced map manager's search threshold.
    #[arg(long)]
    pub threshold: Option<f64>,
    /// The replaced simulator's vehicle model.
    #[arg(long)]
    pub model: Option<ModelKind>,
    /// Replay at this many times the recorded speed (1: as recorded); none: as fast as the
    /// machine allows.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A recording read back: its settings, its map file and its edges.
pub struct Loaded {
    /// The settings it was recorded with.
    pub settings: Settings,
    /// The map file's text.
    pub map_text: String,
    /// Its edges, tick by tick.
    pub recording: Recording,
}

/// Reads a recording made by `scoutflow run --record`.
pub fn load(path: &std::path::Path) -> anyhow::Result<Loaded> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let what = || format!("{} is not a readable MCAP recording", path.display());
    let summary = mcap::Summary::read(&bytes)
        .with_context(what)?
        .with_context(|| {
            format!(
                "{}: no summary section (was the recording finished?)",
                path.display()
            )
        })?;
    let mut settings = None;
    for index in &summary.metadata_indexes {
        let m = mcap::read::metadata(&bytes, index).with_context(what)?;
        if m.name == "scoutflow" {
            let text = m
                .metadata
                .get("settings")
                .with_context(|| format!("{}: its metadata has no settings", path.display()))?;
            settings = Some(
                serde_json::from_str::<Settings>(text)
                    .with_context(|| format!("{}: its settings", path.display()))?,
            );
        }
    }
    let settings = settings.with_context(|| {
        format!(
            "{}: no scoutflow metadata (not a scoutflow recording)",
            path.display()
        )
    })?;
    let mut map_text = None;
    for index in &summary.attachment_indexes {
        let a = mcap::read::attachment(&bytes, index).with_context(what)?;
        if a.name == MAP_ATTACHMENT {
            map_text = Some(a.data.to_vec());
        }
    }
    let map_text = map_text
        .with_context(|| format!("{}: no map attached ({MAP_ATTACHMENT})", path.display()))?;
    let sha = scoutflow_policy::sha256_hex(&map_text);
    anyhow::ensure!(
        sha == settings.map_sha256,
        "{}: the attached map's sha256 {sha} is not the recorded {}",
        path.display(),
        settings.map_sha256
    );
    let map_text = String::from_utf8(map_text)
        .with_context(|| format!("{}: the attached map is not text", path.display()))?;
    let mut recording = Recording::default();
    for msg in mcap::MessageStream::new(&bytes).with_context(what)? {
        let msg = msg.with_context(what)?;
        let topic = msg.channel.topic.as_str();
        let value: serde_json::Value = serde_json::from_slice(&msg.data)
            .with_context(|| format!("{}: a message on {topic} is not JSON", path.display()))?;
        let t = value
            .get("t")
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(msg.log_time as f64 * 1e-9);
        recording
            .push(topic, u64::from(msg.sequence), t, value)
            .with_context(|| format!("{}", path.display()))?;
    }
    Ok(Loaded {
        settings,
        map_text,
        recording,
    })
}

/// Runs the subcommand.
pub fn run(args: &ReplayArgs) -> anyhow::Result<ExitCode> {
    let lp_flags =
        !args.search_policy.is_empty() || args.transit_policy.is_some() || args.guard || args.lanes;
    for (given, node, flag) in [
        (
            lp_flags,
            Node::LocalPlanner,
            "--search-policy, --transit-policy, --guard or --lanes",
        ),
        (args.global.is_some(), Node::GlobalPlanner, "--global"),
        (args.threshold.is_some(), Node::MapManager, "--threshold"),
        (args.model.is_some(), Node::Simulator, "--model"),
    ] {
        anyhow::ensure!(
            !given || args.replace.contains(&node),
            "{flag} changes the {node}: add --replace {node}"
        );
    }
    anyhow::ensure!(
        !args.replace.contains(&Node::LowLevelControl),
        "low-level-control has no settings to replace"
    );
    if let Some(s) = args.speed {
        anyhow::ensure!(
            s.is_finite() && s > 0.0,
            "--speed {s}: give a positive factor"
        );
    }
    if let Some(t) = args.threshold {
        anyhow::ensure!(t > 0.0 && t <= 1.0, "--threshold {t} is not in (0, 1]");
    }
    let loaded = load(&args.file)?;
    let mut s = loaded.settings.clone();
    let map = scoutflow_map::parse_map(&loaded.map_text, MAP_ATTACHMENT)
        .with_context(|| format!("{}: the attached map", args.file.display()))?;
    let replaced = |n: Node| args.replace.contains(&n);
    if replaced(Node::GlobalPlanner) {
        s.global_planner = args.global.unwrap_or(s.global_planner);
    }
    if replaced(Node::MapManager) {
        s.threshold = args.threshold.unwrap_or(s.threshold);
    }
    if replaced(Node::Simulator) {
        s.model = args.model.unwrap_or(s.model);
    }
    let cfg = crate::run::mission_config(map, &s);
    let (lp, lp_name) = if replaced(Node::LocalPlanner) {
        crate::run::local_planner(
            &args.search_policy,
            args.transit_policy.as_deref(),
            args.guard,
            args.lanes,
            cfg.limits,
            s.view_radius_m,
        )?
    } else {
        let search = s
            .search_policy
            .iter()
            .map(|p| p.checked())
            .collect::<anyhow::Result<Vec<_>>>()?;
        let transit = s.transit_policy.as_ref().map(|p| p.checked()).transpose()?;
        crate::run::local_planner(
            &search,
            transit.as_deref(),
            s.guard,
            s.lanes,
            cfg.limits,
            s.view_radius_m,
        )?
    };
    let start = Instant::now();
    let mut pace = |t: f64| {
        if let Some(speed) = args.speed {
            let due = Duration::from_secs_f64((t / speed).max(0.0));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    };
    let report = replay(
        &cfg,
        lp,
        &loaded.recording,
        &Node::ALL,
        &args.replace,
        &mut pace,
    )
    .with_context(|| format!("replaying {}", args.file.display()))?;
    let wall = start.elapsed().as_secs_f64();
    if args.json {
        println!("{}", report_json(&report, &lp_name, wall));
    } else {
        print_report(&args.file, &loaded, &report, &lp_name, wall);
    }
    if report.unreplaced_identical() {
        Ok(ExitCode::SUCCESS)
    } else {
        let names: Vec<&str> = report
            .nodes
            .iter()
            .filter(|n| !n.replaced && n.first.is_some())
            .map(|n| n.node.name())
            .collect();
        eprintln!(
            "error: {} did not reproduce the recording ({} replaced)",
            names.join(", "),
            if args.replace.is_empty() {
                "nothing".to_string()
            } else {
                args.replace
                    .iter()
                    .map(|n| n.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        );
        Ok(ExitCode::from(1))
    }
}

fn report_json(report: &ReplayReport, lp_name: &str, wall_s: f64) -> serde_json::Value {
    let nodes: Vec<serde_json::Value> = report
        .nodes
        .iter()
        .map(|n| {
            serde_json::json!({
                "node": n.node.name(),
                "replaced": n.replaced,
                "inputs": n.inputs,
                "equal": n.equal,
                "differing": n.differing,
                "identical": n.first.is_none(),
                "first_difference": n.first.as_ref().map(|d| serde_json::json!({
                    "tick": d.tick, "t": d.t, "edge": d.edge, "field": d.field,
                    "recorded": d.recorded, "replayed": d.replayed,
                })),
            })
        })
        .collect();
    serde_json::json!({
        "ticks": report.ticks,
        "local_planner": lp_name,
        "wall_s": wall_s,
        "identical": report.nodes.iter().all(|n| n.first.is_none()),
        "nodes": nodes,
    })
}

fn print_report(
    file: &std::path::Path,
    loaded: &Loaded,
    report: &ReplayReport,
    lp_name: &str,
    wall_s: f64,
) {
    let s = &loaded.settings;
    println!(
        "replay of {}: {} ticks ({:.1} s simulated), {} messages; {} seed {}{}, {} model, recorded with {}; replayed in {wall_s:.2} s",
        file.display(),
        report.ticks,
        loaded.recording.ticks.last().map_or(0.0, |t| t.t),
        loaded.recording.messages(),
        s.map,
        s.seed,
        if s.noisy { " noisy" } else { "" },
        s.model,
        s.local_planner,
    );
    println!(
        "{:<34} {:>8} {:>8}  first difference",
        "node", "inputs", "equal"
    );
    for n in &report.nodes {
        let name = if n.replaced {
            if n.node == Node::LocalPlanner {
                format!("{} ({lp_name})", n.node)
            } else {
                format!("{} (replaced)", n.node)
            }
        } else {
            n.node.name().to_string()
        };
        let first = match &n.first {
            None => "none: identical".to_string(),
            Some(d) if n.differing > 1 => format!(
                "{d}; {} of {} outputs differ",
                n.differing,
                n.differing + n.equal
            ),
            Some(d) => d.to_string(),
        };
        println!("{name:<34} {:>8} {:>8}  {first}", n.inputs, n.equal);
    }
}
