//! `scoutflow render`: the map-management view as PNG.

use std::fs::File;
use std::io::BufReader;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use scoutflow_map::Vec2;
use scoutflow_msg::{HAZARD_RAYS, Pose2, SECTORS};
use scoutflow_render::{CellMark, CellState, MapScene, PathMark, VehicleMark, render_map};
use scoutflow_runner::{TraceRecord, TraceSample, read_trace};
use scoutflow_world::{Exploration, TransitCells, World, WorldConfig};

/// Draw the map-management view as PNG (the paper's Figures 2, 3 and 10).
///
/// Unexplored cells green, explored white, transit cells orange, the vehicle grey with its view
/// circle (blue), heading, exploration rays (grey, to the nearest unexplored cell of each
/// sector) and hazard rays (red). Without a trace: the vehicle at start pose 0, nothing
/// explored. With `--trace`: the flown path and the true coverage, at the end of the run or at
/// `--at` seconds. With `--mcap`: a recording (`scoutflow run --record`) at `--at` seconds, its
/// map the one attached to it, the transit sub-map the map manager's own, rebuilt from the
/// recorded poses and plans.
///
/// Examples:
///   scoutflow render --map maps/case3-four-rooms.yaml --out out/start.png
///   scoutflow render --map maps/case1-one-obstacle.yaml --trace out/run.jsonl --at 60 --out out/60s.png
///   scoutflow render --mcap out/case1.mcap --at 30 --out out/case1-30s.png
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct RenderArgs {
    /// Map file (with --mcap: the recording's own).
    #[arg(long, required_unless_present = "mcap", conflicts_with = "mcap")]
    pub map: Option<PathBuf>,
    /// A recording (`scoutflow run --record FILE.mcap`).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "trace")]
    pub mcap: Option<PathBuf>,
    /// Output PNG file.
    #[arg(long)]
    pub out: PathBuf,
    /// Trace of a run (`scoutflow run --trace FILE`).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Draw the run as it was at this simulated time, seconds (default: its end).
    #[arg(long)]
    pub at: Option<f64>,
    /// Without a trace: also draw the transit sub-map from start pose 0 to this room (by id).
    #[arg(long, conflicts_with = "trace")]
    pub transit_to: Option<String>,
    /// Pixels per metre.
    #[arg(long, default_value_t = 32.0)]
    pub px_per_m: f32,
}

/// Runs the subcommand.
pub fn run(args: &RenderArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.at.is_none() || args.trace.is_some() || args.mcap.is_some(),
        "--at draws a run at a time: give --trace or --mcap"
    );
    if let Some(path) = &args.mcap {
        return run_mcap(args, path);
    }
    let map_path = args
        .map
        .as_ref()
        .context("--map is required without --mcap")?;
    let map = scoutflow_map::load_map(map_path)?;
    let mut config = WorldConfig::default();
    let records = match &args.trace {
        Some(path) => {
            let f = File::open(path).with_context(|| format!("opening {}", path.display()))?;
            let recs = read_trace(BufReader::new(f))
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            if let Some(TraceRecord::Header(h)) = recs.first() {
                if h.map != map.name {
                    bail!(
                        "trace {} is of map {:?}, not {:?}",
                        path.display(),
                        h.map,
                        map.name
                    );
                }
                config.view_radius_m = h.view_radius_m;
                config.body_radius_m = h.body_radius_m;
            }
            recs
        }
        None => Vec::new(),
    };
    let world = World::new(map, config);
    let scene_parts = if args.trace.is_some() {
        from_trace(&world, &records, args.at)?
    } else {
        at_start(&world, args.transit_to.as_deref())?
    };
    draw(args, &world, scene_parts)
}

