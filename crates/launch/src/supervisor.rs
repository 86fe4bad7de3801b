//! `scoutflow launch`: one graph file, every node a process, supervised.
//!
//! The launcher validates the graph (nothing starts when it is refused), removes what a crashed
//! earlier run of the same mission left in shared memory, opens the Zenoh router every node
//! connects to, starts the nodes, relays their output (each line prefixed with the node id),
//! prints their health, restarts a node that dies when its policy says so, and ends when the
//! clock source ends (the mission's result) or on Ctrl-C / SIGTERM: every node gets SIGTERM,
//! then SIGKILL after a grace period, and the vehicles' shared-memory files are removed.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use scoutflow_graph::{Graph, MachineRole, Overrides, Program, RestartPolicy, load_graph};
use scoutflow_transport::{VehicleScope, ZenohMode, ZenohOptions, clean_domain, leftover_files};
use serde::Serialize;

use crate::{EXIT_INTERRUPTED, Shutdown};

/// Exit code of the launcher when a node failed and was not restarted.
pub const EXIT_NODE_FAILED: i32 = 1;
/// Grace period between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

/// What to launch and how.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// The graph file.
    pub graph: PathBuf,
    /// Values that replace the graph's (mission name, map, seed, pose, listen endpoint, ...).
    pub overrides: Overrides,
    /// Folder for the run's files (`summary.json`); a fresh temporary folder when `None`.
    pub run_dir: Option<PathBuf>,
    /// Trace file of the simulator, replacing the graph's.
    pub trace: Option<PathBuf>,
    /// How often the health line is printed (`None`: never).
    pub health_every: Option<Duration>,
    /// Relay the nodes' output (prefixed with their ids).
    pub relay_output: bool,
    /// Launch even when a room cannot be reached from the graph's start
    /// (`scoutflow_world::reach::preflight`; the reasons are printed as warnings).
    pub allow_unreachable: bool,
    /// Start only the nodes of this machine of the graph (`None`: every node, on this host).
    pub machine: Option<String>,
    /// Join the router of another host's launch at this endpoint instead of opening one here
    /// (with `machine`): this host's nodes connect to it.
    pub connect: Option<String>,
    /// Every built-in node logs what its outputs send to `RUN/record/` ([`crate::sendlog`]).
    pub record: bool,
    /// The graph's ground-station node serves its live view over Foxglove's protocol here
    /// (`HOST:PORT`, [`crate::live`]).
    pub foxglove: Option<String>,
}

/// How long a launch that runs no clock source waits for the vehicles of its mission to join
/// before it gives up.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(300);

/// How long a launch that follows vehicles elsewhere waits for one that left without saying it
/// was done to come back (its map manager restarting) before it counts it gone.
pub const REJOIN_GRACE: Duration = Duration::from_secs(10);

/// A launch without the clock source: it ends when every vehicle it does not run has joined
/// (its liveliness token) and left again, completed when each one's last status said done. A
/// vehicle that leaves without having said so may be restarting a node: it counts as gone
/// after [`REJOIN_GRACE`].
struct Follower {
    watcher: scoutflow_transport::VehicleWatcher,
    statuses: scoutflow_transport::WireSubscriber<scoutflow_transport::VehicleStatus>,
    vehicles: std::collections::BTreeMap<u32, Followed>,
    since: Instant,
    last_note: Instant,
}

/// What a [`Follower`] knows of one vehicle.
#[derive(Debug, Clone, Copy, Default)]
struct Followed {
    /// It joined (its token or a status came).
    seen: bool,
    /// When its token went, while it is gone.
    gone_since: Option<Instant>,
    /// Its last status said the mission is done.
    done: bool,
}

impl Followed {
    /// Whether it has left for good: it said it was done, or stayed away past the grace.
    fn left(&self) -> bool {
        self.seen
            && self
                .gone_since
                .is_some_and(|since| self.done || since.elapsed() >= REJOIN_GRACE)
    }
}

