//! The swarm evaluation (SPEC.md "Swarm"): 1, 2, 4 and 8 vehicles on the Case 3 worlds and the
//! larger maps, with and without one vehicle killed mid-mission.
//!
//! Every run is a whole swarm mission in process and in lockstep ([`scoutflow_runner::run_swarm`]),
//! noisy pose unless told otherwise, seeds `first_seed .. first_seed + runs`; the same seeds fly
//! every size, so rows are paired. A killed run flies the same seed as its unkilled twin and
//! loses vehicle 1 (all of its processes, `kill -9`) at 40 % of the twin's completion time.

use std::path::{Path, PathBuf};

use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::load_map;
use scoutflow_render::{CellMark, CellState, MapScene, PathMark, render_map};
use scoutflow_runner::{Kill, MissionConfig, SwarmConfig, SwarmSummary, run_swarm};
use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use scoutflow_world::{Exploration, World, WorldConfig};
use serde::Serialize;

use crate::common::EvalError;
use crate::stats::MeanCi;

/// The worlds of the swarm evaluation: the three Case 3 worlds and the two larger maps.
pub const SWARM_WORLDS: [&str; 5] = [
    "case3-four-rooms",
    "case3-hall",
    "case3-four-rooms-obstacles",
    "office-8",
    "floor-12",
];

/// The vehicle that is killed in a killed run.
pub const KILLED_VEHICLE: usize = 1;

/// When a killed run loses its vehicle: this fraction of the unkilled twin's time.
pub const KILL_AT_FRACTION: f64 = 0.4;

/// What the swarm evaluation flies.
#[derive(Debug, Clone)]
pub struct SwarmOptions {
    /// Map names (files `<maps_dir>/<name>.yaml`).
    pub worlds: Vec<String>,
    /// Swarm sizes.
    pub sizes: Vec<usize>,
    /// Runs per (world, size, killed).
    pub runs: usize,
    /// Seed of the first run.
    pub first_seed: u64,
    /// Also fly each run with one vehicle killed (sizes of 2 and more).
    pub with_kills: bool,
    /// Pose noise on (SPEC.md's noise model) or off.
    pub noisy: bool,
    /// Vehicle model.
    pub model: ModelKind,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Mission time limit, simulated seconds.
    pub time_limit_s: f64,
    /// Folder of the maps.
    pub maps_dir: PathBuf,
    /// Worker threads (runs are independent; the result does not depend on this).
    pub threads: usize,
}