/// `render --mcap FILE`: the recording at `--at` (default its end).
fn run_mcap(args: &RenderArgs, path: &std::path::Path) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.transit_to.is_none(),
        "--transit-to draws a map without a run; with --mcap the transit is the recording's"
    );
    let loaded = crate::replay::load(path)?;
    let map = scoutflow_map::parse_map(&loaded.map_text, crate::record::MAP_ATTACHMENT)
        .with_context(|| format!("{}: the attached map", path.display()))?;
    let cfg = crate::run::mission_config(map, &loaded.settings);
    let until = args.at.unwrap_or(f64::INFINITY);
    let side = scoutflow_runner::replay::map_side_at(&cfg, &loaded.recording, until)
        .with_context(|| format!("replaying the map manager of {}", path.display()))?;
    let world = side.map_manager().world().clone();
    let mut truth = Exploration::new(&world);
    let mut path_pts = Vec::new();
    let mut last = None;
    for tick in loaded
        .recording
        .ticks
        .iter()
        .take_while(|t| t.t <= until + 1e-9)
    {
        let Some(p) = tick.truth.as_ref().and_then(|v| v.get("pose")) else {
            continue;
        };
        let (x, y) = (
            p["position"]["x"].as_f64().unwrap_or(f64::NAN),
            p["position"]["y"].as_f64().unwrap_or(f64::NAN),
        );
        let yaw = 2.0
            * p["orientation"]["z"]
                .as_f64()
                .unwrap_or(0.0)
                .atan2(p["orientation"]["w"].as_f64().unwrap_or(1.0));
        anyhow::ensure!(
            x.is_finite() && y.is_finite(),
            "{}: tick {}: the true pose has no position",
            path.display(),
            tick.k
        );
        truth.mark_seen(&world, [x, y]);
        path_pts.push([x, y]);
        last = Some((tick.t, Pose2::new(x, y, yaw)));
    }
    let Some((t, pose)) = last else {
        bail!("{}: no true pose at or before {until} s", path.display())
    };
    let (room, transit) = match side.map_manager().task() {
        scoutflow_map_manager::Task::Transit { cells } => {
            (cells.target_room(), Some(cells.clone()))
        }
        scoutflow_map_manager::Task::Search { room } => (*room, None),
        scoutflow_map_manager::Task::Idle => {
            (side.map_manager().global_observation().location, None)
        }
    };
    let title = title_at(&world, &truth, t);
    draw(
        args,
        &world,
        (truth, transit, (pose, room), path_pts, title),
    )
}

/// Draws the scene and writes the PNG.
fn draw(args: &RenderArgs, world: &World, parts: Parts) -> anyhow::Result<ExitCode> {
    let (truth, transit, vehicle, path, title) = parts;
    let cells = cell_marks(world, &truth);
    let scene = MapScene {
        map: world.map(),
        cells,
        transit_cells: transit
            .as_ref()
            .map(|t| t.remaining_cells())
            .unwrap_or_default(),
        vehicles: vec![vehicle_mark(world, &truth, transit.as_ref(), &vehicle)],
        paths: if path.is_empty() {
            vec![]
        } else {
            vec![PathMark {
                points: path,
                color: 0,
            }]
        },
        title,
        px_per_m: args.px_per_m,
    };
    let png = render_map(&scene)?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&args.out, png).with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// Exploration, transit sub-map, vehicle (pose and the room it works on), path, title.
type Parts = (
    Exploration,
    Option<TransitCells>,
    (Pose2, usize),
    Vec<Vec2>,
    String,
);

fn at_start(world: &World, transit_to: Option<&str>) -> anyhow::Result<Parts> {
    let map = world.map();
    let Some(start) = map.starts.first() else {
        bail!("map {:?} has no start pose", map.name)
    };
    let pose = Pose2::new(start.position[0], start.position[1], start.yaw_rad);
    let room = map.room_at(start.position).unwrap_or(0);
    let mut ex = Exploration::new(world);
    ex.mark_seen(world, start.position);
    let transit = match transit_to {
        Some(id) => {
            let Some(target) = map.room_index(id) else {
                bail!("map {:?} has no room {id:?}", map.name)
            };
            let path = world.transit_path(start.position, target)?;
            Some(TransitCells::new(&path, target))
        }
        None => None,
    };
    Ok((
        ex,
        transit,
        (pose, room),
        Vec::new(),
        format!("{}: start", map.name),
    ))
}