impl Follower {
    fn new(
        session: &zenoh::Session,
        mission: &str,
        vehicles: impl IntoIterator<Item = u32>,
    ) -> anyhow::Result<Self> {
        let keys = scoutflow_transport::MissionKeys::new(mission)?;
        Ok(Self {
            watcher: scoutflow_transport::VehicleWatcher::declare(session, &keys)?,
            statuses: scoutflow_transport::WireSubscriber::declare(
                session,
                &keys.every_vehicle("status"),
            )?,
            vehicles: vehicles
                .into_iter()
                .map(|v| (v, Followed::default()))
                .collect(),
            since: Instant::now(),
            last_note: Instant::now(),
        })
    }

    /// The launch's exit code once the mission is over here.
    fn poll(&mut self, join_hint: &str) -> anyhow::Result<Option<i32>> {
        while let Some((_, st)) = self.statuses.recv_timeout(Duration::ZERO)? {
            if let Some(v) = self.vehicles.get_mut(&st.vehicle_id) {
                v.seen = true;
                v.done = st.mode == scoutflow_transport::VehicleMode::Done;
            }
        }
        while let Some(p) = self.watcher.recv_timeout(Duration::ZERO)? {
            if let Some(v) = self.vehicles.get_mut(&p.vehicle_id) {
                if p.alive {
                    if v.gone_since.is_some() {
                        eprintln!("launch: vehicle {} is back", p.vehicle_id);
                    }
                    v.seen = true;
                    v.gone_since = None;
                } else if v.seen {
                    v.gone_since = Some(Instant::now());
                    eprintln!("launch: vehicle {} left the mission", p.vehicle_id);
                }
            }
        }
        if self.vehicles.values().all(Followed::left) {
            let done = self.vehicles.values().all(|v| v.done);
            eprintln!(
                "launch: every vehicle of the mission has left ({})",
                if done { "completed" } else { "not completed" }
            );
            return Ok(Some(if done { 0 } else { 2 }));
        }
        let waiting = self.vehicles.values().filter(|v| !v.seen).count();
        if waiting > 0 && self.last_note.elapsed() >= Duration::from_secs(10) {
            self.last_note = Instant::now();
            let names: Vec<String> = self
                .vehicles
                .iter()
                .filter(|(_, v)| !v.seen)
                .map(|(n, _)| format!("uav {n}"))
                .collect();
            eprintln!(
                "launch: waiting for {} to join ({join_hint})",
                names.join(", ")
            );
        }
        if waiting == self.vehicles.len() && self.since.elapsed() >= JOIN_TIMEOUT {
            eprintln!(
                "launch: no vehicle joined in {} s ({join_hint}); stopping",
                JOIN_TIMEOUT.as_secs()
            );
            return Ok(Some(EXIT_NODE_FAILED));
        }
        Ok(None)
    }
}

/// What became of one node.
#[derive(Debug, Clone, Serialize)]
pub struct NodeReport {
    /// Node id.
    pub id: String,
    /// Times it was restarted.
    pub restarts: u32,
    /// Its last exit status (`None`: stopped by the launcher, or still running at the end).
    pub exit_code: Option<i32>,
    /// Peak resident memory seen, kibibytes (`VmHWM`).
    pub peak_rss_kib: Option<u64>,
}

/// What a launch did.
#[derive(Debug, Clone, Serialize)]
pub struct LaunchReport {
    /// The launcher's exit code: the clock source's (0 completed, 2 not completed; a MAVLink
    /// vehicle's 3 autopilot lost, 4 would not fly, 5 preempted), 1 when a node failed and
    /// stayed down, 130 when interrupted.
    pub exit_code: i32,
    /// The mission summary the simulator wrote, if it did.
    pub summary: Option<serde_json::Value>,
    /// The loop timing the simulator wrote, if it did.
    pub loop_stats: Option<crate::hosts::LoopStats>,
    /// How a MAVLink vehicle's mission ended (its `mavlink.json`), if the graph flies one.
    pub mavlink: Option<crate::mavlink_host::MavlinkEnd>,
    /// Every node.
    pub nodes: Vec<NodeReport>,
    /// Wall time of the whole launch, seconds (starting included).
    pub wall_s: f64,
    /// Shared-memory files left after the cleanup (should be none).
    pub leftover_files: Vec<PathBuf>,
    /// The run folder.
    pub run_dir: PathBuf,
}

