//! `scoutflow run`: one whole search mission, in process.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use scoutflow_global_planner::GlobalPlannerKind;
use scoutflow_runner::{MissionConfig, run_mission_with};
use scoutflow_vehicle::{ModelKind, PoseNoise};

/// Fly one whole search mission in process.
///
/// The vehicle searches each room until its believed area reaches the threshold, then the
/// global planner sends it to the next room along a transit path, until every room is searched.
/// Under pose noise the belief is conservative (it marks a cell only within the view radius
/// less a margin for the estimate's error), and the mission counts as completed only when every
/// room's true area was at the threshold when the vehicle declared it searched. Time is
/// simulated: the mission runs as fast as the machine allows, and one seed gives one result.
/// Ends with a summary line (outcome, sim time, wall time, the kinematic lower bound, true area
/// per room, collisions), or with `--json` one JSON object (per room: when it was declared and
/// its true area then; the whole stack as flown). Exit status 2 when the mission did not
/// complete.
///
/// With `--vehicles N` a swarm flies: vehicle i starts at start pose i of the map, the vehicles
/// share what they explore and claim rooms (ARCHITECTURE.md "The swarm"); `--kill 1@30` loses
/// vehicle 1's processes at 30 s; `--picture` draws every vehicle's path.
///
/// Examples:
///   scoutflow run --map maps/case3-four-rooms.yaml --noisy --seed 3
///   scoutflow run --map maps/floor-12.yaml --vehicles 8 --noisy --picture out/floor-12-x8.png
///   scoutflow run --map maps/case3-hall.yaml --vehicles 4 --kill 1@20 --json
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Map file.
    #[arg(long, default_value = "maps/case3-four-rooms.yaml")]
    pub map: PathBuf,
    /// Local planner: `scripted` (the classical baseline).
    #[arg(long, default_value = "scripted")]
    pub planner: Planner,
    /// Global planner: `exact` (dynamic programming) or `greedy` (nearest room).
    #[arg(long, default_value = "exact")]
    pub global: GlobalPlannerKind,
    /// Vehicle model: basic, approximate or iris.
    #[arg(long, default_value = "iris")]
    pub model: ModelKind,
    /// Add pose noise (SPEC.md: sigma 0.10 m per axis, 0.05 rad yaw).
    #[arg(long)]
    pub noisy: bool,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which start pose of the map.
    #[arg(long, default_value_t = 0)]
    pub start: usize,
    /// Believed area fraction at which a room counts as searched.
    #[arg(long, default_value_t = 0.5, value_parser = fraction)]
    pub threshold: f64,
    /// View radius of the downward camera, metres.
    #[arg(long, default_value_t = 1.0, value_parser = positive)]
    pub view_radius: f64,
    /// Mission time limit, simulated seconds.
    #[arg(long, default_value_t = 1800.0, value_parser = positive)]
    pub time_limit: f64,
    /// A search policy (ONNX with its sidecar) for the room kinds its sidecar names; repeat for
    /// more kinds. Rooms of other kinds use the scripted planner.
    #[arg(long)]
    pub search_policy: Vec<PathBuf>,
    /// A transit policy (ONNX with its sidecar) instead of the scripted transit.
    #[arg(long)]
    pub transit_policy: Option<PathBuf>,
    /// Collision prevention between the planner and low-level control: the setpoint towards
    /// each hazard ray is capped (scoutflow_local_planner::guard; docs/eval/case1.md).
    #[arg(long)]
    pub guard: bool,
    /// Search rooms that have no learned policy with the lane search instead of the scripted
    /// planner: lanes spaced for --view-radius, for small cameras
    /// (scoutflow_local_planner::lanes; docs/eval/README.md, "View radius 0.5 m").
    #[arg(long)]
    pub lanes: bool,
    /// Mark the belief as the truth is marked, from the raw pose estimate and the full view
    /// radius, even under pose noise: the old, optimistic rule, under which a room can be
    /// declared searched before its true area reaches the threshold (for comparison only).
    #[arg(long)]
    pub optimistic_belief: bool,
    /// Write the run's trace (JSON Lines) here, for `scoutflow render --trace`. With
    /// `--vehicles N` the swarm's trace: every vehicle's true pose each tick, declarations,
    /// collisions and the summary (what a launched fleet's simulator writes, byte for byte).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Record every edge between the operators, tick by tick, as MCAP here (one vehicle): the
    /// poses, the planners' questions and answers, observations, setpoints, commands, the true
    /// pose (as foxglove.PoseInFrame) and per-room progress, JSON with JSON Schemas, with the
    /// map, the settings, the stack and the policies' sha256 as metadata. Foxglove, the `mcap`
    /// CLI and PyPI `mcap` open it.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the mission live over Foxglove's WebSocket protocol at HOST:PORT (the channels of
    /// --record; open Foxglove, "Open connection", ws://HOST:PORT). Loopback unless you name
    /// another address; bare --foxglove is 127.0.0.1:8765. The mission then flies at --speed
    /// (default 1: real time).
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765", value_parser = scoutflow_launch::live::parse_addr)]
    pub foxglove: Option<(std::net::IpAddr, u16)>,
    /// Fly at this many times real time (simulated seconds per wall second); without it the
    /// mission runs as fast as the machine allows, or at real time with --foxglove.
    #[arg(long, value_parser = positive)]
    pub speed: Option<f64>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Vehicles in the swarm (1 to 64; the map needs as many start poses).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub vehicles: u16,
    /// Lose one vehicle's processes mid-mission: `VEHICLE@SECONDS` (swarm only).
    #[arg(long, value_parser = parse_kill)]
    pub kill: Option<scoutflow_runner::Kill>,
    /// Swarm: write a picture of every vehicle's path here (PNG).
    #[arg(long)]
    pub picture: Option<PathBuf>,
    /// Fly even when a room cannot be reached from a start flown (`scoutflow check-map`: a
    /// door narrower than the body diameter plus 2 x 0.2 m, or no path with the clearance);
    /// the reasons are printed as warnings.
    #[arg(long)]
    pub allow_unreachable: bool,
}

