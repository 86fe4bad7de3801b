//! `scoutflow launch`, `scoutflow node` and `scoutflow ground-station`: the launched dataflow.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use scoutflow_graph::{ClockMode, Overrides, PoseKind, load_graph};
use scoutflow_launch::Shutdown;
use scoutflow_launch::hosts::{NodeRun, run_node};
use scoutflow_launch::supervisor::{LaunchOptions, launch};
use scoutflow_transport::{ZenohMode, ZenohOptions};

/// Values that replace the graph's, for one launch.
#[derive(Args, Debug, Clone)]
pub struct OverrideArgs {
    /// Mission name (names the Zenoh keys and shared-memory files; two launches on one machine
    /// need two names).
    #[arg(long)]
    pub mission: Option<String>,
    /// Map file instead of the graph's `world.map` (relative to the current folder).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Seed instead of the graph's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Pose estimates: clean or noisy, instead of the graph's.
    #[arg(long)]
    pub pose: Option<PoseKind>,
    /// Zenoh endpoint of the launcher's router instead of the graph's `network.listen`, for
    /// example tcp/127.0.0.1:7450.
    #[arg(long)]
    pub listen: Option<String>,
    /// Clock: lockstep (as fast as the machine allows, same result as `scoutflow run`) or
    /// realtime.
    #[arg(long)]
    pub clock: Option<ClockMode>,
    /// Mission time limit, simulated seconds.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Vehicles of a fleet graph (its `fleet.vehicles`; 1 to 64, the map needs as many start
    /// poses), for example `scoutflow launch dataflow-fleet.yaml --vehicles 8 --map
    /// maps/floor-12.yaml`.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub vehicles: Option<u32>,
}

impl OverrideArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            mission: self.mission.clone(),
            map: self.map.clone(),
            seed: self.seed,
            pose: self.pose,
            listen: self.listen.clone(),
            clock_mode: self.clock,
            time_limit_s: self.time_limit,
            vehicles: self.vehicles,
        }
    }
}

/// Launch a dataflow graph: every node a process, supervised.
///
/// The graph is checked first (nothing starts when it is refused; every problem is named with
/// its line). Then the launcher opens the Zenoh router at `network.listen`, starts each node,
/// prints their health, restarts nodes per their `restart` policy, and ends with the mission:
/// exit 0 when every room was searched, 2 when the mission did not complete, 1 when a node
/// failed for good, 130 on Ctrl-C / SIGTERM (every node is stopped and the shared-memory files
/// are removed in every case). A MAVLink vehicle (docs/mavlink.md) adds 3 when its autopilot
/// was lost, 4 when it would not fly (on the ground without takeoff: true, a mode it may not
/// take over, a refused request), 5 when someone else took the vehicle; the cause is printed
/// and in the run folder's mavlink.json.
///
///   scoutflow launch dataflow.yaml
///   scoutflow launch dataflow.yaml --pose noisy --seed 3 --trace out/launched.jsonl
///   scoutflow launch dataflow.yaml --clock realtime
///   scoutflow launch dataflow-fleet.yaml --pose noisy --seed 3      (four vehicles, lockstep)
///   scoutflow launch dataflow-fleet.yaml --vehicles 8 --map maps/floor-12.yaml
///
/// A fleet graph (`fleet:`, dataflow-fleet.yaml) replicates its vehicle template N times; its
/// trace in lockstep is the in-process swarm's (`scoutflow run --vehicles N --trace`) byte for
/// byte, and summary.json holds the swarm's summary.
#[derive(Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct LaunchArgs {
    /// The graph file.
    #[arg(default_value = "dataflow.yaml")]
    pub graph: PathBuf,
    #[command(flatten)]
    pub overrides: OverrideArgs,
    /// Write the simulator's trace here (JSON lines, as `scoutflow run --trace`).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Folder for the run's files: summary.json, loop.json, logs/NODE.log (`scoutflow logs`),
    /// journal/ (what a restarted map manager replays); default a fresh folder under /tmp.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Seconds between health lines (0: none).
    #[arg(long, default_value_t = 5.0)]
    pub health_every: f64,
    /// Do not relay the nodes' output.
    #[arg(long)]
    pub quiet: bool,
    /// Print the launch report (summary, nodes, memory) as one JSON object at the end.
    #[arg(long)]
    pub json: bool,
    /// Launch even when a room cannot be reached from the graph's start (`scoutflow
    /// check-map`: a door narrower than the body diameter plus 2 x 0.2 m, or no path with the
    /// clearance); the reasons are printed as warnings.
    #[arg(long)]
    pub allow_unreachable: bool,
    /// Start only this machine's nodes (a machine id of the graph): one launch per host, the
    /// ground's opening the router, each vehicle's joining it with --connect.
    #[arg(long, value_name = "ID")]
    pub machine: Option<String>,
    /// Join the router of the ground host's launch (tcp/HOST:PORT, its network.listen or
    /// --listen) instead of opening one here; needs --machine.
    #[arg(long, value_name = "ENDPOINT", requires = "machine")]
    pub connect: Option<String>,
    /// Record what every built-in node's outputs send (in memory, iceoryx2 or Zenoh: each
    /// process logs its own sends), merged at the end into this MCAP file: one channel per
    /// output (`/<node>/<output>`), JSON decoded from the wire with the kind's name as schema,
    /// stamped with the send's wall time; the graph and map files attached. With --machine,
    /// this host's nodes.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// The graph's ground-station node serves the mission live over Foxglove's WebSocket
    /// protocol at HOST:PORT (each vehicle's status, pose and hazard rays; open Foxglove,
    /// "Open connection", ws://HOST:PORT). Loopback unless you name another address; bare
    /// --foxglove is 127.0.0.1:8765.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765", value_parser = scoutflow_launch::live::parse_addr)]
    pub foxglove: Option<(std::net::IpAddr, u16)>,
}