struct Running {
    id: String,
    command: Vec<String>,
    program: PathBuf,
    child: Option<Child>,
    restarts: u32,
    max_restarts: u32,
    policy: RestartPolicy,
    exit_code: Option<i32>,
    peak_rss_kib: Option<u64>,
    started: Instant,
    /// A node whose work ends with the mission (a fleet's swarm vehicle): its exit with 0 or
    /// [`crate::EXIT_NOT_COMPLETED`] is its end, not a failure.
    ends_with_mission: bool,
    /// It ended that way.
    finished: bool,
    /// It is (or, a process group, holds) the clock source: its end is the mission's.
    has_clock: bool,
    /// Its log file (`RUN/logs/NODE.log`).
    log: PathBuf,
    /// When the launch began (the logs' clock).
    t0: Instant,
}

/// Copies a node's output, line by line, into its log (`RUN/logs/NODE.log`, each line stamped
/// with the seconds since the launch began and its stream) and, with `echo`, to the launcher's
/// own output behind `[NODE]`.
fn relay(
    id: String,
    stream: impl Read + Send + 'static,
    err: bool,
    log: Option<Arc<Mutex<std::fs::File>>>,
    t0: Instant,
    echo: bool,
) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines() {
            let Ok(line) = line else { break };
            if let Some(log) = &log {
                let tag = if err { "err" } else { "out" };
                let stamp = t0.elapsed().as_secs_f64();
                let mut f = log
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                // A full disk loses log lines, never the mission.
                let _ = writeln!(f, "{stamp:10.3} {tag} {line}");
            }
            if !echo {
                continue;
            }
            if err {
                eprintln!("[{id}] {line}");
            } else {
                println!("[{id}] {line}");
            }
        }
    });
}

/// The folder of a run's per-node logs.
pub fn logs_dir(run_dir: &Path) -> PathBuf {
    run_dir.join("logs")
}

/// Peak resident memory of a process, kibibytes, from `/proc/PID/status`.
pub fn peak_rss_kib(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The command-line flags that carry `o` to a node process.
pub fn override_args(o: &Overrides) -> Vec<String> {
    let mut a = Vec::new();
    let mut push = |flag: &str, v: String| {
        a.push(flag.to_string());
        a.push(v);
    };
    if let Some(m) = &o.mission {
        push("--mission", m.clone());
    }
    if let Some(m) = &o.map {
        push("--map", m.display().to_string());
    }
    if let Some(s) = o.seed {
        push("--seed", s.to_string());
    }
    if let Some(p) = o.pose {
        push("--pose", p.to_string());
    }
    if let Some(l) = &o.listen {
        push("--listen", l.clone());
    }
    if let Some(c) = o.clock_mode {
        push("--clock", c.to_string());
    }
    if let Some(t) = o.time_limit_s {
        push("--time-limit", t.to_string());
    }
    if let Some(v) = o.vehicles {
        push("--vehicles", v.to_string());
    }
    a
}

fn status_text(s: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(sig)) => Signal::try_from(sig)
            .map(|s| format!("signal {s}"))
            .unwrap_or_else(|_| format!("signal {sig}")),
        _ => "an unknown status".to_string(),
    }
}

fn vehicle_scopes(graph: &Graph) -> anyhow::Result<Vec<VehicleScope>> {
    graph
        .machines
        .iter()
        .filter(|m| m.role == MachineRole::Vehicle)
        .filter_map(|m| m.vehicle)
        .map(|v| VehicleScope::new(&graph.mission, v).map_err(Into::into))
        .collect()
}