pub(crate) fn parse_kill(s: &str) -> Result<scoutflow_runner::Kill, String> {
    let (v, t) = s
        .split_once('@')
        .ok_or_else(|| format!("{s:?}: write VEHICLE@SECONDS, for example 1@30"))?;
    let vehicle: usize = v
        .trim()
        .parse()
        .map_err(|_| format!("{v:?} is not a vehicle number"))?;
    let at_s: f64 = t
        .trim()
        .parse()
        .map_err(|_| format!("{t:?} is not a number of seconds"))?;
    if !(at_s.is_finite() && at_s >= 0.0) {
        return Err(format!("{t:?}: the time must be 0 or more seconds"));
    }
    Ok(scoutflow_runner::Kill { vehicle, at_s })
}

/// Local planners `run` offers.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Planner {
    /// Nearest-unexplored-sector search and bearing-following transit, with braking-distance
    /// hazard avoidance.
    Scripted,
}

fn fraction(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not in (0, 1]"))
    }
}

fn positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not a positive number"))
    }
}

/// The mission a recording's settings define (what `run` flies and `replay` builds again).
pub(crate) fn mission_config(
    map: scoutflow_map::Map,
    s: &crate::record::Settings,
) -> MissionConfig {
    let mut cfg = MissionConfig::new(map);
    cfg.start = s.start;
    cfg.model = s.model;
    cfg.noise = PoseNoise::when(s.noisy);
    cfg.seed = s.seed;
    cfg.dt_s = s.dt_s;
    cfg.global_planner = s.global_planner;
    cfg.map_manager.search_threshold = s.threshold;
    cfg.map_manager.belief.optimistic = s.optimistic_belief;
    cfg.world.view_radius_m = s.view_radius_m;
    cfg.time_limit_s = s.time_limit_s;
    cfg
}