fn from_trace(world: &World, records: &[TraceRecord], at: Option<f64>) -> anyhow::Result<Parts> {
    let until = at.unwrap_or(f64::INFINITY);
    let samples: Vec<&TraceSample> = records
        .iter()
        .filter_map(|r| match r {
            TraceRecord::Sample(s) if s.t <= until + 1e-9 => Some(s),
            _ => None,
        })
        .collect();
    let Some(last) = samples.last() else {
        bail!("the trace holds no sample before {until} s")
    };
    let mut truth = Exploration::new(world);
    let mut path = Vec::with_capacity(samples.len());
    for s in &samples {
        let p = [s.pose[0], s.pose[1]];
        truth.mark_seen(world, p);
        path.push(p);
    }
    // The transit sub-map in force at that time: laid at the last move, consumed since.
    let mut transit = None;
    if last.mode == 2 {
        let move_t = records.iter().rev().find_map(|r| match r {
            TraceRecord::Event {
                t,
                what,
                room: Some(room),
                ..
            } if what == "move" && *t <= last.t => Some((*t, *room)),
            _ => None,
        });
        if let Some((t0, room)) = move_t {
            let from = samples
                .iter()
                .find(|s| s.t >= t0 - 1e-9)
                .map_or([last.est[0], last.est[1]], |s| [s.est[0], s.est[1]]);
            if let Ok(cells) = world.transit_path(from, room) {
                let mut tc = TransitCells::new(&cells, room);
                for s in samples.iter().filter(|s| s.t >= t0 - 1e-9) {
                    tc.consume_seen(world.config().view_radius_m, [s.est[0], s.est[1]]);
                }
                transit = Some(tc);
            }
        }
    }
    let pose = Pose2::new(last.pose[0], last.pose[1], last.pose[2]);
    let title = title_at(world, &truth, last.t);
    Ok((truth, transit, (pose, last.room), path, title))
}

/// The picture's title at `t`: the map and each room's true area.
fn title_at(world: &World, truth: &Exploration, t: f64) -> String {
    let map = world.map();
    let areas: Vec<String> = (0..map.rooms.len())
        .map(|r| format!("{} {:.0}%", map.rooms[r].id, 100.0 * truth.area_fraction(r)))
        .collect();
    format!(
        "{}  t = {t:.1} s  true area: {}",
        map.name,
        areas.join("  ")
    )
}

fn cell_marks(world: &World, ex: &Exploration) -> Vec<CellMark> {
    let mut out = Vec::new();
    for room in 0..world.map().rooms.len() {
        for (i, c) in world.cells(room).iter().enumerate() {
            let state = if !c.explorable {
                CellState::Blocked
            } else if ex.is_explored(room, i) {
                CellState::Explored
            } else {
                CellState::Unexplored
            };
            out.push(CellMark {
                center: c.center,
                state,
            });
        }
    }
    out
}

fn vehicle_mark(
    world: &World,
    ex: &Exploration,
    transit: Option<&TransitCells>,
    v: &(Pose2, usize),
) -> VehicleMark {
    let (pose, room) = *v;
    let cfg = world.config();
    let ray_end = |angle_in_body: f64, d: f64| {
        let dir = pose.rotate_to_world([angle_in_body.cos(), angle_in_body.sin()]);
        [pose.x_m + d * dir[0], pose.y_m + d * dir[1]]
    };
    let max = if transit.is_some() {
        cfg.transit_ray_max_m
    } else {
        cfg.search_ray_max_m
    };
    let mut hazards = [0f32; HAZARD_RAYS];
    world.hazard_rays(&pose, &[], max, &mut hazards);
    let hazard_ray_ends = hazards
        .iter()
        .enumerate()
        .map(|(i, &d)| ray_end((i as f64 * 10.0).to_radians(), f64::from(d)))
        .collect();
    // Exploration rays: to the nearest unexplored cell of each sector, or in transit to the
    // nearest remaining transit cell of each sector (sectors with none are not drawn).
    let mut sectors = [0f32; SECTORS];
    let diag = match transit {
        Some(t) => {
            let empty = world.transit_empty_sector_m();
            t.sector_distances(&pose, empty as f32, &mut sectors);
            empty
        }
        None => {
            ex.sector_distances(world, room, &pose, &mut sectors);
            world.map().rooms.get(room).map_or(0.0, |r| r.diagonal_m())
        }
    };
    let exploration_ray_ends = sectors
        .iter()
        .enumerate()
        .filter(|(_, d)| f64::from(**d) < diag - 1e-3)
        .map(|(k, &d)| ray_end((k as f64 * 45.0).to_radians(), f64::from(d)))
        .collect();
    VehicleMark {
        pose,
        body_radius_m: cfg.body_radius_m,
        view_radius_m: cfg.view_radius_m,
        exploration_ray_ends,
        hazard_ray_ends,
        label: "uav0".to_string(),
    }
}