impl Running {
    fn spawn(&mut self, relay_output: bool) -> anyhow::Result<()> {
        let mut cmd = Command::new(&self.program);
        cmd.args(&self.command)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting node {} ({})", self.id, self.program.display()))?;
        // A log that cannot be opened is said once; the node runs without it.
        let log = match std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)
        {
            Ok(mut f) => {
                let t = self.t0.elapsed().as_secs_f64();
                let pid = child.id();
                let _ = if self.restarts == 0 {
                    writeln!(f, "{t:10.3} launch started (pid {pid})")
                } else {
                    writeln!(
                        f,
                        "{t:10.3} launch restarted (pid {pid}, restart {} of {})",
                        self.restarts, self.max_restarts
                    )
                };
                Some(Arc::new(Mutex::new(f)))
            }
            Err(e) => {
                eprintln!(
                    "launch: no log for node {} ({}): {e}",
                    self.id,
                    self.log.display()
                );
                None
            }
        };
        if let Some(out) = child.stdout.take() {
            relay(
                self.id.clone(),
                out,
                false,
                log.clone(),
                self.t0,
                relay_output,
            );
        }
        if let Some(err) = child.stderr.take() {
            relay(self.id.clone(), err, true, log, self.t0, relay_output);
        }
        self.child = Some(child);
        self.started = Instant::now();
        Ok(())
    }

    fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    fn sample_rss(&mut self) {
        if let Some(kib) = self.pid().and_then(peak_rss_kib) {
            self.peak_rss_kib = Some(self.peak_rss_kib.map_or(kib, |p| p.max(kib)));
        }
    }
}