/// The local planner of these policies, guard and lane search, with its stack's name.
pub(crate) fn local_planner(
    search_policy: &[PathBuf],
    transit_policy: Option<&std::path::Path>,
    guard: bool,
    lanes: bool,
    limits: scoutflow_vehicle::Limits,
    view_radius_m: f64,
) -> anyhow::Result<(scoutflow_local_planner::LocalPlanner, String)> {
    let (mut planner, name) = crate::policies::planner(search_policy, transit_policy, limits)?;
    planner.set_guard(guard.then(scoutflow_local_planner::guard::GuardConfig::default));
    if lanes {
        planner.set_fallback_search(lane_search(limits, view_radius_m));
    }
    let name = match (lanes, search_policy.is_empty()) {
        (false, _) => name,
        (true, true) => "lanes".to_string(),
        (true, false) => format!("{name}+lanes"),
    };
    let name = if guard { format!("{name}+guard") } else { name };
    Ok((planner, name))
}

impl RunArgs {
    /// This run's settings (the map and policies hashed), as a recording keeps them.
    fn settings(
        &self,
        map: &scoutflow_map::Map,
        local_planner: &str,
    ) -> anyhow::Result<crate::record::Settings> {
        let defaults = MissionConfig::new(map.clone());
        Ok(crate::record::Settings {
            map: map.name.clone(),
            map_file: self.map.display().to_string(),
            map_sha256: crate::record::sha256_of(&self.map)?,
            model: self.model,
            noisy: self.noisy,
            seed: self.seed,
            dt_s: defaults.dt_s,
            start: self.start,
            threshold: self.threshold,
            view_radius_m: self.view_radius,
            time_limit_s: self.time_limit,
            optimistic_belief: self.optimistic_belief,
            global_planner: self.global,
            local_planner: local_planner.to_string(),
            search_policy: self
                .search_policy
                .iter()
                .map(|p| crate::record::PolicyFile::of(p))
                .collect::<anyhow::Result<_>>()?,
            transit_policy: self
                .transit_policy
                .as_deref()
                .map(crate::record::PolicyFile::of)
                .transpose()?,
            guard: self.guard,
            lanes: self.lanes,
        })
    }
}

