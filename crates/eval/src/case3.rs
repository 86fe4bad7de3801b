//! Case 3: the whole framework in the three worlds of the paper's Figure 9 (four rooms with
//! central walls; a hall with an adjoined room; four rooms with central walls and obstacles),
//! clean and noisy pose: the time until every room is at least 50 % searched, beside the
//! mission's kinematic lower bound (SPEC.md).
//!
//! Every mission starts at the map's start pose 0 (the paper's single-vehicle start), so a launched
//! mission of the same world and seed is comparable row for row; the seed drives the pose noise.

use std::path::{Path, PathBuf};

use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::{RoomKind, load_map};
use scoutflow_render::{Chart, Series, render_chart};
use scoutflow_runner::{MissionConfig, MissionSummary, run_mission_with};
use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use serde::Serialize;

use crate::case1::pose_name;
use crate::common::{Contender, EvalError, Trial, fmt_opt};
use crate::paper::PaperReference;
use crate::stats::{MeanCi, RateCi};

/// The three worlds of case 3, by map name (`<maps_dir>/<name>.yaml`).
pub const CASE3_WORLDS: [&str; 3] = [
    "case3-four-rooms",
    "case3-hall",
    "case3-four-rooms-obstacles",
];

/// The goal: every mission within this factor of its kinematic lower bound.
pub const CASE3_RATIO_GOAL: f64 = 1.4;

/// The scripted local planner as a contender (named `scripted`), case 3's default planner.
pub fn scripted_contender(limits: Limits) -> Contender {
    Contender {
        name: "scripted".to_string(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle, RoomKind::General],
        make: Box::new(move || Ok(LocalPlanner::scripted(limits))),
    }
}

/// The first seed of case 3 (evaluation block, SPEC.md): the clean mission's; the noisy ones
/// follow it.
pub const CASE3_SEED: u64 = scoutflow_runner::seeds::EVAL_SEED + 30_000;

/// How to run case 3.
#[derive(Debug, Clone)]
pub struct Case3Options {
    /// Folder holding the worlds' map files.
    pub maps_dir: PathBuf,
    /// Seeds of the noisy-pose missions, one mission each.
    pub noisy_seeds: Vec<u64>,
    /// Seed of the clean-pose mission.
    pub clean_seed: u64,
    /// Vehicle model (SPEC.md: iris).
    pub model: ModelKind,
    /// Mission limit, simulated seconds.
    pub time_limit_s: f64,
    /// Global planner name: `exact` or `greedy`.
    pub global_planner: String,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Worlds to run, by map name.
    pub worlds: Vec<String>,
    /// Mark the belief the old, optimistic way (to measure what the conservative belief costs).
    pub optimistic_belief: bool,
    /// Keep every in-process mission's trace (JSON Lines) in the report, for
    /// [`Case3Report::traces`] and [`breakdown`].
    pub keep_traces: bool,
}

impl Default for Case3Options {
    fn default() -> Self {
        Self {
            maps_dir: "maps".into(),
            noisy_seeds: (CASE3_SEED + 1..=CASE3_SEED + 40).collect(),
            clean_seed: CASE3_SEED,
            model: ModelKind::Iris,
            time_limit_s: 1800.0,
            global_planner: "exact".to_string(),
            view_radius_m: 1.0,
            worlds: CASE3_WORLDS.iter().map(|w| w.to_string()).collect(),
            optimistic_belief: false,
            keep_traces: false,
        }
    }
}

/// One room of a case 3 mission: when the vehicle declared it searched, and its true area then.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoomAtDeclaration {
    /// Room id.
    pub id: String,
    /// When it was declared searched, seconds (null: never).
    pub declared_at_s: Option<f64>,
    /// Its true area at that declaration, percent.
    pub true_at_declared_pct: Option<f64>,
    /// Its true area at the end of the mission, percent.
    pub true_at_end_pct: f64,
}