impl Default for SwarmOptions {
    fn default() -> Self {
        Self {
            worlds: SWARM_WORLDS.iter().map(|s| s.to_string()).collect(),
            sizes: vec![1, 2, 4, 8],
            runs: 20,
            first_seed: scoutflow_runner::seeds::EVAL_SEED + 70_000,
            with_kills: true,
            noisy: true,
            model: ModelKind::Iris,
            view_radius_m: 1.0,
            time_limit_s: 1800.0,
            maps_dir: PathBuf::from("maps"),
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

/// One row: a world, a size, killed or not, over all runs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SwarmRow {
    /// Map name.
    pub world: String,
    /// Vehicles.
    pub vehicles: usize,
    /// Whether one vehicle was killed mid-mission.
    pub killed: bool,
    /// Runs.
    pub runs: usize,
    /// Runs in which every room was searched.
    pub completed: usize,
    /// Mean time to completion over the completed runs, simulated seconds (null if none).
    pub mean_time_s: Option<f64>,
    /// Longest completed run, seconds.
    pub max_time_s: Option<f64>,
    /// The one-vehicle row's mean time over this row's mean time (same world, unkilled).
    pub speedup: Option<f64>,
    /// Cells explored twice (two or more vehicles covered them while searching), percent of the
    /// explorable cells, mean over runs.
    pub duplicate_pct: f64,
    /// The largest duplicate percentage of a run.
    pub max_duplicate_pct: f64,
    /// Cells seen by two or more vehicles in any mode (transit and hover too), mean percent.
    pub seen_twice_pct: f64,
    /// Collisions of every kind (walls, obstacles, vehicles), summed over runs.
    pub collisions: u32,
    /// Of them, vehicle-vehicle contacts.
    pub collisions_vehicle: u32,
    /// Killed runs: of the cells the lost vehicle had shared, percent still in every
    /// survivor's map at the end (null for unkilled rows).
    pub killed_cells_kept_pct: Option<f64>,
    /// Map-delta bytes per vehicle per simulated second, mean (postcard frames).
    pub delta_bytes_per_vehicle_s: f64,
    /// Simulated seconds per wall second, mean over runs.
    pub realtime_factor: f64,
    /// Seeds flown, first and last.
    pub seeds: [u64; 2],
    /// The N-vehicle kinematic lower bound (SPEC.md), seconds.
    pub bound_s: f64,
    /// Time over the N-vehicle bound, mean with its 95 % interval (completed runs).
    pub ratio_ci: MeanCi,
    /// Time to completion with its 95 % interval (completed runs).
    pub time_ci: MeanCi,
    /// Runs in which every declared room had its true area at the threshold at its
    /// declaration.
    pub true_at_declaration: usize,
    /// The least true area of a room at its declaration over the runs, percent.
    pub worst_room_pct: Option<f64>,
}

/// The swarm result.
#[derive(Debug, Clone, Serialize)]
pub struct SwarmReport {
    /// `swarm`.
    pub case: &'static str,
    /// Vehicle model.
    pub model: String,
    /// Whether pose noise was on.
    pub noisy: bool,
    /// Rows: per world, per size, unkilled then killed.
    pub rows: Vec<SwarmRow>,
    /// The first run of each row, for the pictures: (row index, summary).
    #[serde(skip)]
    pub examples: Vec<(usize, SwarmSummary)>,
    /// View radius, metres.
    #[serde(skip)]
    pub view_radius_m: f64,
}

/// One mission to fly.
#[derive(Debug, Clone, Copy)]
struct Job {
    world: usize,
    size: usize,
    seed: u64,
    kill: Option<Kill>,
}

fn fly(
    maps: &[scoutflow_map::Map],
    opts: &SwarmOptions,
    job: Job,
) -> Result<SwarmSummary, EvalError> {
    let mut m = MissionConfig::new(maps[job.world].clone());
    m.model = opts.model;
    m.noise = PoseNoise::when(opts.noisy);
    m.seed = job.seed;
    m.world.view_radius_m = opts.view_radius_m;
    m.time_limit_s = opts.time_limit_s;
    let mut cfg = SwarmConfig::new(m, job.size);
    cfg.kill = job.kill;
    let limits = Limits::default();
    run_swarm(&cfg, &|| LocalPlanner::scripted(limits)).map_err(|e| EvalError::Swarm {
        world: maps[job.world].name.clone(),
        vehicles: job.size,
        seed: job.seed,
        reason: e.to_string(),
    })
}

/// Flies `jobs` on `threads` workers; results in job order.
fn fly_all(
    maps: &[scoutflow_map::Map],
    opts: &SwarmOptions,
    jobs: &[Job],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<SwarmSummary>, EvalError> {
    let threads = opts.threads.clamp(1, 64);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    if tx.send((i, fly(maps, opts, *job))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut out: Vec<Option<SwarmSummary>> = vec![None; jobs.len()];
        let mut done = 0;
        for (i, r) in rx {
            out[i] = Some(r?);
            done += 1;
            progress(done, jobs.len());
        }
        out.into_iter()
            .map(|s| {
                s.ok_or_else(|| EvalError::Swarm {
                    world: String::new(),
                    vehicles: 0,
                    seed: 0,
                    reason: "a worker stopped early".to_string(),
                })
            })
            .collect()
    })
}

/// Runs the swarm evaluation; `progress(done, total)` is called after each mission.
pub fn eval_swarm(
    opts: &SwarmOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SwarmReport, EvalError> {
    let maps: Vec<scoutflow_map::Map> = opts
        .worlds
        .iter()
        .map(|w| load_map(&opts.maps_dir.join(format!("{w}.yaml"))))
        .collect::<Result<_, _>>()?;
    let seeds: Vec<u64> = (0..opts.runs as u64).map(|i| opts.first_seed + i).collect();
    let mut jobs = Vec::new();
    for w in 0..maps.len() {
        for &size in &opts.sizes {
            for &seed in &seeds {
                jobs.push(Job {
                    world: w,
                    size,
                    seed,
                    kill: None,
                });
            }
        }
    }
    let kill_sizes: Vec<usize> = opts
        .sizes
        .iter()
        .copied()
        .filter(|&s| s > KILLED_VEHICLE)
        .collect();
    let kills = if opts.with_kills {
        kill_sizes.len() * maps.len() * seeds.len()
    } else {
        0
    };
    let total = jobs.len() + kills;
    let plain = fly_all(&maps, opts, &jobs, &mut |d, _| progress(d, total))?;
    let mut kill_jobs = Vec::new();
    if opts.with_kills {
        for (job, s) in jobs.iter().zip(&plain) {
            if job.size > KILLED_VEHICLE {
                kill_jobs.push(Job {
                    kill: Some(Kill {
                        vehicle: KILLED_VEHICLE,
                        at_s: (KILL_AT_FRACTION * s.sim_time_s / 0.05).round() * 0.05,
                    }),
                    ..*job
                });
            }
        }
    }
    let offset = plain.len();
    let killed = fly_all(&maps, opts, &kill_jobs, &mut |d, _| {
        progress(offset + d, total)
    })?;
    let mut rows = Vec::new();
    let mut examples = Vec::new();
    for (w, map) in maps.iter().enumerate() {
        let mut single: Option<f64> = None;
        for &size in &opts.sizes {
            for kill in [false, true] {
                let (js, ss) = if kill {
                    (&kill_jobs, &killed)
                } else {
                    (&jobs, &plain)
                };
                let runs: Vec<&SwarmSummary> = js
                    .iter()
                    .zip(ss.iter())
                    .filter(|(j, _)| j.world == w && j.size == size)
                    .map(|(_, s)| s)
                    .collect();
                if runs.is_empty() {
                    continue;
                }
                let mut row = row_of(&map.name, size, kill, &runs, &seeds, 0.5);
                if !kill && size == 1 {
                    single = row.mean_time_s;
                }
                row.speedup = match (single, row.mean_time_s) {
                    (Some(a), Some(b)) if b > 0.0 => Some(a / b),
                    _ => None,
                };
                examples.push((rows.len(), runs[0].clone()));
                rows.push(row);
            }
        }
    }
    Ok(SwarmReport {
        case: "swarm",
        model: opts.model.to_string(),
        noisy: opts.noisy,
        rows,
        examples,
        view_radius_m: opts.view_radius_m,
    })
}

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = xs.collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn row_of(
    world: &str,
    size: usize,
    killed: bool,
    runs: &[&SwarmSummary],
    seeds: &[u64],
    threshold: f64,
) -> SwarmRow {
    let done: Vec<f64> = runs
        .iter()
        .filter(|s| s.completed)
        .map(|s| s.sim_time_s)
        .collect();
    let kept = mean(runs.iter().filter_map(|s| {
        s.killed_cells_kept
            .map(|(shared, kept)| 100.0 * kept as f64 / shared.max(1) as f64)
    }));
    let thr = 100.0 * threshold;
    let declared = |s: &SwarmSummary| -> Vec<f64> {
        s.room_true_at_declared_pct
            .iter()
            .flatten()
            .copied()
            .collect()
    };
    let honest = runs
        .iter()
        .filter(|s| {
            let d = declared(s);
            !d.is_empty() && d.iter().all(|&p| p >= thr)
        })
        .count();
    let worst_room_pct = runs.iter().flat_map(|s| declared(s)).reduce(f64::min);
    let bound_s = runs.first().map_or(f64::NAN, |s| s.bound_s);
    SwarmRow {
        bound_s,
        ratio_ci: MeanCi::of(
            runs.iter()
                .filter(|s| s.completed && s.bound_s > 0.0)
                .map(|s| s.sim_time_s / s.bound_s),
        ),
        time_ci: MeanCi::of(done.iter().copied()),
        true_at_declaration: honest,
        worst_room_pct,
        world: world.to_string(),
        vehicles: size,
        killed,
        runs: runs.len(),
        completed: done.len(),
        mean_time_s: mean(done.iter().copied()),
        max_time_s: done.iter().copied().reduce(f64::max),
        speedup: None,
        duplicate_pct: mean(runs.iter().map(|s| s.duplicate_pct)).unwrap_or(0.0),
        max_duplicate_pct: runs.iter().map(|s| s.duplicate_pct).fold(0.0, f64::max),
        seen_twice_pct: mean(runs.iter().map(|s| s.seen_twice_pct)).unwrap_or(0.0),
        collisions: runs
            .iter()
            .map(|s| s.collisions_static + s.collisions_vehicle)
            .sum(),
        collisions_vehicle: runs.iter().map(|s| s.collisions_vehicle).sum(),
        killed_cells_kept_pct: if killed { kept } else { None },
        delta_bytes_per_vehicle_s: mean(runs.iter().map(|s| s.delta_bytes_per_vehicle_s))
            .unwrap_or(0.0),
        realtime_factor: mean(runs.iter().map(|s| s.realtime_factor)).unwrap_or(0.0),
        seeds: [
            seeds.first().copied().unwrap_or(0),
            seeds.last().copied().unwrap_or(0),
        ],
    }
}

/// The goals for the swarm, as lines that say met or NOT met.
fn goal_lines(rows: &[SwarmRow]) -> Vec<String> {
    let mut lines = Vec::new();
    let four = rows
        .iter()
        .find(|r| r.world == "case3-four-rooms" && r.vehicles == 4 && !r.killed);
    if let Some(r) = four {
        let sp = r.speedup.unwrap_or(0.0);
        lines.push(format!(
            "- Four vehicles on case3-four-rooms: {sp:.2}x faster than one (goal >= 3x): {}",
            met(sp >= 3.0 && r.completed == r.runs)
        ));
    }
    let worst_dup = rows.iter().map(|r| r.max_duplicate_pct).fold(0.0, f64::max);
    lines.push(format!(
        "- Cells explored twice, worst run of any row: {worst_dup:.1} % (goal <= 10 %): {}",
        met(worst_dup <= 10.0)
    ));
    let coll: u32 = rows.iter().map(|r| r.collisions).sum();
    let runs: usize = rows.iter().map(|r| r.runs).sum();
    lines.push(format!(
        "- Collisions of any kind over all {runs} runs: {coll} (goal 0): {}",
        met(coll == 0)
    ));
    let unfinished: Vec<String> = rows
        .iter()
        .filter(|r| r.completed < r.runs)
        .map(|r| {
            format!(
                "{} x{}{}",
                r.world,
                r.vehicles,
                if r.killed { " killed" } else { "" }
            )
        })
        .collect();
    lines.push(format!(
        "- Every run finishes every room, killed runs included: {}{}",
        met(unfinished.is_empty()),
        if unfinished.is_empty() {
            String::new()
        } else {
            format!(" (not: {})", unfinished.join(", "))
        }
    ));
    lines
}

fn met(ok: bool) -> &'static str {
    if ok { "met" } else { "NOT met" }
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.digits$}"))
}

impl SwarmReport {
    /// The markdown table and the goals.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "## Swarm ({} model, {} pose, seeds {}..={})\n\n",
            self.model,
            if self.noisy { "noisy" } else { "clean" },
            self.rows.first().map_or(0, |r| r.seeds[0]),
            self.rows.first().map_or(0, |r| r.seeds[1]),
        );
        s.push_str("| world | vehicles | killed | runs | completed (truth) | declared rooms >= 50 % true then | worst room when declared % | time s, mean ± 95 % | max time s | N-vehicle bound s | time / bound, mean ± 95 % | speed-up | explored twice % (mean / worst) | seen twice % | collisions (vehicle) | lost cells kept % | delta B/s per vehicle | x real time |\n");
        s.push_str("| --- | ---: | :---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
        for r in &self.rows {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} of {} | {} | {} | {} | {:.1} | {} | {} | {:.1} / {:.1} | {:.1} | {} ({}) | {} | {:.0} | {:.0} |\n",
                r.world,
                r.vehicles,
                if r.killed { "yes" } else { "no" },
                r.runs,
                r.completed,
                r.true_at_declaration,
                r.runs,
                opt(r.worst_room_pct, 1),
                r.time_ci.show(1),
                opt(r.max_time_s, 1),
                r.bound_s,
                r.ratio_ci.show(2),
                r.speedup.map_or("-".to_string(), |v| format!("{v:.2}x")),
                r.duplicate_pct,
                r.max_duplicate_pct,
                r.seen_twice_pct,
                r.collisions,
                r.collisions_vehicle,
                opt(r.killed_cells_kept_pct, 1),
                r.delta_bytes_per_vehicle_s,
                r.realtime_factor,
            ));
        }
        s.push('\n');
        for l in goal_lines(&self.rows) {
            s.push_str(&l);
            s.push('\n');
        }
        s
    }

    /// Whether the swarm goals hold (four-room speed-up, duplicates, collisions, completion).
    pub fn meets_goal(&self) -> bool {
        goal_lines(&self.rows).iter().all(|l| l.contains(": met"))
    }

    /// A picture of the first run of each row: every vehicle's path in its own colour over the
    /// cells the swarm truly explored. Returns the files written.
    pub fn write_pictures(&self, dir: &Path, maps_dir: &Path) -> Result<Vec<PathBuf>, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
        let mut files = Vec::new();
        for (row_index, summary) in &self.examples {
            let Some(row) = self.rows.get(*row_index) else {
                continue;
            };
            let map = load_map(&maps_dir.join(format!("{}.yaml", row.world)))
                .map_err(|e| e.to_string())?;
            let png = swarm_picture(&map, summary, self.view_radius_m)?;
            let name = format!(
                "{}-x{}{}.png",
                row.world,
                row.vehicles,
                if row.killed { "-killed" } else { "" }
            );
            let path = dir.join(name);
            std::fs::write(&path, png).map_err(|e| format!("writing {}: {e}", path.display()))?;
            files.push(path);
        }
        Ok(files)
    }
}

