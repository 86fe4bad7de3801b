//! `scoutflow eval generalise`: every planner stack on a held-out set of generated single rooms
//! and buildings (`scoutflow_mapgen`, seeds of its held-out block), clean and noisy, with one, two
//! and four vehicles.
//!
//! Every mission flies the swarm runner (one vehicle is a swarm of one), so one, two and four vehicles
//! are judged the same way: completed by true area, the true area of every room at the end
//! (lowest and mean), collisions, and the time over the N-vehicle bound. The worst mission of
//! each row (collided, else not completed, else the highest time over bound) is drawn.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::Map;
use scoutflow_mapgen::{GenConfig, HELD_OUT_SEEDS, Kind, generate_map};
use scoutflow_runner::{MissionConfig, SwarmConfig, SwarmSummary, run_swarm};
use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use serde::Serialize;

use crate::common::{Contender, EvalError, par_map};
use crate::stats::MeanCi;

/// Kinds of the generated buildings, in turn.
pub const BUILDING_KINDS: [Kind; 4] = [Kind::House, Kind::Office, Kind::Hall, Kind::Warehouse];

/// First map seed of the held-out buildings (the single rooms start at the block's start).
pub const BUILDING_SEED_OFFSET: u64 = 500_000;

/// Bounds shorter than this (seconds) give no time-over-bound ratio.
pub const MIN_BOUND_FOR_RATIO_S: f64 = 1.0;

/// What `eval generalise` flies.
#[derive(Debug, Clone)]
pub struct GeneraliseOptions {
    /// Generated single rooms.
    pub rooms: usize,
    /// Generated buildings (3 to 12 rooms).
    pub buildings: usize,
    /// First map seed (held-out block).
    pub first_map_seed: u64,
    /// First mission seed (evaluation block).
    pub first_seed: u64,
    /// Vehicle counts.
    pub vehicles: Vec<usize>,
    /// Vehicle model.
    pub model: ModelKind,
    /// Mission limit, simulated seconds.
    pub time_limit_s: f64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Worker threads (missions are independent; results do not depend on this).
    pub threads: usize,
}