/// Runs `launch`.
pub fn run_launch(args: &LaunchArgs) -> anyhow::Result<ExitCode> {
    scoutflow_transport::init_iceoryx2_logging();
    let shutdown = Shutdown::on_signals().context("installing the signal handlers")?;
    let opts = LaunchOptions {
        graph: args.graph.clone(),
        overrides: args.overrides.overrides(),
        run_dir: args.run_dir.clone(),
        trace: args.trace.clone(),
        health_every: (args.health_every > 0.0).then(|| Duration::from_secs_f64(args.health_every)),
        relay_output: !args.quiet,
        allow_unreachable: args.allow_unreachable,
        machine: args.machine.clone(),
        connect: args.connect.clone(),
        record: args.record.is_some(),
        foxglove: args.foxglove.map(|(ip, port)| match ip {
            std::net::IpAddr::V6(_) => format!("[{ip}]:{port}"),
            std::net::IpAddr::V4(_) => format!("{ip}:{port}"),
        }),
    };
    let report = launch(&opts, &shutdown)?;
    if let Some(path) = &args.record {
        let graph = load_graph(&args.graph, &args.overrides.overrides())?;
        crate::record::write_launch(path, &report, &args.graph, &graph)?;
    }
    let mem: Vec<String> = report
        .nodes
        .iter()
        .map(|n| {
            format!(
                "{} {}",
                n.id,
                n.peak_rss_kib
                    .map_or("?".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0))
            )
        })
        .collect();
    eprintln!("launch: peak resident memory: {}", mem.join(", "));
    if let Some(s) = &report.summary {
        let rtf = s["sim_time_s"].as_f64().unwrap_or(0.0) / report.wall_s.max(1e-9);
        eprintln!(
            "launch: {:.1} s simulated in {:.2} s wall including start-up ({rtf:.0}x real time)",
            s["sim_time_s"].as_f64().unwrap_or(0.0),
            report.wall_s
        );
    }
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    eprintln!("launch: exit {}", report.exit_code);
    Ok(ExitCode::from(u8::try_from(report.exit_code).unwrap_or(1)))
}

