//! `scoutflow swarm`: a launched swarm, every vehicle its own process.

use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use scoutflow_launch::Shutdown;
use scoutflow_launch::swarm_hosts::{SwarmRun, SwarmRunReport, run_swarm_sim, run_swarm_vehicle};
use scoutflow_transport::{VehicleScope, ZenohMode, ZenohOptions, clean_domain};

/// Launch a swarm: a simulator process for every vehicle's body, one process per vehicle.
///
/// Each vehicle process runs that vehicle's on-board operators (map manager, global planner with
/// room claims, local planner, low-level control, separation filter) and talks to the simulator
/// over its own iceoryx2 domain and to the other vehicles over Zenoh (map deltas, claims, poses,
/// liveliness), through the router this command opens. Realtime: the simulator steps on the wall
/// clock, `--speed` times real time. `--kill 1@30` kills vehicle 1's process (SIGKILL) at 30 s
/// of simulated time; its autopilot lands it and the others take its rooms. Prints the
/// simulator's report; exit status 0 when every room was searched, 2 when not, 3 when a ground
/// station aborted the mission. With `--hold` the vehicles wait for a ground station's start
/// order (`scoutflow ground-station --connect tcp/127.0.0.1:7460 --mission swarm --map MAP
/// --http 127.0.0.1:8080`, then the page's Start button).
///
/// Examples:
///   scoutflow swarm --map maps/case3-four-rooms.yaml --vehicles 4
///   scoutflow swarm --vehicles 3 --speed 10 --kill 1@20 --json
#[derive(Args, Debug)]
pub struct SwarmArgs {
    /// The map.
    #[arg(long, default_value = "maps/case3-four-rooms.yaml")]
    pub map: PathBuf,
    /// Vehicles (the map needs as many start poses).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub vehicles: u16,
    /// Seed of the pose noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Noisy pose estimates.
    #[arg(long)]
    pub noisy: bool,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Mission time limit, simulated seconds.
    #[arg(long, default_value_t = 600.0)]
    pub time_limit: f64,
    /// Kill one vehicle's process: `VEHICLE@SECONDS` of simulated time.
    #[arg(long, value_parser = crate::run::parse_kill)]
    pub kill: Option<scoutflow_runner::Kill>,
    /// Zenoh endpoint of the router this command opens.
    #[arg(long, default_value = "tcp/127.0.0.1:7460")]
    pub listen: String,
    /// Mission name (Zenoh keys, iceoryx2 domains).
    #[arg(long, default_value = "swarm")]
    pub mission: String,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Vehicles hover at their starts until a ground station orders the start (the live page's
    /// Start button, `POST /mission/start`); without it they start at once. An abort order
    /// makes them hover and ends the mission 2 s later (exit status 3).
    #[arg(long)]
    pub hold: bool,
    /// Secure the swarm's Zenoh link with the certificates in this folder (docs/security.md:
    /// ca.pem, router.pem/.key, observer.pem/.key, uav0.pem/.key, ...): mutual TLS, and the
    /// router's access control (only vehicle i writes vehicle i's keys, only the ground station
    /// commands). `--listen` must then be `quic/HOST:PORT` (mutual TLS 1.3 over UDP).
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Fly even when a room cannot be reached from the starts of the vehicles (`scoutflow
    /// check-map`); the reasons are printed as warnings.
    #[arg(long)]
    pub allow_unreachable: bool,
}

/// One process of a launched swarm (started by `scoutflow swarm`).
#[derive(Args, Debug)]
pub struct SwarmNodeArgs {
    /// `sim` or a vehicle id.
    pub role: String,
    #[arg(long)]
    map: PathBuf,
    #[arg(long)]
    vehicles: u16,
    #[arg(long)]
    seed: u64,
    #[arg(long)]
    noisy: bool,
    #[arg(long)]
    speed: f64,
    #[arg(long)]
    time_limit: f64,
    #[arg(long)]
    connect: String,
    #[arg(long)]
    mission: String,
    #[arg(long)]
    hold: bool,
    #[arg(long)]
    tls: Option<PathBuf>,
}

fn run_of(a: &SwarmNodeArgs) -> SwarmRun {
    SwarmRun {
        mission: a.mission.clone(),
        map: a.map.clone(),
        vehicles: a.vehicles,
        seed: a.seed,
        noisy: a.noisy,
        speed: a.speed,
        time_limit_s: a.time_limit,
        connect: a.connect.clone(),
        hold: a.hold,
        tls: a.tls.clone(),
    }
}

/// Runs one swarm process.
pub fn run_node(args: &SwarmNodeArgs) -> anyhow::Result<ExitCode> {
    scoutflow_transport::init_iceoryx2_logging();
    let stop = Shutdown::on_signals()?;
    stop.stop_when_orphaned()?;
    let run = run_of(args);
    if args.role == "sim" {
        let report = run_swarm_sim(&run, &stop)?;
        // The launcher reads this; if it is gone (killed), there is no one to tell, and a
        // closed pipe must not panic the node.
        use std::io::Write;
        if writeln!(std::io::stdout(), "{}", serde_json::to_string(&report)?).is_err() {
            tracing::warn!("the launcher stopped reading: the report was not delivered");
        }
        return Ok(ExitCode::SUCCESS);
    }
    let id: u16 = args
        .role
        .parse()
        .with_context(|| format!("{:?} is neither sim nor a vehicle id", args.role))?;
    run_swarm_vehicle(&run, id, &stop)?;
    Ok(ExitCode::SUCCESS)
}

fn node_cmd(exe: &std::path::Path, a: &SwarmArgs, role: &str) -> Command {
    let mut c = Command::new(exe);
    c.args(["swarm-node", role, "--map"])
        .arg(&a.map)
        .args(["--vehicles", &a.vehicles.to_string()])
        .args(["--seed", &a.seed.to_string()])
        .args(["--speed", &a.speed.to_string()])
        .args(["--time-limit", &a.time_limit.to_string()])
        .args(["--connect", &a.listen])
        .args(["--mission", &a.mission]);
    if a.noisy {
        c.arg("--noisy");
    }
    if a.hold {
        c.arg("--hold");
    }
    if let Some(dir) = &a.tls {
        c.arg("--tls").arg(dir);
    }
    c
}

fn stop_all(children: &mut [Child]) {
    for c in children.iter() {
        if let Ok(pid) = i32::try_from(c.id()) {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(pid),
                nix::sys::signal::Signal::SIGTERM,
            );
        }
    }
    let deadline = Instant::now() + Duration::from_secs(3);
    for c in children.iter_mut() {
        while Instant::now() < deadline {
            if matches!(c.try_wait(), Ok(Some(_))) {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
}

/// Runs `scoutflow swarm`.
pub fn run(args: &SwarmArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.speed.is_finite() && args.speed > 0.0,
        "--speed must be positive"
    );
    if let Some(k) = args.kill {
        anyhow::ensure!(
            k.vehicle < usize::from(args.vehicles),
            "--kill {}: the swarm has vehicles 0 to {}",
            k.vehicle,
            args.vehicles - 1
        );
    }
    let map = scoutflow_map::load_map(&args.map)?;
    let flown: Vec<usize> = (0..usize::from(args.vehicles)).collect();
    crate::check_map::preflight_or_warn(
        &map,
        &args.map,
        &scoutflow_world::WorldConfig::default(),
        Some(&flown),
        args.allow_unreachable,
    )?;
    anyhow::ensure!(
        map.starts.len() >= usize::from(args.vehicles),
        "map {:?} has {} start poses; a swarm of {} needs one per vehicle (add `starts:` to the map)",
        map.name,
        map.starts.len(),
        args.vehicles
    );
    scoutflow_transport::init_iceoryx2_logging();
    let stop = Shutdown::on_signals()?;
    let scopes: Vec<VehicleScope> = (0..args.vehicles)
        .map(|i| VehicleScope::new(&args.mission, u32::from(i)))
        .collect::<Result<_, _>>()?;
    for s in &scopes {
        clean_domain(s)?;
    }
    let router_options = ZenohOptions {
        mode: ZenohMode::Router,
        listen: vec![args.listen.clone()],
        lease_ms: Some(scoutflow_transport::SWARM_LEASE_MS),
        ..ZenohOptions::default()
    };
    let router = match &args.tls {
        Some(dir) => {
            scoutflow_transport::AccessPolicy::new(&args.mission, u32::from(args.vehicles))
                .and_then(|policy| {
                    scoutflow_transport::SecureLink::in_dir(
                        dir,
                        scoutflow_transport::LinkRole::Router(policy),
                    )
                    .open(&router_options)
                })
                .map_err(anyhow::Error::from)
        }
        None => router_options.open().map_err(anyhow::Error::from),
    };
    let _router = router.with_context(|| format!("opening the router on {}", args.listen))?;
    let exe = std::env::current_exe().context("locating the scoutflow binary")?;
    let mut vehicles: Vec<Child> = Vec::new();
    for i in 0..args.vehicles {
        vehicles.push(
            node_cmd(&exe, args, &i.to_string())
                .stdout(Stdio::null())
                .spawn()
                .with_context(|| format!("starting vehicle {i}"))?,
        );
    }
    let mut sim = node_cmd(&exe, args, "sim")
        .stdout(Stdio::piped())
        .spawn()
        .context("starting the simulator")?;
    let started = Instant::now();
    let mut killed = false;
    let status = loop {
        if stop.requested() {
            vehicles.push(sim);
            stop_all(&mut vehicles);
            for s in &scopes {
                clean_domain(s)?;
            }
            eprintln!("interrupted: every swarm process stopped, shared memory removed");
            return Ok(ExitCode::from(130));
        }
        if let Some(s) = sim.try_wait()? {
            break s;
        }
        if let Some(k) = args.kill
            && !killed
            && started.elapsed().as_secs_f64() * args.speed >= k.at_s
        {
            // The wall clock includes the start-up; the kill comes at or after k.at_s of
            // simulated time.
            let _ = vehicles[k.vehicle].kill();
            let _ = vehicles[k.vehicle].wait();
            killed = true;
            eprintln!("killed vehicle {} (SIGKILL)", k.vehicle);
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut out = String::new();
    if let Some(mut so) = sim.stdout.take() {
        std::io::Read::read_to_string(&mut so, &mut out)?;
    }
    stop_all(&mut vehicles);
    for s in &scopes {
        clean_domain(s)?;
    }
    anyhow::ensure!(status.success(), "the simulator failed ({status})");
    let report: SwarmRunReport = serde_json::from_str(out.trim())
        .with_context(|| format!("reading the simulator's report {out:?}"))?;
    if args.json {
        println!("{}", out.trim());
    } else {
        println!(
            "{} x{}: {} in {:.1} s sim ({:.1} s wall, {} ticks late), vehicles {}, {} collisions, {} cells in the merged map, map deltas {:.0} B/s per vehicle, {} swarm messages refused",
            report.map,
            report.vehicles,
            if report.completed {
                "completed"
            } else if report.aborted {
                "ABORTED by the ground station"
            } else {
                "NOT completed"
            },
            report.sim_time_s,
            report.wall_time_s,
            report.late_ticks,
            report.status.join("/"),
            report.collisions,
            report.merged_cells,
            report.delta_bytes_per_vehicle_s,
            report.refused
        );
    }
    Ok(if report.completed {
        ExitCode::SUCCESS
    } else if report.aborted {
        ExitCode::from(3)
    } else {
        ExitCode::from(2)
    })
}