/// Launches the graph and supervises it until the mission ends or a stop is requested.
pub fn launch(opts: &LaunchOptions, shutdown: &Shutdown) -> anyhow::Result<LaunchReport> {
    let wall = Instant::now();
    // Refused before anything starts.
    let graph = load_graph(&opts.graph, &opts.overrides)?;
    if opts.connect.is_some() && opts.machine.is_none() {
        anyhow::bail!(
            "--connect joins another host's launch: name this host's machine with --machine ID"
        );
    }
    if let Some(m) = &opts.machine {
        let known: Vec<&str> = graph.machines.iter().map(|m| m.id.as_str()).collect();
        if !known.contains(&m.as_str()) {
            anyhow::bail!(
                "{} has no machine {m:?} (machines: {})",
                opts.graph.display(),
                known.join(", ")
            );
        }
        if !graph.nodes.iter().any(|n| &n.machine == m) {
            anyhow::bail!("{} places no node on machine {m:?}", opts.graph.display());
        }
    }
    let here = |machine: &str| opts.machine.as_deref().is_none_or(|m| m == machine);
    let starts: Vec<usize> = match graph.fleet {
        Some(n) => (0..n as usize).collect(),
        None => vec![graph.world.start],
    };
    for w in scoutflow_world::reach::preflight(
        &graph.map,
        &graph.world.map.display().to_string(),
        &scoutflow_world::WorldConfig::default(),
        Some(&starts),
        opts.allow_unreachable,
    )? {
        eprintln!("warning: {w}");
    }
    let run_dir = match &opts.run_dir {
        Some(d) => d.clone(),
        None => std::env::temp_dir().join(format!(
            "scoutflow-{}-{}",
            graph.mission,
            std::process::id()
        )),
    };
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("creating the run folder {}", run_dir.display()))?;
    for stale in ["summary.json", "loop.json", "mavlink.json"] {
        let _ = std::fs::remove_file(run_dir.join(stale));
    }
    let logs = logs_dir(&run_dir);
    let _ = std::fs::remove_dir_all(&logs);
    // The journals of the stateful nodes: a restarted node replays its own (crate::journal).
    let _ = std::fs::remove_dir_all(run_dir.join("journal"));
    std::fs::create_dir_all(&logs)
        .with_context(|| format!("creating the log folder {}", logs.display()))?;
    let scopes: Vec<VehicleScope> = vehicle_scopes(&graph)?
        .into_iter()
        .filter(|s| {
            graph
                .machines
                .iter()
                .any(|m| m.vehicle == Some(s.vehicle_id()) && here(&m.id))
        })
        .collect();
    for scope in &scopes {
        let report = clean_domain(scope)?;
        if report.alive_nodes > 0 {
            anyhow::bail!(
                "mission {} vehicle {} is already running on this machine ({} live iceoryx2 nodes); \
                 stop it or launch with another --mission",
                graph.mission,
                scope.vehicle_id(),
                report.alive_nodes
            );
        }
    }
    // The router every node connects to: this host's, or another host's launch's (--connect).
    let router = match &opts.connect {
        Some(_) => None,
        None => Some(ZenohOptions {
        mode: ZenohMode::Router,
        listen: vec![graph.network.listen.clone()],
        connect: Vec::new(),
        multicast_scouting: false,
        lease_ms: None,
    }
    .open()
    .with_context(|| {
        format!(
            "the Zenoh router cannot listen on {} (is another launch using it? pass --listen)",
            graph.network.listen
        )
    })?),
    };
    let mut node_overrides = opts.overrides.clone();
    if let Some(c) = &opts.connect {
        node_overrides.listen = Some(c.clone());
    }
    let exe = std::env::current_exe().context("locating the scoutflow binary")?;
    let mut common = vec![
        "--graph".to_string(),
        opts.graph.display().to_string(),
        "--run-dir".to_string(),
        run_dir.display().to_string(),
    ];
    common.extend(override_args(&node_overrides));
    // Built-in nodes log their sends; an external program is not asked to.
    let record: Vec<String> = if opts.record {
        vec!["--record".to_string()]
    } else {
        Vec::new()
    };
    let mut nodes: Vec<Running> = Vec::new();
    // A process group is one process (`scoutflow node --group G`, hosts::run_group). It
    // restarts as a whole, and only when every node in it would.
    for (group, members) in graph.groups() {
        if !members.iter().any(|n| here(&n.machine)) {
            continue;
        }
        let has_clock = members.iter().any(|n| n.id == graph.clock.source);
        let mut command = vec!["node".to_string(), "--group".to_string(), group.clone()];
        command.extend(common.iter().cloned());
        command.extend(record.iter().cloned());
        if has_clock && let Some(t) = &opts.trace {
            command.extend(["--trace".to_string(), t.display().to_string()]);
        }
        let policy = members
            .iter()
            .map(|n| n.restart)
            .min_by_key(|p| match p {
                RestartPolicy::Never => 0,
                RestartPolicy::OnFailure => 1,
                RestartPolicy::Always => 2,
            })
            .unwrap_or(RestartPolicy::Never);
        nodes.push(Running {
            id: group.clone(),
            command,
            program: exe.clone(),
            child: None,
            restarts: 0,
            max_restarts: members.iter().map(|n| n.max_restarts).min().unwrap_or(0),
            policy,
            exit_code: None,
            peak_rss_kib: None,
            started: Instant::now(),
            ends_with_mission: false,
            finished: false,
            has_clock,
            log: logs.join(format!("{group}.log")),
            t0: wall,
        });
    }
    for node in graph
        .nodes
        .iter()
        .filter(|n| here(&n.machine) && n.group.is_none())
    {
        let (program, mut command) = match &node.program {
            Program::BuiltIn => (exe.clone(), vec!["node".to_string()]),
            Program::External(p) => (p.clone(), Vec::new()),
        };
        command.extend(["--node".to_string(), node.id.clone()]);
        command.extend(common.iter().cloned());
        if node.program == Program::BuiltIn {
            command.extend(record.iter().cloned());
            if node.operator == scoutflow_graph::Operator::GroundStation
                && let Some(addr) = &opts.foxglove
            {
                command.extend(["--foxglove".to_string(), addr.clone()]);
            }
        }
        if node.id == graph.clock.source
            && let Some(t) = &opts.trace
        {
            command.extend(["--trace".to_string(), t.display().to_string()]);
        }
        nodes.push(Running {
            id: node.id.clone(),
            command,
            program,
            child: None,
            restarts: 0,
            max_restarts: node.max_restarts,
            policy: node.restart,
            exit_code: None,
            peak_rss_kib: None,
            started: Instant::now(),
            ends_with_mission: node.operator == scoutflow_graph::Operator::SwarmVehicle,
            finished: false,
            has_clock: node.id == graph.clock.source,
            log: logs.join(format!("{}.log", node.id)),
            t0: wall,
        });
    }
    let zenoh_where = match &opts.connect {
        Some(c) => format!("joining the Zenoh router at {c}"),
        None => format!("Zenoh router on {}", graph.network.listen),
    };
    let machines_text = match &opts.machine {
        Some(m) => format!("machine {m} of {}", graph.machines.len()),
        None => format!("{} machine(s)", graph.machines.len()),
    };
    eprintln!(
        "launch: mission {} from {}: {} nodes on {machines_text}, {} clock, {zenoh_where}; run folder {}",
        graph.mission,
        opts.graph.display(),
        nodes.len(),
        graph.clock.mode,
        run_dir.display()
    );
    // Without the clock source here, the mission ends when its vehicles elsewhere have left.
    let clock_here = nodes.iter().any(|n| n.has_clock);
    // A fleet's vehicle host: its swarm vehicles end when the simulator elsewhere ends.
    let fleet_vehicles_only = !nodes.is_empty() && nodes.iter().all(|n| n.ends_with_mission);
    let mut follow_session = None;
    let mut follower = if clock_here || fleet_vehicles_only {
        None
    } else {
        let elsewhere: Vec<u32> = graph
            .nodes
            .iter()
            .filter(|n| n.operator == scoutflow_graph::Operator::MapManager && !here(&n.machine))
            .filter_map(|n| graph.machines.iter().find(|m| m.id == n.machine)?.vehicle)
            .collect();
        if elsewhere.is_empty() {
            anyhow::bail!(
                "machine {} runs no clock source ({}) and no vehicle elsewhere has a map manager \
                 to follow: nothing would end this launch",
                opts.machine.as_deref().unwrap_or("?"),
                graph.clock.source
            );
        }
        let session = match &router {
            Some(r) => r,
            None => {
                let endpoint = opts
                    .connect
                    .clone()
                    .unwrap_or_else(|| graph.network.listen.clone());
                let link = ZenohOptions {
                    mode: ZenohMode::Client,
                    listen: Vec::new(),
                    connect: vec![endpoint.clone()],
                    multicast_scouting: false,
                    lease_ms: None,
                };
                follow_session.insert(
                    link.open()
                        .with_context(|| format!("joining the Zenoh router at {endpoint}"))?,
                )
            }
        };
        Some(Follower::new(session, &graph.mission, elsewhere)?)
    };
    let join_hint = format!(
        "on each vehicle host: scoutflow launch {} --machine ID --connect {}",
        opts.graph.display(),
        graph.network.listen
    );
    let mut exit_code = None;
    for n in &mut nodes {
        if let Err(e) = n.spawn(opts.relay_output) {
            eprintln!("launch: {e:#}");
            exit_code = Some(EXIT_NODE_FAILED);
            break;
        }
    }
    let mut last_health = Instant::now();
    let mut last_rss = Instant::now();
    while exit_code.is_none() {
        if shutdown.requested() {
            eprintln!("launch: stop requested; shutting down");
            exit_code = Some(EXIT_INTERRUPTED);
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
        if let Some(f) = &mut follower
            && let Some(code) = f.poll(&join_hint)?
        {
            exit_code = Some(code);
            break;
        }
        if last_rss.elapsed() >= Duration::from_millis(100) {
            last_rss = Instant::now();
            nodes.iter_mut().for_each(Running::sample_rss);
        }
        for n in &mut nodes {
            let Some(child) = n.child.as_mut() else {
                continue;
            };
            let Some(status) = child.try_wait().context("waiting for a node")? else {
                continue;
            };
            n.child = None;
            n.exit_code = status.code();
            // The clock source's end is the mission's, unless it failed (a signal, an error)
            // and its policy restarts it: a restarted simulator replays its journal.
            let failed = matches!(status.code(), None | Some(EXIT_NODE_FAILED));
            let clock_again = failed
                && n.policy != RestartPolicy::Never
                && n.restarts < n.max_restarts
                && !shutdown.requested();
            if n.has_clock && !clock_again {
                exit_code = Some(status.code().unwrap_or(EXIT_NODE_FAILED));
                eprintln!("launch: {} ended with {}", n.id, status_text(&status));
                break;
            }
            if n.ends_with_mission
                && matches!(status.code(), Some(0) | Some(crate::EXIT_NOT_COMPLETED))
            {
                n.finished = true;
                continue;
            }
            // A fleet's vehicle that dies is a vehicle lost: the simulator lands it after
            // fleet_hosts::SILENT_LOST and its rooms go to the others.
            if n.ends_with_mission && n.policy == RestartPolicy::Never {
                eprintln!(
                    "launch: node {} ended with {} after {:.1} s; the fleet flies on without it",
                    n.id,
                    status_text(&status),
                    n.started.elapsed().as_secs_f64()
                );
                n.finished = true;
                continue;
            }
            let again = match n.policy {
                RestartPolicy::Never => false,
                RestartPolicy::OnFailure => !status.success(),
                RestartPolicy::Always => true,
            } && n.restarts < n.max_restarts;
            if again {
                n.restarts += 1;
                eprintln!(
                    "launch: node {} ended with {} after {:.1} s; restarting ({}/{})",
                    n.id,
                    status_text(&status),
                    n.started.elapsed().as_secs_f64(),
                    n.restarts,
                    n.max_restarts
                );
                n.spawn(opts.relay_output)?;
            } else {
                eprintln!(
                    "launch: node {} ended with {} and is not restarted (restart: {:?}, {} of {} restarts used); stopping the mission",
                    n.id,
                    status_text(&status),
                    n.policy,
                    n.restarts,
                    n.max_restarts
                );
                exit_code = Some(EXIT_NODE_FAILED);
                break;
            }
        }
        // A fleet's vehicle host ends when all its vehicles ended with the mission.
        if exit_code.is_none()
            && !clock_here
            && fleet_vehicles_only
            && nodes.iter().all(|n| n.finished)
        {
            let worst = nodes.iter().filter_map(|n| n.exit_code).max().unwrap_or(0);
            eprintln!("launch: the fleet's mission ended (exit {worst} from this host's vehicles)");
            exit_code = Some(worst);
        }
        if let Some(every) = opts.health_every
            && last_health.elapsed() >= every
        {
            last_health = Instant::now();
            let parts: Vec<String> = nodes
                .iter()
                .map(|n| {
                    format!(
                        "{} {}{}{}",
                        n.id,
                        if n.child.is_some() { "up" } else { "DOWN" },
                        n.peak_rss_kib
                            .map(|k| format!(" {:.0} MiB", k as f64 / 1024.0))
                            .unwrap_or_default(),
                        if n.restarts > 0 {
                            format!(" restarts {}", n.restarts)
                        } else {
                            String::new()
                        }
                    )
                })
                .collect();
            eprintln!("health: {}", parts.join(" | "));
        }
    }
    // Let the last status reach the ground station, then stop everyone.
    std::thread::sleep(Duration::from_millis(300));
    stop_all(&mut nodes);
    drop(router);
    let mut leftovers = Vec::new();
    for scope in &scopes {
        if let Err(e) = clean_domain(scope) {
            eprintln!("launch: cleaning shared memory: {e}");
        }
        leftovers.extend(leftover_files(scope)?);
    }
    if !leftovers.is_empty() {
        eprintln!(
            "launch: {} shared-memory file(s) left: {:?}",
            leftovers.len(),
            leftovers
        );
    }
    let summary = read_summary(&run_dir.join("summary.json"));
    let mavlink = crate::mavlink_host::MavlinkRecord::read_end(&run_dir.join("mavlink.json"));
    if let Some(m) = &mavlink {
        eprintln!(
            "launch: MAVLink vehicle at {}: {}{}; autopilot {}",
            m.address,
            m.outcome.name(),
            m.cause
                .as_deref()
                .map(|c| format!(": {c}"))
                .unwrap_or_default(),
            m.final_state
        );
    }
    let loop_stats =
        read_summary(&run_dir.join("loop.json")).and_then(|v| serde_json::from_value(v).ok());
    Ok(LaunchReport {
        exit_code: exit_code.unwrap_or(EXIT_NODE_FAILED),
        summary,
        loop_stats,
        mavlink,
        nodes: nodes
            .iter()
            .map(|n| NodeReport {
                id: n.id.clone(),
                restarts: n.restarts,
                exit_code: n.exit_code,
                peak_rss_kib: n.peak_rss_kib,
            })
            .collect(),
        wall_s: wall.elapsed().as_secs_f64(),
        leftover_files: leftovers,
        run_dir,
    })
}