/// Run one node of a graph (the launcher starts these; run by hand to debug one node).
#[derive(Args, Debug)]
pub struct NodeArgs {
    /// The graph file.
    #[arg(long)]
    pub graph: PathBuf,
    /// The node id.
    #[arg(long, required_unless_present = "group", conflicts_with = "group")]
    pub node: Option<String>,
    /// A process group of the graph (`group:`): its nodes run in this process (its step
    /// machines on one thread, the others on threads of their own).
    #[arg(long)]
    pub group: Option<String>,
    /// Folder for the run's files.
    #[arg(long)]
    pub run_dir: PathBuf,
    /// Trace file of the simulator.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: OverrideArgs,
    /// Log every send of this node's outputs to RUN/record/ (`launch --record`).
    #[arg(long)]
    pub record: bool,
    /// A ground-station node: serve its live view over Foxglove's protocol at HOST:PORT.
    #[arg(long, value_name = "HOST:PORT", value_parser = scoutflow_launch::live::parse_addr)]
    pub foxglove: Option<(std::net::IpAddr, u16)>,
}

/// Runs `node`.
pub fn run_node_cmd(args: &NodeArgs) -> anyhow::Result<ExitCode> {
    scoutflow_transport::init_iceoryx2_logging();
    let shutdown = Shutdown::on_signals().context("installing the signal handlers")?;
    shutdown
        .stop_when_orphaned()
        .context("watching the launcher")?;
    let graph = Arc::new(load_graph(&args.graph, &args.overrides.overrides())?);
    if args.record {
        let name = args
            .group
            .as_ref()
            .or(args.node.as_ref())
            .map_or("node", |s| s.as_str());
        scoutflow_launch::sendlog::start(&scoutflow_launch::sendlog::dir(&args.run_dir), name)?;
    }
    let code = match (&args.node, &args.group) {
        (_, Some(group)) => scoutflow_launch::hosts::run_group(
            &graph,
            group,
            &args.run_dir,
            args.trace.clone(),
            &shutdown,
        )
        .with_context(|| format!("group {group}")),
        (Some(node), None) => {
            let run = NodeRun {
                graph,
                node: node.clone(),
                run_dir: args.run_dir.clone(),
                trace: args.trace.clone(),
                bus: None,
                foxglove: args.foxglove,
            };
            run_node(&run, &shutdown).with_context(|| format!("node {node}"))
        }
        (None, None) => Err(anyhow::anyhow!("give --node ID or --group NAME")),
    };
    scoutflow_launch::sendlog::flush();
    Ok(ExitCode::from(u8::try_from(code?).unwrap_or(1)))
}

/// Follow a mission from anywhere on the network: vehicles coming and going, per-room progress.
///
/// Connects to the launcher's Zenoh router (the graph's `network.listen`) or to any peer of the
/// mission, asks for the mission state, then prints what the vehicles report.
///
///   scoutflow ground-station --connect tcp/127.0.0.1:7447
///   scoutflow ground-station --connect tcp/10.0.0.5:7447 --mission demo --print-every 5
#[derive(Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct GroundStationArgs {
    /// Zenoh endpoint to connect to, for example tcp/HOST:7447 (repeat for several).
    #[arg(long, required = true)]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on as well, for example tcp/0.0.0.0:7448.
    #[arg(long)]
    pub listen: Vec<String>,
    /// Mission name.
    #[arg(long, default_value = "demo")]
    pub mission: String,
    /// Seconds of mission time between progress lines.
    #[arg(long, default_value_t = 10.0)]
    pub print_every: f64,
    /// Stop after this many wall seconds (default: until Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
    /// A swarm's map file: also hold the swarm's merged map (gathered whole from the vehicles
    /// when the station starts or comes back, then followed from their deltas).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// With --map: vehicles in the swarm (messages naming others are refused).
    #[arg(long, default_value_t = 64)]
    pub vehicles: u16,
    /// Serve a live page (`/`), the JSON status (`/status`, and pushed as server-sent events on
    /// `/events`) and the mission orders (`POST /mission/start`, `/mission/abort`, with the
    /// token) on this address, for example 127.0.0.1:8080. The page's URL with its token is
    /// printed at start-up.
    #[arg(long)]
    pub http: Option<String>,
    /// With --http: the token that mission orders must carry (`Authorization: Bearer TOKEN`),
    /// 16 to 128 characters of A-Z a-z 0-9 . _ ~ -, for scripts that need to know it in
    /// advance. Without it a random 128-bit token is made at start-up and printed.
    #[arg(long, env = "SCOUTFLOW_HTTP_TOKEN", hide_env_values = true,
          value_parser = parse_http_token, value_name = "TOKEN")]
    pub http_token: Option<String>,
    /// Join a secured swarm (`scoutflow swarm --tls DIR`) with the certificates in this folder
    /// (ca.pem, ground.pem, ground.key; docs/security.md): a mutual-TLS client of the router,
    /// the one member allowed to send mission orders. `--connect` must be `quic/HOST:PORT`.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Serve what the station hears live over Foxglove's WebSocket protocol at HOST:PORT:
    /// each vehicle's status (`/uav<id>/status`), pose estimate (`/uav<id>/pose`,
    /// foxglove.PoseInFrame) and hazard rays (`/uav<id>/hazards`, foxglove.LaserScan).
    /// Loopback unless you name another address; bare --foxglove is 127.0.0.1:8765.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765", value_parser = scoutflow_launch::live::parse_addr)]
    pub foxglove: Option<(std::net::IpAddr, u16)>,
}