/// One mission of the case 3 table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case3Row {
    /// World (map name).
    pub world: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// `in-process` or `launched`.
    pub runner: String,
    /// The mission's seed.
    pub seed: u64,
    /// Local planner.
    pub planner: String,
    /// Global planner.
    pub global_planner: String,
    /// The whole stack as flown (every local policy, the guard, the global planner).
    pub stack: String,
    /// Whether the mission completed by the truth: every room declared searched with its
    /// true area at 50 % or more at the declaration.
    pub completed: bool,
    /// How it ended (`completed`, `declared-short`, `collided`, `time-limit`, `stuck`, ...).
    pub outcome: String,
    /// Per room: the declaration and the true area then.
    pub rooms: Vec<RoomAtDeclaration>,
    /// Time until every room was searched, seconds; null when the mission did not complete.
    pub time_s: Option<f64>,
    /// Kinematic lower bound of the mission (SPEC.md), seconds.
    pub bound_s: f64,
    /// `time_s / bound_s`; null when the mission did not complete.
    pub ratio: Option<f64>,
    /// Collisions (0 or 1: a collision ends the mission).
    pub collisions: u32,
    /// The paper's time for the same world and pose, seconds (reference data).
    pub paper_time_s: Option<f64>,
}

impl Case3Row {
    /// The row of a mission summary, for a mission of `world` run by `runner`.
    pub fn from_summary(runner: &str, summary: &MissionSummary, world: &str) -> Case3Row {
        Self::from_parts(
            runner,
            world,
            Parts {
                completed: summary.completed,
                sim_time_s: summary.sim_time_s,
                bound_s: summary.bound_s,
                collisions: summary.collisions,
                noisy: summary.noisy,
                seed: summary.seed,
                planner: summary.planner.clone(),
                global_planner: summary.global_planner.clone(),
                stack: summary.stack.clone(),
                outcome: summary.outcome.as_str().to_string(),
                rooms: summary
                    .rooms
                    .iter()
                    .map(|r| RoomAtDeclaration {
                        id: r.id.clone(),
                        declared_at_s: r.searched_at_s,
                        true_at_declared_pct: r.true_area_at_declared_pct,
                        true_at_end_pct: r.area_pct,
                    })
                    .collect(),
            },
        )
    }

    /// The row of a mission summary in its JSON form (the summary record of a trace, or what a
    /// launched mission reports). A `bound_s` of null reads as infinite (JSON has no infinity).
    pub fn from_summary_json(
        runner: &str,
        summary: &serde_json::Value,
        world: &str,
    ) -> Result<Case3Row, EvalError> {
        let bad = |field: &str, want: &str| EvalError::Planner {
            name: runner.to_string(),
            reason: format!("mission summary of {world}: field {field:?} is missing or not {want}"),
        };
        let bool_of = |f: &str| {
            summary
                .get(f)
                .and_then(|v| v.as_bool())
                .ok_or_else(|| bad(f, "a bool"))
        };
        let f64_of = |f: &str| {
            summary
                .get(f)
                .and_then(|v| v.as_f64())
                .ok_or_else(|| bad(f, "a number"))
        };
        let u64_of = |f: &str| {
            summary
                .get(f)
                .and_then(|v| v.as_u64())
                .ok_or_else(|| bad(f, "a whole number"))
        };
        let str_of = |f: &str| {
            summary
                .get(f)
                .and_then(|v| v.as_str())
                .map(str::to_string)
                .ok_or_else(|| bad(f, "a string"))
        };
        let bound_s = match summary.get("bound_s") {
            Some(serde_json::Value::Null) => f64::INFINITY,
            _ => f64_of("bound_s")?,
        };
        let collisions = u32::try_from(u64_of("collisions")?)
            .map_err(|_| bad("collisions", "a count below 2^32"))?;
        let rooms = summary
            .get("rooms")
            .and_then(|v| v.as_array())
            .ok_or_else(|| bad("rooms", "a list"))?
            .iter()
            .map(|r| RoomAtDeclaration {
                id: r
                    .get("id")
                    .and_then(|v| v.as_str())
                    .unwrap_or_default()
                    .to_string(),
                declared_at_s: r.get("searched_at_s").and_then(|v| v.as_f64()),
                true_at_declared_pct: r.get("true_area_at_declared_pct").and_then(|v| v.as_f64()),
                true_at_end_pct: r
                    .get("area_pct")
                    .and_then(|v| v.as_f64())
                    .unwrap_or(f64::NAN),
            })
            .collect();
        Ok(Self::from_parts(
            runner,
            world,
            Parts {
                completed: bool_of("completed")?,
                sim_time_s: f64_of("sim_time_s")?,
                bound_s,
                collisions,
                noisy: bool_of("noisy")?,
                seed: u64_of("seed")?,
                planner: str_of("planner")?,
                global_planner: str_of("global_planner")?,
                stack: str_of("stack")?,
                outcome: str_of("outcome")?,
                rooms,
            },
        ))
    }