impl Default for GeneraliseOptions {
    fn default() -> Self {
        Self {
            rooms: 50,
            buildings: 20,
            first_map_seed: HELD_OUT_SEEDS.start,
            first_seed: scoutflow_runner::seeds::EVAL_SEED + 80_000,
            vehicles: vec![1, 2, 4],
            model: ModelKind::Iris,
            time_limit_s: 1800.0,
            view_radius_m: 1.0,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

/// One generated world of the held-out set.
#[derive(Debug, Clone)]
pub struct GenWorld {
    /// `room` or `building`.
    pub set: &'static str,
    /// Its generator config (seed, kind, rooms wanted).
    pub config: GenConfig,
    /// The map.
    pub map: Map,
}

/// The held-out set: `opts.rooms` single rooms and `opts.buildings` buildings of 3 to 12 rooms
/// (kinds in turn), each with 8 starts, from the held-out map seeds.
pub fn held_out_worlds(opts: &GeneraliseOptions) -> Result<Vec<GenWorld>, EvalError> {
    let mut out = Vec::new();
    let bad = |cfg: &GenConfig, e: scoutflow_mapgen::GenError| EvalError::Planner {
        name: format!("map generator, {cfg:?}"),
        reason: e.to_string(),
    };
    for i in 0..opts.rooms as u64 {
        let cfg = GenConfig::new(opts.first_map_seed + i, Kind::Room).with_starts(8);
        let map = generate_map(&cfg).map_err(|e| bad(&cfg, e))?;
        out.push(GenWorld {
            set: "room",
            config: cfg,
            map,
        });
    }
    for i in 0..opts.buildings {
        let kind = BUILDING_KINDS[i % BUILDING_KINDS.len()];
        let rooms = 3 + (i * 7) % 10;
        let cfg = GenConfig::new(opts.first_map_seed + BUILDING_SEED_OFFSET + i as u64, kind)
            .with_rooms(rooms)
            .with_starts(8);
        let map = generate_map(&cfg).map_err(|e| bad(&cfg, e))?;
        out.push(GenWorld {
            set: "building",
            config: cfg,
            map,
        });
    }
    Ok(out)
}

/// One mission's result.
#[derive(Debug, Clone, Serialize)]
pub struct GenMission {
    /// Map name (`gen-KIND-SEED`).
    pub world: String,
    /// `room` or `building`.
    pub set: String,
    /// Stack.
    pub stack: String,
    /// Pose noise.
    pub noisy: bool,
    /// Vehicles.
    pub vehicles: usize,
    /// Mission seed.
    pub seed: u64,
    /// Completed by true area.
    pub completed: bool,
    /// Contacts of any kind.
    pub collisions: u32,
    /// Simulated time, s.
    pub time_s: f64,
    /// N-vehicle bound, s.
    pub bound_s: f64,
    /// True area of each room at the end, percent.
    pub room_true_pct: Vec<f64>,
    /// Whether the map had fewer starts than vehicles (not flown).
    pub not_flown: bool,
}

/// One row: a stack on one set, pose and vehicle count.
#[derive(Debug, Clone, Serialize)]
pub struct GenRow {
    /// Stack name.
    pub stack: String,
    /// `room` or `building`.
    pub set: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// Vehicles.
    pub vehicles: usize,
    /// Missions flown.
    pub missions: usize,
    /// Maps with fewer starts than vehicles (not flown).
    pub not_flown: usize,
    /// Completed by true area.
    pub completed: usize,
    /// Missions with a collision.
    pub collided: usize,
    /// Lowest true area of any room at the end, percent.
    pub lowest_room_pct: f64,
    /// Mean true area over every room of every mission, percent.
    pub mean_room_pct: MeanCi,
    /// Time over the N-vehicle bound, completed missions.
    pub ratio: MeanCi,
    /// Highest time over bound of a completed mission.
    pub worst_ratio: f64,
    /// The worst mission (index into the report's missions).
    pub worst: Option<usize>,
}

/// The report.
#[derive(Debug, Clone, Serialize)]
pub struct GeneraliseReport {
    /// What was flown: map seeds, mission seeds.
    pub first_map_seed: u64,
    /// First mission seed.
    pub first_seed: u64,
    /// Rows.
    pub rows: Vec<GenRow>,
    /// Every mission.
    pub missions: Vec<GenMission>,
    /// View radius, m.
    #[serde(skip)]
    pub view_radius_m: f64,
    /// The worlds (for pictures).
    #[serde(skip)]
    pub worlds: Vec<GenWorld>,
    /// The worst mission of each row: (row, world, its summary with paths).
    #[serde(skip)]
    pub examples: Vec<(usize, usize, SwarmSummary)>,
}

/// Flies every contender on the held-out set; `progress` hears each row as it ends.
pub fn eval_generalise(
    opts: &GeneraliseOptions,
    contenders: &[Contender],
    progress: &mut dyn FnMut(&GenRow),
) -> Result<GeneraliseReport, EvalError> {
    let worlds = held_out_worlds(opts)?;
    let mut missions = Vec::new();
    let mut rows = Vec::new();
    let mut examples = Vec::new();
    for contender in contenders {
        // The contender's planner must be made; a failure later fails the mission loudly.
        (contender.make)().map_err(|reason| EvalError::Planner {
            name: contender.name.clone(),
            reason,
        })?;
        for set in ["room", "building"] {
            let in_set: Vec<usize> = (0..worlds.len())
                .filter(|&i| worlds[i].set == set)
                .collect();
            for noisy in [false, true] {
                for &vehicles in &opts.vehicles {
                    let failed = AtomicBool::new(false);
                    let flown = par_map(in_set.len(), opts.threads, &|k| {
                        let w = &worlds[in_set[k]];
                        let seed = opts.first_seed + 2 * in_set[k] as u64 + u64::from(noisy);
                        fly(opts, contender, w, noisy, vehicles, seed, &failed)
                    });
                    if failed.load(Ordering::Relaxed) {
                        return Err(EvalError::Planner {
                            name: contender.name.clone(),
                            reason: "its planner could not be made for a vehicle".into(),
                        });
                    }
                    let start = missions.len();
                    let mut summaries = Vec::new();
                    for m in flown {
                        let (m, s) = m?;
                        missions.push(m);
                        summaries.push(s);
                    }
                    let row = summarise(&missions, start, contender, set, noisy, vehicles);
                    // Keep the worst mission's paths for its picture.
                    if let Some(i) = row.worst
                        && let Some(Some(s)) = summaries.into_iter().nth(i - start)
                    {
                        examples.push((rows.len(), in_set[i - start], s));
                    }
                    progress(&row);
                    rows.push(row);
                }
            }
        }
    }
    Ok(GeneraliseReport {
        first_map_seed: opts.first_map_seed,
        first_seed: opts.first_seed,
        rows,
        missions,
        view_radius_m: opts.view_radius_m,
        worlds,
        examples,
    })
}

fn fly(
    opts: &GeneraliseOptions,
    contender: &Contender,
    w: &GenWorld,
    noisy: bool,
    vehicles: usize,
    seed: u64,
    failed: &AtomicBool,
) -> Result<(GenMission, Option<SwarmSummary>), EvalError> {
    let base = GenMission {
        world: w.map.name.clone(),
        set: w.set.to_string(),
        stack: contender.name.clone(),
        noisy,
        vehicles,
        seed,
        completed: false,
        collisions: 0,
        time_s: 0.0,
        bound_s: 0.0,
        room_true_pct: Vec::new(),
        not_flown: true,
    };
    if w.map.starts.len() < vehicles {
        return Ok((base, None));
    }
    let mut m = MissionConfig::new(w.map.clone());
    m.model = opts.model;
    m.noise = PoseNoise::when(noisy);
    m.seed = seed;
    m.world.view_radius_m = opts.view_radius_m;
    m.time_limit_s = opts.time_limit_s;
    let cfg = SwarmConfig::new(m, vehicles);
    let limits = Limits::default();
    let make = || match (contender.make)() {
        Ok(lp) => lp,
        Err(_) => {
            failed.store(true, Ordering::Relaxed);
            LocalPlanner::scripted(limits)
        }
    };
    let s = run_swarm(&cfg, &make).map_err(|e| EvalError::Swarm {
        world: w.map.name.clone(),
        vehicles,
        seed,
        reason: e.to_string(),
    })?;
    let mission = GenMission {
        completed: s.completed,
        collisions: s.collisions_static + s.collisions_vehicle,
        time_s: s.sim_time_s,
        bound_s: s.bound_s,
        room_true_pct: s.room_true_pct.clone(),
        not_flown: false,
        ..base
    };
    Ok((mission, Some(s)))
}

fn summarise(
    missions: &[GenMission],
    start: usize,
    contender: &Contender,
    set: &str,
    noisy: bool,
    vehicles: usize,
) -> GenRow {
    let these: Vec<(usize, &GenMission)> = missions
        .iter()
        .enumerate()
        .skip(start)
        .filter(|(_, m)| !m.not_flown)
        .collect();
    // A bound under a second (several vehicles whose first views nearly reach the threshold)
    // makes a ratio that says nothing; such missions count everywhere but in the ratio.
    let ratio_of = |m: &GenMission| {
        if m.completed && m.bound_s >= MIN_BOUND_FOR_RATIO_S {
            Some(m.time_s / m.bound_s)
        } else {
            None
        }
    };
    // Worst: collided, else not completed, else the highest time over bound.
    let badness = |m: &GenMission| {
        (
            u8::from(m.collisions > 0),
            u8::from(!m.completed),
            ratio_of(m).unwrap_or(0.0),
        )
    };
    let worst = these
        .iter()
        .max_by(|a, b| {
            let (x, y) = (badness(a.1), badness(b.1));
            x.0.cmp(&y.0)
                .then(x.1.cmp(&y.1))
                .then(x.2.total_cmp(&y.2))
                .then(b.0.cmp(&a.0))
        })
        .map(|(i, _)| *i);
    let rooms: Vec<f64> = these
        .iter()
        .flat_map(|(_, m)| m.room_true_pct.iter().copied())
        .collect();
    GenRow {
        stack: contender.name.clone(),
        set: set.to_string(),
        pose: if noisy { "noisy" } else { "clean" }.to_string(),
        vehicles,
        missions: these.len(),
        not_flown: missions.len() - start - these.len(),
        completed: these.iter().filter(|(_, m)| m.completed).count(),
        collided: these.iter().filter(|(_, m)| m.collisions > 0).count(),
        lowest_room_pct: rooms.iter().copied().fold(f64::NAN, f64::min),
        mean_room_pct: MeanCi::of(rooms.iter().copied()),
        ratio: MeanCi::of(these.iter().filter_map(|(_, m)| ratio_of(m))),
        worst_ratio: these
            .iter()
            .filter_map(|(_, m)| ratio_of(m))
            .fold(f64::NAN, f64::max),
        worst,
    }
}

impl GeneraliseReport {
    /// The report as markdown: how it was made, the rows, the goal.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "## Generalisation: generated held-out rooms and buildings\n\nMap seeds from {} (`scoutflow_mapgen` held-out block: single rooms from {}, buildings of 3 to 12 rooms from {}, kinds house, office, hall, warehouse in turn), mission seeds from {} (evaluation block); every mission flies the swarm runner (one vehicle is a swarm of one), threshold 50 % by true area. `lowest room` is the lowest true area of any room at the end; `time / bound` is over the N-vehicle bound, completed missions whose bound is at least 1 s.\n\n",
            self.first_map_seed,
            self.first_map_seed,
            self.first_map_seed + BUILDING_SEED_OFFSET,
            self.first_seed
        ));
        s.push_str("| stack | set | pose | vehicles | missions | completed | collided | lowest room % | room true % mean ± 95 % | time / bound, mean ± 95 % | worst time / bound | worst mission | not flown (too few starts) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let worst = r
                .worst
                .and_then(|i| self.missions.get(i))
                .map_or("-".to_string(), |m| format!("{} seed {}", m.world, m.seed));
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {} | {} | {} | {} | {} |\n",
                r.stack,
                r.set,
                r.pose,
                r.vehicles,
                r.missions,
                r.completed,
                r.collided,
                r.lowest_room_pct,
                r.mean_room_pct.show(1),
                r.ratio.show(2),
                if r.worst_ratio.is_finite() {
                    format!("{:.2}", r.worst_ratio)
                } else {
                    "-".to_string()
                },
                worst,
                r.not_flown
            ));
        }
        s.push_str(&self.per_building_markdown());
        s
    }

    /// Per held-out building, for each stack and pose: time over the N-vehicle bound with 1, 2
    /// and 4 vehicles (completed missions), and whether 2 vehicles were at least as fast as 1.
    fn per_building_markdown(&self) -> String {
        let mut s = String::from(
            "\n### Swarm on each held-out building\n\nTime over the N-vehicle bound (`-`: not completed), and the time of 2 and of 4 vehicles over the time of 1.\n\n| stack | pose | building | rooms | x1 time / bound | x2 time / bound | x4 time / bound | x2 time / x1 time | x4 time / x1 time |\n|---|---|---|---|---|---|---|---|---|\n",
        );
        let mut stacks: Vec<&str> = Vec::new();
        for m in &self.missions {
            if !stacks.contains(&m.stack.as_str()) {
                stacks.push(&m.stack);
            }
        }
        let mut slower = Vec::new();
        for stack in stacks {
            for noisy in [false, true] {
                for w in self.worlds.iter().filter(|w| w.set == "building") {
                    let find = |n: usize| {
                        self.missions.iter().find(|m| {
                            m.stack == stack
                                && m.noisy == noisy
                                && m.vehicles == n
                                && m.world == w.map.name
                                && !m.not_flown
                        })
                    };
                    let ratio = |n: usize| {
                        find(n)
                            .filter(|m| m.completed && m.bound_s > 0.0)
                            .map_or("-".to_string(), |m| format!("{:.2}", m.time_s / m.bound_s))
                    };
                    let over_one = |n: usize| match (find(n), find(1)) {
                        (Some(a), Some(b)) if a.completed && b.completed && b.time_s > 0.0 => {
                            Some(a.time_s / b.time_s)
                        }
                        _ => None,
                    };
                    if over_one(2).is_some_and(|x| x > 1.0) {
                        slower.push(format!(
                            "{stack} {} {}",
                            if noisy { "noisy" } else { "clean" },
                            w.map.name
                        ));
                    }
                    let show = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2}"));
                    s.push_str(&format!(
                        "| {stack} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                        if noisy { "noisy" } else { "clean" },
                        w.map.name,
                        w.map.rooms.len(),
                        ratio(1),
                        ratio(2),
                        ratio(4),
                        show(over_one(2)),
                        show(over_one(4)),
                    ));
                }
            }
        }
        s.push_str(&if slower.is_empty() {
            "\nTwo vehicles were never slower than one.\n".to_string()
        } else {
            format!(
                "\nTwo vehicles were slower than one on: {}.\n",
                slower.join(", ")
            )
        });
        s
    }

    /// Draws the worst mission of each row into `dir` (`worst-STACK-SET-POSE-xN.png`, every
    /// vehicle's path over the cells it truly explored); returns the files written.
    pub fn write_pictures(&self, dir: &Path) -> Result<Vec<PathBuf>, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
        let mut files = Vec::new();
        for (row, world, summary) in &self.examples {
            let (Some(r), Some(w)) = (self.rows.get(*row), self.worlds.get(*world)) else {
                continue;
            };
            let png = crate::swarm::swarm_picture(&w.map, summary, self.view_radius_m)?;
            let name = format!(
                "worst-{}-{}-{}-x{}.png",
                r.stack.replace('+', "_"),
                r.set,
                r.pose,
                r.vehicles
            );
            let path = dir.join(name);
            std::fs::write(&path, png).map_err(|e| format!("writing {}: {e}", path.display()))?;
            files.push(path);
        }
        Ok(files)
    }
}