fn read_summary(path: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// SIGTERM to every running node, SIGKILL to those still there after [`STOP_GRACE`].
fn stop_all(nodes: &mut [Running]) {
    for n in nodes.iter_mut() {
        n.sample_rss();
        if let Some(pid) = n.pid() {
            let _ = kill(Pid::from_raw(pid as i32), Signal::SIGTERM);
        }
    }
    let deadline = Instant::now() + STOP_GRACE;
    let mut pending: Vec<usize> = nodes
        .iter()
        .enumerate()
        .filter(|(_, n)| n.child.is_some())
        .map(|(i, _)| i)
        .collect();
    while !pending.is_empty() && Instant::now() < deadline {
        pending.retain(|&i| {
            let n = &mut nodes[i];
            match n.child.as_mut().map(Child::try_wait) {
                Some(Ok(Some(_))) | Some(Err(_)) | None => {
                    n.child = None;
                    false
                }
                Some(Ok(None)) => true,
            }
        });
        std::thread::sleep(Duration::from_millis(20));
    }
    for &i in &pending {
        let n = &mut nodes[i];
        if let Some(mut child) = n.child.take() {
            eprintln!(
                "launch: node {} did not stop within {:.0} s; killing it",
                n.id,
                STOP_GRACE.as_secs_f64()
            );
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoutflow_graph::{ClockMode, PoseKind};

    #[test]
    fn overrides_travel_to_the_nodes_as_flags() {
        let o = Overrides {
            mission: Some("m1".into()),
            map: Some("maps/x.yaml".into()),
            seed: Some(7),
            pose: Some(PoseKind::Noisy),
            listen: Some("tcp/127.0.0.1:9".into()),
            clock_mode: Some(ClockMode::Realtime),
            time_limit_s: Some(12.5),
            vehicles: Some(3),
        };
        assert_eq!(
            override_args(&o),
            [
                "--mission",
                "m1",
                "--map",
                "maps/x.yaml",
                "--seed",
                "7",
                "--pose",
                "noisy",
                "--listen",
                "tcp/127.0.0.1:9",
                "--clock",
                "realtime",
                "--time-limit",
                "12.5",
                "--vehicles",
                "3"
            ]
        );
        assert!(override_args(&Overrides::default()).is_empty());
    }

    #[test]
    fn peak_memory_is_read_from_proc() {
        let kib = peak_rss_kib(std::process::id()).unwrap();
        assert!(kib > 100, "{kib}");
        assert_eq!(peak_rss_kib(u32::MAX), None);
    }
}