/// `--http-token`'s check.
fn parse_http_token(token: &str) -> Result<String, String> {
    scoutflow_launch::http_status::check_token(token).map(|()| token.to_string())
}

/// Runs `ground-station`.
pub fn run_ground_station(args: &GroundStationArgs) -> anyhow::Result<ExitCode> {
    let shutdown = Shutdown::on_signals().context("installing the signal handlers")?;
    let swarm = match &args.map {
        Some(path) => {
            let map = scoutflow_map::load_map(path)?;
            let world = scoutflow_world::World::new(map, scoutflow_world::WorldConfig::default());
            Some(scoutflow_launch::ground::SwarmMapOptions {
                world: Arc::new(world),
                vehicles: args.vehicles,
            })
        }
        None => None,
    };
    let opts = ZenohOptions {
        // A client of the router reaches the vehicles' map queryables; a peer did not
        // (docs/transport.md). A secured station is always a client of the router.
        mode: if (swarm.is_some() && args.listen.is_empty()) || args.tls.is_some() {
            ZenohMode::Client
        } else {
            ZenohMode::Peer
        },
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        multicast_scouting: false,
        lease_ms: None,
    };
    let until = args
        .duration
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    // The variable may be set for every run; the flag without --http is a mistake.
    if args.http.is_none()
        && args.http_token.is_some()
        && std::env::var_os("SCOUTFLOW_HTTP_TOKEN").is_none()
    {
        anyhow::bail!("--http-token needs --http (the address to serve the live page on)");
    }
    let http = match &args.http {
        Some(addr) => {
            let server = scoutflow_launch::http_status::StatusServer::start_with_token(
                addr,
                args.http_token.as_deref(),
            )
            .with_context(|| format!("serving HTTP on {addr}"))?;
            let a = server.addr();
            // A token the operator chose is not echoed into logs; a fresh one must be shown.
            let token = if args.http_token.is_some() {
                "<your --http-token>"
            } else {
                server.token()
            };
            println!("ground station: live page http://{a}/#token={token}");
            println!(
                "ground station: JSON status http://{a}/status, pushed on http://{a}/events ({}); \
                 mission orders (POST /mission/start, /mission/abort) need 'Authorization: Bearer {token}'",
                if server.views_need_token() {
                    "these need the token too: not a loopback address"
                } else {
                    "open on loopback"
                }
            );
            Some(server)
        }
        None => None,
    };
    let mut live = args
        .foxglove
        .map(scoutflow_launch::live::LiveServer::start)
        .transpose()?;
    let session = match &args.tls {
        Some(dir) => scoutflow_transport::SecureLink::in_dir(
            dir,
            scoutflow_transport::LinkRole::GroundStation,
        )
        .open(&opts)
        .map_err(anyhow::Error::from),
        None => opts.open().map_err(anyhow::Error::from),
    }
    .with_context(|| format!("joining Zenoh at {:?}", opts.connect))?;
    let gs = scoutflow_launch::ground::follow(
        session,
        &opts,
        &args.mission,
        args.print_every,
        until,
        &shutdown,
        swarm.as_ref(),
        http.as_ref(),
        live.as_mut(),
    )?;
    println!(
        "ground station: saw {} vehicle(s){}",
        gs.vehicles().len(),
        gs.mission_state()
            .map(|s| format!("; mission {:?}", s.phase))
            .unwrap_or_default()
    );
    Ok(ExitCode::SUCCESS)
}