/// The map with every vehicle's path (colour per vehicle) over the cells their true paths
/// explored.
pub fn swarm_picture(
    map: &scoutflow_map::Map,
    s: &SwarmSummary,
    view_radius_m: f64,
) -> Result<Vec<u8>, String> {
    let world = World::new(
        map.clone(),
        WorldConfig {
            view_radius_m,
            ..WorldConfig::default()
        },
    );
    let mut ex = Exploration::new(&world);
    for v in &s.per_vehicle {
        for p in &v.path {
            ex.mark_seen(&world, *p);
        }
    }
    let mut cells = Vec::new();
    for room in 0..map.rooms.len() {
        for (i, c) in world.cells(room).iter().enumerate() {
            let state = match (c.explorable, ex.is_explored(room, i)) {
                (false, _) => CellState::Blocked,
                (true, true) => CellState::Explored,
                (true, false) => CellState::Unexplored,
            };
            cells.push(CellMark {
                center: c.center,
                state,
            });
        }
    }
    let fate = |v: &scoutflow_runner::VehicleSummary| {
        if v.killed {
            " killed"
        } else if v.collided.is_some() {
            " COLLIDED"
        } else {
            ""
        }
    };
    let who: Vec<String> = s
        .per_vehicle
        .iter()
        .map(|v| format!("{}{}", v.id, fate(v)))
        .collect();
    let title = format!(
        "{} | {} vehicles [{}] | {} | seed {} | {:.1} s {} | explored twice {:.1} %",
        s.map,
        s.vehicles,
        who.join(", "),
        if s.noisy { "noisy" } else { "clean" },
        s.seed,
        s.sim_time_s,
        if s.completed { "done" } else { "NOT done" },
        s.duplicate_pct
    );
    let scene = MapScene {
        map,
        cells,
        transit_cells: Vec::new(),
        vehicles: Vec::new(),
        paths: s
            .per_vehicle
            .iter()
            .map(|v| PathMark {
                points: v.path.clone(),
                color: v.id,
            })
            .collect(),
        title,
        px_per_m: 32.0,
    };
    render_map(&scene).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_swarm_evaluation_has_its_rows_and_goals() {
        let opts = SwarmOptions {
            worlds: vec!["case3-hall".to_string()],
            sizes: vec![1, 2],
            runs: 2,
            time_limit_s: 600.0,
            maps_dir: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../maps")),
            ..SwarmOptions::default()
        };
        let mut calls = 0;
        let report = eval_swarm(&opts, &mut |_, _| calls += 1).unwrap();
        assert_eq!(calls, 6, "4 unkilled runs and 2 killed");
        let shape: Vec<(usize, bool)> =
            report.rows.iter().map(|r| (r.vehicles, r.killed)).collect();
        assert_eq!(shape, vec![(1, false), (2, false), (2, true)]);
        let two = &report.rows[1];
        assert_eq!(two.completed, 2);
        assert!(two.speedup.unwrap() > 1.3, "{two:?}");
        assert_eq!(report.rows[2].killed_cells_kept_pct, Some(100.0));
        let md = report.markdown();
        assert!(md.contains("| case3-hall | 2 | yes |"), "{md}");
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["case"], "swarm");
        for key in [
            "world",
            "vehicles",
            "killed",
            "runs",
            "mean_time_s",
            "duplicate_pct",
            "collisions",
        ] {
            assert!(json["rows"][0].get(key).is_some(), "{key}");
        }
        let dir = std::env::temp_dir().join(format!("scoutflow-swarm-pics-{}", std::process::id()));
        let files = report.write_pictures(&dir, &opts.maps_dir).unwrap();
        assert_eq!(files.len(), 3);
        let png = std::fs::read(&files[1]).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