    fn from_parts(runner: &str, world: &str, p: Parts) -> Case3Row {
        let time_s = p.completed.then_some(p.sim_time_s);
        let ratio = time_s
            .filter(|_| p.bound_s.is_finite() && p.bound_s > 0.0)
            .map(|t| t / p.bound_s);
        Case3Row {
            world: world.to_string(),
            pose: pose_name(p.noisy).to_string(),
            runner: runner.to_string(),
            seed: p.seed,
            planner: p.planner,
            global_planner: p.global_planner,
            stack: p.stack,
            completed: p.completed,
            outcome: p.outcome,
            rooms: p.rooms,
            time_s,
            bound_s: p.bound_s,
            ratio,
            collisions: p.collisions,
            paper_time_s: None,
        }
    }

    /// The same row with the paper's time for its world and pose filled in.
    pub fn with_paper(mut self, paper: Option<&PaperReference>) -> Case3Row {
        self.paper_time_s = paper
            .and_then(|p| p.case3_row(&self.world, &self.pose))
            .map(|p| p.time_s);
        self
    }

    /// Whether every room the vehicle declared searched had a true area of `threshold_pct` or
    /// more at its declaration (rooms never declared, as after a collision, do not count; a
    /// mission that declared none is false).
    pub fn true_at_declaration(&self, threshold_pct: f64) -> bool {
        let declared: Vec<f64> = self
            .rooms
            .iter()
            .filter_map(|r| r.true_at_declared_pct)
            .collect();
        !declared.is_empty() && declared.iter().all(|&p| p >= threshold_pct)
    }