/// Runs the subcommand.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let map = scoutflow_map::load_map(&args.map)?;
    let limits = MissionConfig::new(map.clone()).limits;
    let (planner, name) = local_planner(
        &args.search_policy,
        args.transit_policy.as_deref(),
        args.guard,
        args.lanes,
        limits,
        args.view_radius,
    )?;
    let settings = args.settings(&map, &name)?;
    let cfg = mission_config(map, &settings);
    let flown: Vec<usize> = if args.vehicles > 1 || args.kill.is_some() {
        (0..usize::from(args.vehicles)).collect()
    } else {
        vec![args.start]
    };
    crate::check_map::preflight_or_warn(
        &cfg.map,
        &args.map,
        &cfg.world,
        Some(&flown),
        args.allow_unreachable,
    )?;
    if args.vehicles > 1 || args.kill.is_some() {
        anyhow::ensure!(
            args.record.is_none() && args.foxglove.is_none() && args.speed.is_none(),
            "--record, --foxglove and --speed are for one vehicle's mission for now; a swarm's recording and live view are not built yet"
        );
        return run_swarm(args, cfg, planner);
    }
    anyhow::ensure!(
        args.picture.is_none(),
        "--picture draws a swarm (--vehicles 2 or more); for one vehicle use --trace and `scoutflow render`"
    );
    let mut mcap = match &args.record {
        Some(path) => {
            let text = std::fs::read(&args.map)
                .with_context(|| format!("reading {}", args.map.display()))?;
            Some(crate::record::McapSink::create(path, &settings, &text)?)
        }
        None => None,
    };
    let mut live = args
        .foxglove
        .map(crate::record::LiveSink::start)
        .transpose()?;
    let mut trace = args.trace.as_deref().map(create_file).transpose()?;
    let trace_w = trace.as_mut().map(|w| w as &mut dyn Write);
    let speed = args.speed.or(live.as_ref().map(|_| 1.0));
    let (summary, counts) = if mcap.is_some() || live.is_some() || speed.is_some() {
        let mut sinks: Vec<&mut dyn crate::record::EdgeSink> = Vec::new();
        if let Some(m) = mcap.as_mut() {
            sinks.push(m);
        }
        if let Some(l) = live.as_mut() {
            sinks.push(l);
        }
        let mut tap =
            scoutflow_runner::replay::MessageTap::new(crate::record::EdgeSinks::new(sinks, speed));
        let summary = scoutflow_runner::run_mission_tapped(
            &cfg,
            planner,
            &name,
            trace_w,
            &mut |_| {},
            &mut tap,
        )?;
        (summary, tap.sink().counts())
    } else {
        (run_mission_with(&cfg, planner, &name, trace_w)?, Vec::new())
    };
    if let (Some(w), Some(path)) = (trace.as_mut(), &args.trace) {
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let (Some(m), Some(path)) = (mcap, &args.record) {
        let bytes = m.finish()?;
        let total: u64 = counts.iter().map(|(_, n)| n).sum();
        let per_min = bytes as f64 / 1024.0 / (summary.sim_time_s / 60.0).max(1e-9);
        eprintln!(
            "recorded {}: {total} messages on {} channels, {:.1} KiB ({per_min:.1} KiB per simulated minute)",
            path.display(),
            counts.len(),
            bytes as f64 / 1024.0
        );
    }
    if let Some(l) = live {
        let total: u64 = counts.iter().map(|(_, n)| n).sum();
        eprintln!(
            "foxglove: {total} messages served on {} channels; {} clients connected at the end",
            counts.len(),
            l.clients()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!("{}", summary.line());
    }
    Ok(if summary.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

/// The lane search for `view_radius_m` (`run --lanes`).
fn lane_search(
    limits: scoutflow_vehicle::Limits,
    view_radius_m: f64,
) -> Box<dyn scoutflow_local_planner::LocalPolicy> {
    Box::new(scoutflow_local_planner::lanes::LaneSearch::new(
        limits,
        view_radius_m,
    ))
}

/// `run --vehicles N`: one swarm mission.
fn run_swarm(
    args: &RunArgs,
    cfg: MissionConfig,
    first: scoutflow_local_planner::LocalPlanner,
) -> anyhow::Result<ExitCode> {
    let map = cfg.map.clone();
    let view_radius_m = cfg.world.view_radius_m;
    let mut swarm = scoutflow_runner::SwarmConfig::new(cfg, usize::from(args.vehicles));
    swarm.kill = args.kill;
    let limits = swarm.mission.limits;
    // The planner was checked once above; each further vehicle loads its own copy.
    let guard = first.guard();
    let first = std::sync::Mutex::new(Some(first));
    let make = || {
        if let Some(p) = first.lock().ok().and_then(|mut f| f.take()) {
            return p;
        }
        let mut p =
            crate::policies::planner(&args.search_policy, args.transit_policy.as_deref(), limits)
                .map(|(p, _)| p)
                .unwrap_or_else(|_| scoutflow_local_planner::LocalPlanner::scripted(limits));
        p.set_guard(guard);
        if args.lanes {
            p.set_fallback_search(lane_search(limits, view_radius_m));
        }
        p
    };
    let summary = match &args.trace {
        Some(path) => {
            let mut w = create_file(path)?;
            let s = scoutflow_runner::run_swarm_traced(&swarm, &make, Some(&mut w), &mut |_| {})?;
            std::io::Write::flush(&mut w).with_context(|| format!("writing {}", path.display()))?;
            s
        }
        None => scoutflow_runner::run_swarm(&swarm, &make)?,
    };
    if let Some(path) = &args.picture {
        let png = scoutflow_eval::swarm_picture(&map, &summary, view_radius_m)
            .map_err(|e| anyhow::anyhow!(e))?;
        let mut w = create_file(path)?;
        w.write_all(&png)
            .and_then(|()| w.flush())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!("{}", summary.line());
    }
    Ok(if summary.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

/// A buffered file at `path` (a trace, a recording, a picture), its folder made.
pub(crate) fn create_file(path: &std::path::Path) -> anyhow::Result<BufWriter<File>> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    Ok(BufWriter::new(file))
}