    /// The room with the least true area at its declaration: (id, percent).
    pub fn worst_room(&self) -> Option<(&str, f64)> {
        self.rooms
            .iter()
            .filter_map(|r| r.true_at_declared_pct.map(|p| (r.id.as_str(), p)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// Whether the row meets the goal: completed, within [`CASE3_RATIO_GOAL`] of its
    /// bound, no collision.
    pub fn meets_goal(&self) -> bool {
        self.completed && self.collisions == 0 && self.ratio.is_some_and(|r| r <= CASE3_RATIO_GOAL)
    }
}

/// The summary fields a row is made of.
struct Parts {
    completed: bool,
    sim_time_s: f64,
    bound_s: f64,
    collisions: u32,
    noisy: bool,
    seed: u64,
    planner: String,
    global_planner: String,
    stack: String,
    outcome: String,
    rooms: Vec<RoomAtDeclaration>,
}

/// The case 3 result: one row per mission, and the summaries of the in-process missions.
#[derive(Debug, Clone, Serialize)]
pub struct Case3Report {
    /// `case3`.
    pub case: &'static str,
    /// Vehicle model.
    pub model: String,
    /// Rows, one per mission: per world, the clean mission, then the noisy ones.
    pub rows: Vec<Case3Row>,
    /// `(world, summary)` of every in-process mission, in row order.
    #[serde(skip)]
    pub summaries: Vec<(String, MissionSummary)>,
    /// View radius the in-process missions flew with, metres (for the pictures).
    #[serde(skip)]
    pub view_radius_m: f64,
    /// The search threshold, percent (a room's true area must reach it at its declaration).
    pub threshold_pct: f64,
    /// With [`Case3Options::keep_traces`]: every in-process mission's configuration and trace,
    /// in row order.
    #[serde(skip)]
    pub traces: Vec<MissionTrace>,
}

/// One in-process mission's trace, with the configuration that flew it.
#[derive(Debug, Clone)]
pub struct MissionTrace {
    /// Index of its row in the report.
    pub row: usize,
    /// The mission's configuration.
    pub config: MissionConfig,
    /// Its trace, JSON Lines (`scoutflow_runner::read_trace`).
    pub jsonl: Vec<u8>,
}

/// Runs case 3 in process with each contender's local planner: per contender and world, the
/// clean mission (`clean_seed`), then one noisy mission per noisy seed; `progress` is called
/// after each row.
pub fn eval_case3(
    opts: &Case3Options,
    contenders: &[Contender],
    progress: &mut dyn FnMut(&Case3Row),
) -> Result<Case3Report, EvalError> {
    let mut rows = Vec::new();
    let mut summaries = Vec::new();
    let mut traces = Vec::new();
    for contender in contenders {
        for world in &opts.worlds {
            let map = load_map(&opts.maps_dir.join(format!("{world}.yaml")))?;
            let runs = std::iter::once((false, opts.clean_seed))
                .chain(opts.noisy_seeds.iter().map(|&s| (true, s)));
            for (noisy, seed) in runs {
                let mut cfg = MissionConfig::new(map.clone());
                cfg.model = opts.model;
                cfg.noise = PoseNoise::when(noisy);
                cfg.seed = seed;
                cfg.world.view_radius_m = opts.view_radius_m;
                cfg.time_limit_s = opts.time_limit_s;
                cfg.map_manager.belief.optimistic = opts.optimistic_belief;
                cfg.global_planner =
                    parse_name(&opts.global_planner).map_err(|reason| EvalError::Planner {
                        name: opts.global_planner.clone(),
                        reason,
                    })?;
                let planner = (contender.make)().map_err(|reason| EvalError::Planner {
                    name: contender.name.clone(),
                    reason,
                })?;
                let mut jsonl = Vec::new();
                let trace: Option<&mut dyn std::io::Write> = if opts.keep_traces {
                    Some(&mut jsonl)
                } else {
                    None
                };
                let s =
                    run_mission_with(&cfg, planner, &contender.name, trace).map_err(|error| {
                        EvalError::Trial {
                            name: format!("{} in {world}", contender.name),
                            seed,
                            error,
                        }
                    })?;
                let row = Case3Row::from_summary("in-process", &s, world);
                progress(&row);
                if opts.keep_traces {
                    traces.push(MissionTrace {
                        row: rows.len(),
                        config: cfg,
                        jsonl,
                    });
                }
                rows.push(row);
                summaries.push((world.clone(), s));
            }
        }
    }
    Ok(Case3Report {
        case: "case3",
        model: opts.model.to_string(),
        rows,
        summaries,
        view_radius_m: opts.view_radius_m,
        threshold_pct: 50.0,
        traces,
    })
}

/// One stretch of one mode: mode, room, start and end time, new true cells, distance flown.
struct Stretch {
    mode: u8,
    room: usize,
    t0: f64,
    t1: f64,
    cells: usize,
    dist_m: f64,
    from: [f64; 2],
    fast_s: f64,
}

/// Where a mission's time went, as markdown: its trace split into stretches of one mode
/// (idle, search, transit) and room, each with its time beside its share of the bound, the
/// distance flown, the time above 0.55 m/s (flying body-diagonally), the new true cells and the
/// area seen per metre. (Was the `case3` example's `--breakdown`.)
pub fn breakdown(name: &str, cfg: &MissionConfig, trace: &[u8]) -> Result<String, String> {
    use scoutflow_runner::{TraceRecord, read_trace};
    use scoutflow_world::{Exploration, World, bounds};
    let world = World::new(cfg.map.clone(), cfg.world);
    let mut ex = Exploration::new(&world);
    let mut runs: Vec<Stretch> = Vec::new();
    let mut last: Option<[f64; 2]> = None;
    let mut bound_s = f64::NAN;
    for rec in read_trace(trace).map_err(|e| e.to_string())? {
        let s = match rec {
            TraceRecord::Sample(s) => s,
            TraceRecord::Summary(v) => {
                bound_s = v["bound_s"].as_f64().unwrap_or(f64::NAN);
                continue;
            }
            _ => continue,
        };
        let p = [s.pose[0], s.pose[1]];
        let new = ex.mark_seen(&world, p);
        let d = last.map_or(0.0, |q| (p[0] - q[0]).hypot(p[1] - q[1]));
        last = Some(p);
        let fast = if s.vel[0].hypot(s.vel[1]) > 0.55 {
            cfg.dt_s
        } else {
            0.0
        };
        match runs.last_mut() {
            Some(r) if r.mode == s.mode && r.room == s.room => {
                r.t1 = s.t + cfg.dt_s;
                r.cells += new;
                r.dist_m += d;
                r.fast_s += fast;
            }
            _ => runs.push(Stretch {
                mode: s.mode,
                room: s.room,
                t0: s.t,
                t1: s.t + cfg.dt_s,
                cells: new,
                dist_m: d,
                from: p,
                fast_s: fast,
            }),
        }
    }
    let r_m = cfg.world.view_radius_m;
    let v = scoutflow_vehicle::top_ground_speed_mps(cfg.model, &cfg.limits);
    let sweep_bound = |room: usize| {
        let area = cfg.map_manager.search_threshold
            * world.explorable_count(room) as f64
            * scoutflow_map::CELL_SIZE_M
            * scoutflow_map::CELL_SIZE_M;
        bounds::sweep_bound_s(area, r_m, v)
    };
    let per_mode = |m: u8| -> f64 {
        // 0.0 + : an empty sum is -0.0, printed "-0.0".
        0.0 + runs
            .iter()
            .filter(|r| r.mode == m)
            .map(|r| r.t1 - r.t0)
            .sum::<f64>()
    };
    let sweep_total: f64 = (0..world.map().rooms.len()).map(sweep_bound).sum();
    let transit_bound = bound_s - sweep_total;
    let (search, transit) = (per_mode(1), per_mode(2));
    let mut out = format!(
        "\n### {name}: {:.1} s (bound {bound_s:.1} s) = idle {:.1} + search {search:.1} (bound {sweep_total:.1}, x{:.2}) + transit {transit:.1} (bound {transit_bound:.1}, x{:.2})\n\n",
        per_mode(0) + search + transit,
        per_mode(0),
        search / sweep_total,
        transit / transit_bound
    );
    out.push_str(&format!(
        "| mode | room | from (s) | time (s) | bound (s) | time / bound | flown (m) | mean speed (m/s) | time > 0.55 m/s (s) | new true cells | area per metre (m2/m, ideal {:.1}) |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        2.0 * r_m
    ));
    for s in &runs {
        let dt = s.t1 - s.t0;
        let bound = match s.mode {
            1 => sweep_bound(s.room),
            2 => world
                .transit_route(s.from, s.room)
                .map_or(f64::NAN, |r| r.length_m / v),
            _ => 0.0,
        };
        let mode = ["idle", "search", "transit"]
            .get(usize::from(s.mode))
            .copied()
            .unwrap_or("?");
        let ratio = if bound > 0.0 {
            format!("{:.2}", dt / bound)
        } else {
            "-".into()
        };
        out.push_str(&format!(
            "| {mode} | {} | {:.1} | {dt:.1} | {bound:.1} | {ratio} | {:.1} | {:.2} | {:.1} | {} | {:.2} |\n",
            world.map().rooms[s.room].id,
            s.t0,
            s.dist_m,
            s.dist_m / dt.max(1e-9),
            s.fast_s,
            s.cells,
            s.cells as f64 * scoutflow_map::CELL_SIZE_M * scoutflow_map::CELL_SIZE_M
                / s.dist_m.max(1e-9)
        ));
    }
    Ok(out)
}

/// Parses a name into whatever type the assignment wants (the global planner kind).
fn parse_name<T: std::str::FromStr>(s: &str) -> Result<T, String>
where
    T::Err: std::fmt::Display,
{
    s.parse().map_err(|e: T::Err| e.to_string())
}

impl Case3Report {
    /// Adds a row (a launched mission's).
    pub fn push(&mut self, row: Case3Row) {
        self.rows.push(row);
    }

    /// Fills in the paper's time of every row.
    pub fn attach_paper(&mut self, paper: Option<&PaperReference>) {
        for r in &mut self.rows {
            *r = r.clone().with_paper(paper);
        }
    }

    /// Whether every row meets the goal ([`Case3Row::meets_goal`]); false for no rows.
    pub fn meets_goal(&self) -> bool {
        !self.rows.is_empty() && self.rows.iter().all(Case3Row::meets_goal)
    }

    /// The markdown report: per stack, world and pose, the missions completed by the truth,
    /// how many had every room at the threshold (true area) when it was declared and the worst
    /// such room, time and time over the bound with 95 % intervals, collisions; the paper's
    /// times beside; then every launched mission; then the goal line.
    pub fn markdown(&self, paper: Option<&PaperReference>) -> String {
        let thr = self.threshold_pct;
        let mut s = format!(
            "| stack | world | pose | runner | missions | completed (truth) | of the missions that declared a room, every declared room >= {thr:.0} % true then | worst room when declared (%) | time (s), mean ± 95 % | bound (s) | time / bound, mean ± 95 % | worst time / bound | collided | paper (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
        );
        for (planner, world, pose, runner) in self.groups() {
            let g: Vec<&Case3Row> = self
                .rows
                .iter()
                .filter(|r| {
                    r.planner == planner && r.world == world && r.pose == pose && r.runner == runner
                })
                .collect();
            let done = g.iter().filter(|r| r.completed).count();
            let declaring = g.iter().filter(|r| r.worst_room().is_some()).count();
            let honest = g.iter().filter(|r| r.true_at_declaration(thr)).count();
            let worst = g
                .iter()
                .filter_map(|r| r.worst_room())
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or("-".to_string(), |(id, p)| format!("{p:.1} ({id})"));
            let time = MeanCi::of(g.iter().filter_map(|r| r.time_s));
            let ratio = MeanCi::of(g.iter().filter_map(|r| r.ratio));
            let worst_ratio = g.iter().filter_map(|r| r.ratio).reduce(f64::max);
            let collided = RateCi::of(g.iter().filter(|r| r.collisions > 0).count(), g.len());
            let paper_s = paper
                .and_then(|p| p.case3_row(&world, &pose))
                .map(|p| p.time_s);
            let bound = g.first().map_or(f64::NAN, |r| r.bound_s);
            s.push_str(&format!(
                "| {planner} | {world} | {pose} | {runner} | {} | {done} | {honest} of {declaring} | {worst} | {} | {bound:.1} | {} | {} | {} | {} |\n",
                g.len(),
                time.show(1),
                ratio.show(2),
                fmt_opt(worst_ratio, 2),
                collided.show(),
                fmt_opt(paper_s, 1)
            ));
        }
        s.push_str(&format!(
            "\n| stack | noisy missions | missions that declared a room | of them, every declared room >= {thr:.0} % true then | worst room when declared |\n|---|---|---|---|---|\n"
        ));
        let mut planners: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !planners.contains(&r.planner.as_str()) {
                planners.push(&r.planner);
            }
        }
        for planner in planners {
            let g: Vec<&Case3Row> = self
                .rows
                .iter()
                .filter(|r| r.planner == planner && r.pose == "noisy")
                .collect();
            let honest = g.iter().filter(|r| r.true_at_declaration(thr)).count();
            let declaring = g.iter().filter(|r| r.worst_room().is_some()).count();
            let worst = g
                .iter()
                .filter_map(|r| r.worst_room().map(|(id, p)| (r, id, p)))
                .min_by(|a, b| a.2.total_cmp(&b.2))
                .map_or("-".to_string(), |(r, id, p)| {
                    format!("{p:.1} % ({}, seed {}, room {id})", r.world, r.seed)
                });
            let frac = if declaring == 0 {
                "-".to_string()
            } else {
                format!(
                    "{honest} of {declaring} ({:.1} %)",
                    100.0 * honest as f64 / declaring as f64
                )
            };
            s.push_str(&format!(
                "| {planner} | {} | {declaring} | {frac} | {worst} |\n",
                g.len()
            ));
        }
        let stacks: Vec<String> = {
            let mut v: Vec<String> = Vec::new();
            for r in &self.rows {
                let line = format!("- `{}`: {}", r.planner, r.stack);
                if !v.contains(&line) {
                    v.push(line);
                }
            }
            v
        };
        s.push_str("\nStacks as flown:\n\n");
        s.push_str(&stacks.join("\n"));
        s.push('\n');
        let missed = self.rows.iter().filter(|r| !r.meets_goal()).count();
        s.push('\n');
        if self.meets_goal() {
            s.push_str(&format!(
                "Every mission completed (truth), within {CASE3_RATIO_GOAL}x its bound, with 0 collisions.\n"
            ));
        } else if self.rows.is_empty() {
            s.push_str("No missions.\n");
        } else {
            s.push_str(&format!(
                "{missed} of {} missions are not completed (truth), over {CASE3_RATIO_GOAL}x their bound, or collided (the {CASE3_RATIO_GOAL}x goal was set against an earlier bound that was not a bound; against the true bound no stack meets it).\n",
                self.rows.len()
            ));
        }
        s
    }

    /// (planner, world, pose, runner) in the order they first appear.
    fn groups(&self) -> Vec<(String, String, String, String)> {
        let mut out: Vec<(String, String, String, String)> = Vec::new();
        for r in &self.rows {
            let key = (
                r.planner.clone(),
                r.world.clone(),
                r.pose.clone(),
                r.runner.clone(),
            );
            if !out.contains(&key) {
                out.push(key);
            }
        }
        out
    }

    /// Writes the pictures into `dir` ([`case3_pictures`]).
    pub fn write_pictures(&self, dir: &Path, maps_dir: &Path) -> Result<Vec<PathBuf>, String> {
        case3_pictures(self, maps_dir, dir)
    }
}

/// Writes, per world with in-process missions, the clean mission's trajectory
/// (`trajectory-<world>-clean.png`) and the true area over time of every mission of the world
/// (`coverage-<world>.png`) into `out_dir`; returns the files written.
pub fn case3_pictures(
    report: &Case3Report,
    maps_dir: &Path,
    out_dir: &Path,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    // The pictures show the first stack's missions (the scripted planner's in the reports).
    let first = report
        .summaries
        .first()
        .map(|(_, s)| s.planner.clone())
        .unwrap_or_default();
    let mut worlds: Vec<&str> = Vec::new();
    for (w, _) in &report.summaries {
        if !worlds.contains(&w.as_str()) {
            worlds.push(w);
        }
    }
    let mut written = Vec::new();
    for world in worlds {
        let missions: Vec<&MissionSummary> = report
            .summaries
            .iter()
            .filter(|(w, s)| w == world && s.planner == first)
            .map(|(_, s)| s)
            .collect();
        let write = |name: String, png: Vec<u8>| {
            let path = out_dir.join(name);
            std::fs::write(&path, png).map_err(|e| format!("{}: {e}", path.display()))?;
            Ok::<PathBuf, String>(path)
        };
        let png = render_chart(&coverage_over_time(world, &missions)).map_err(|e| e.to_string())?;
        written.push(write(format!("coverage-{world}.png"), png)?);
        if let Some(clean) = missions.iter().find(|s| !s.noisy) {
            let file = maps_dir.join(format!("{world}.yaml"));
            let map = load_map(&file).map_err(|e| e.to_string())?;
            let png = crate::pictures::trajectory_picture(
                &map,
                &as_trial(world, clean, report.view_radius_m),
            )?;
            written.push(write(format!("trajectory-{world}-clean.png"), png)?);
        }
    }
    Ok(written)
}

/// True area of the whole map over time, one curve per mission, and the bound as a dashed line.
fn coverage_over_time(world: &str, missions: &[&MissionSummary]) -> Chart {
    let mut series: Vec<Series> = missions
        .iter()
        .map(|s| Series {
            label: format!(
                "{} seed {}{}",
                pose_name(s.noisy),
                s.seed,
                if s.completed {
                    format!(": {:.0} s", s.sim_time_s)
                } else {
                    ": not completed".to_string()
                }
            ),
            points: s.area_timeline.clone(),
            dashed: false,
        })
        .collect();
    if let Some(b) = missions
        .first()
        .map(|s| s.bound_s)
        .filter(|b| b.is_finite())
    {
        series.push(Series {
            label: format!("bound {b:.0} s"),
            points: vec![[b, 0.0], [b, 100.0]],
            dashed: true,
        });
    }
    Chart {
        title: format!("true area of {world} over time (every room 50 % ends a mission)"),
        x_label: "time (s)".to_string(),
        y_label: "true area searched (%)".to_string(),
        series,
        size_px: (800, 480),
    }
}

/// A mission as a trial, for [`crate::pictures::trajectory_picture`].
fn as_trial(world: &str, s: &MissionSummary, view_radius_m: f64) -> Trial {
    let start = s.path.first().copied().unwrap_or([0.0, 0.0]);
    Trial {
        policy: s.planner.clone(),
        environment: world.to_string(),
        pose: pose_name(s.noisy).to_string(),
        seed: s.seed,
        start: [start[0], start[1], 0.0],
        view_radius_m,
        time_s: s.sim_time_s,
        area_pct: s.area_timeline.last().map_or(f64::NAN, |p| p[1]),
        collided: s.collisions > 0,
        completed: s.completed,
        time_to_90_s: None,
        bound_s: s.bound_s,
        bound_90_s: None,
        failed: s.inference_errors > 0,
        timeline: s.area_timeline.clone(),
        path: s.path.clone(),
    }
}
