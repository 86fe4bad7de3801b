//! `scoutflow eval rooms`: the Case 1 protocol on generated single rooms that no tuning step saw.
//!
//! Room `i` is `scoutflow_mapgen`'s single room of map seed `HELD_OUT_SEEDS.start + i` (3 to 10 m
//! a side, 0 to 4 obstacles of five shapes: rooms of every kind, `empty`, `one-obstacle` and
//! `general`); every contender flies it once with clean and once with noisy pose, from the start
//! pose of trial seed `seed + i`, for 180 s or until a collision or every cell is seen. Every
//! contender flies the same rooms and seeds, so each row is also compared with the scripted
//! planner's trial by trial (the paired difference of true area, with its interval). The worst
//! trial of each row (a collision, else the lowest true area) is drawn.

use std::path::{Path, PathBuf};

use scoutflow_map::Map;
use scoutflow_mapgen::{GenConfig, HELD_OUT_SEEDS, Kind, generate_map};
use scoutflow_vehicle::ModelKind;
use serde::Serialize;

use crate::case1::{Bounds, Case1Options, fly_search_trial, pose_name};
use crate::common::{Contender, EvalError, Trial, fmt_opt, par_map};
use crate::stats::{MeanCi, RateCi};

/// What `eval rooms` flies.
#[derive(Debug, Clone)]
pub struct RoomsOptions {
    /// Generated rooms (each flown clean and noisy).
    pub rooms: usize,
    /// First map seed (the held-out block).
    pub first_map_seed: u64,
    /// Seed of room 0's trials (room i: `seed + i`; evaluation block).
    pub seed: u64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Vehicle model.
    pub model: ModelKind,
    /// Trial limit, seconds (Case 1: 180).
    pub time_limit_s: f64,
    /// Worker threads (the result does not depend on it).
    pub threads: usize,
}

impl Default for RoomsOptions {
    fn default() -> Self {
        Self {
            rooms: 200,
            first_map_seed: HELD_OUT_SEEDS.start,
            seed: scoutflow_runner::seeds::EVAL_SEED + 90_000,
            view_radius_m: 1.0,
            model: ModelKind::Iris,
            time_limit_s: 180.0,
            threads: crate::common::default_threads(),
        }
    }
}

/// One generated room of the set.
#[derive(Debug, Clone)]
pub struct GenRoom {
    /// Its map (`gen-room-SEED`).
    pub map: Map,
    /// Its room kind (`empty`, `one-obstacle`, `general`).
    pub kind: String,
    bounds: Bounds,
}

/// The generated rooms `first_map_seed .. first_map_seed + rooms`, with their bounds.
pub fn generated_rooms(opts: &RoomsOptions) -> Result<Vec<GenRoom>, EvalError> {
    let case1 = case1_options(opts);
    let maps: Vec<Result<Map, EvalError>> = par_map(opts.rooms, opts.threads, &|i| {
        let cfg = GenConfig::new(opts.first_map_seed + i as u64, Kind::Room).with_starts(1);
        generate_map(&cfg).map_err(|e| EvalError::Planner {
            name: format!("map generator, {cfg:?}"),
            reason: e.to_string(),
        })
    });
    let mut out = Vec::with_capacity(maps.len());
    for map in maps {
        let map = map?;
        let kind = map
            .rooms
            .first()
            .map_or("empty", |r| r.kind.as_str())
            .to_string();
        let bounds = Bounds::of(&map, &case1);
        out.push(GenRoom { map, kind, bounds });
    }
    Ok(out)
}

fn case1_options(opts: &RoomsOptions) -> Case1Options {
    Case1Options {
        trials: opts.rooms,
        seed: opts.seed,
        view_radius_m: opts.view_radius_m,
        model: opts.model,
        time_limit_s: opts.time_limit_s,
        threads: opts.threads,
        ..Case1Options::default()
    }
}

/// One row: a contender with one pose over every room.
#[derive(Debug, Clone, Serialize)]
pub struct RoomsRow {
    /// Contender.
    pub policy: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// Trials (one per room).
    pub trials: usize,
    /// True area at the end, percent, with its 95 % interval (a failed trial counts 0 %).
    pub area: MeanCi,
    /// Lowest true area of any trial, percent.
    pub min_area_pct: f64,
    /// Collided trials, with the 95 % interval of the rate.
    pub collided: RateCi,
    /// Trials that reached 90 % true area.
    pub reached_90: usize,
    /// Time to 90 % over the room's bound to 90 %, trials that reached it.
    pub ratio_90: MeanCi,
    /// True area minus the scripted planner's on the same room and seed, percentage points
    /// (absent for the scripted planner itself or when it did not fly).
    pub vs_scripted: Option<MeanCi>,
    /// Collided trials per room kind: `[empty, one-obstacle, general]` as (collided, trials).
    pub collided_by_kind: [(usize, usize); 3],
    /// Trials whose policy failed to infer.
    pub failed: usize,
    /// The worst trial: a collision with the lowest area, else the lowest area (index into the
    /// report's trials).
    pub worst: usize,
    /// The stack as flown.
    pub stack: String,
}

/// The report.
#[derive(Debug, Clone, Serialize)]
pub struct RoomsReport {
    /// `rooms`.
    pub case: &'static str,
    /// First map seed.
    pub first_map_seed: u64,
    /// Seed of room 0's trials.
    pub seed: u64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Rooms of each kind: `[empty, one-obstacle, general]`.
    pub rooms_by_kind: [usize; 3],
    /// Rows.
    pub rows: Vec<RoomsRow>,
    /// Every trial (`environment` is the map's name).
    #[serde(skip)]
    pub trials: Vec<Trial>,
    /// The rooms flown.
    #[serde(skip)]
    pub rooms: Vec<GenRoom>,
}

const KINDS: [&str; 3] = ["empty", "one-obstacle", "general"];

fn kind_index(kind: &str) -> usize {
    KINDS.iter().position(|k| *k == kind).unwrap_or(2)
}

/// Flies every contender in every room, clean and noisy; `progress` hears each row.
pub fn eval_rooms(
    contenders: &[Contender],
    opts: &RoomsOptions,
    progress: &mut dyn FnMut(&RoomsRow),
) -> Result<RoomsReport, EvalError> {
    let rooms = generated_rooms(opts)?;
    let case1 = case1_options(opts);
    let mut rows: Vec<RoomsRow> = Vec::new();
    let mut trials: Vec<Trial> = Vec::new();
    let mut scripted: [Option<Vec<f64>>; 2] = [None, None];
    for c in contenders {
        for (p, noisy) in [false, true].into_iter().enumerate() {
            let one = |i: usize| {
                let room = &rooms[i];
                let seed = opts.seed + i as u64;
                fly_search_trial(
                    &room.map,
                    &room.map.name,
                    c,
                    seed,
                    noisy,
                    &case1,
                    room.bounds,
                )
            };
            let mut cell = Vec::with_capacity(rooms.len());
            let mut stack = String::new();
            for r in par_map(rooms.len(), opts.threads, &one) {
                let (t, st) = r?;
                if stack.is_empty() {
                    stack = st;
                }
                cell.push(t);
            }
            let areas: Vec<f64> = cell.iter().map(|t| t.area_pct).collect();
            let vs_scripted = if c.name == "scripted" {
                scripted[p] = Some(areas.clone());
                None
            } else {
                scripted[p]
                    .as_ref()
                    .map(|base| MeanCi::of(areas.iter().zip(base).map(|(a, b)| a - b)))
            };
            let mut by_kind = [(0usize, 0usize); 3];
            for (t, room) in cell.iter().zip(&rooms) {
                let k = kind_index(&room.kind);
                by_kind[k].1 += 1;
                by_kind[k].0 += usize::from(t.collided);
            }
            let worst_local = worst_trial(&cell);
            let row = RoomsRow {
                policy: c.name.clone(),
                pose: pose_name(noisy).to_string(),
                trials: cell.len(),
                area: MeanCi::of(areas.iter().copied()),
                min_area_pct: areas.iter().copied().fold(f64::INFINITY, f64::min),
                collided: RateCi::of(cell.iter().filter(|t| t.collided).count(), cell.len()),
                reached_90: cell.iter().filter(|t| t.time_to_90_s.is_some()).count(),
                ratio_90: MeanCi::of(cell.iter().filter_map(|t| {
                    let b = t.bound_90_s.filter(|b| *b > 0.0)?;
                    t.time_to_90_s.map(|s| s / b)
                })),
                vs_scripted,
                collided_by_kind: by_kind,
                failed: cell.iter().filter(|t| t.failed).count(),
                worst: trials.len() + worst_local,
                stack,
            };
            progress(&row);
            rows.push(row);
            trials.extend(cell);
        }
    }
    let mut rooms_by_kind = [0usize; 3];
    for r in &rooms {
        rooms_by_kind[kind_index(&r.kind)] += 1;
    }
    Ok(RoomsReport {
        case: "rooms",
        first_map_seed: opts.first_map_seed,
        seed: opts.seed,
        view_radius_m: opts.view_radius_m,
        rooms_by_kind,
        rows,
        trials,
        rooms,
    })
}

/// Index of the worst of `cell`: a collided trial with the lowest area, else the lowest area
/// (the first such one).
fn worst_trial(cell: &[Trial]) -> usize {
    // Collided first (0 before 1), then the lowest area; ties keep the first.
    let key = |t: &Trial| (u8::from(!t.collided), t.area_pct);
    let mut worst = 0;
    for (i, t) in cell.iter().enumerate() {
        let (a, b) = (key(t), key(&cell[worst]));
        if a.0 < b.0 || (a.0 == b.0 && a.1 < b.1) {
            worst = i;
        }
    }
    worst
}

impl RoomsReport {
    /// The markdown report: what was flown and the table.
    pub fn markdown(&self) -> String {
        let [e, o, g] = self.rooms_by_kind;
        let mut s = format!(
            "## Held-out generated single rooms (Case 1 protocol)\n\n{} rooms of `scoutflow map generate --kind room` from map seed {} (held-out block; {e} empty, {o} with one obstacle, {g} general), each flown clean and noisy from the start of trial seed {} + room index (evaluation block), iris, {} m view radius, 180 s or a collision or every cell seen. True area at the end (a failed trial counts 0 %); `vs scripted` is the paired difference of true area with the scripted planner on the same rooms and seeds. Means with 95 % t intervals, rates with 95 % Wilson intervals.\n\n",
            self.rooms.len(),
            self.first_map_seed,
            self.seed,
            self.view_radius_m
        );
        s.push_str("| policy | pose | trials | true area (%), mean ± 95 % | min area (%) | vs scripted (points) | collided (95 % interval) | collided: empty / one-obstacle / general | reached 90 % | time to 90 % / bound | failed | worst trial |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let by_kind: Vec<String> = r
                .collided_by_kind
                .iter()
                .map(|(k, n)| format!("{k}/{n}"))
                .collect();
            let worst = &self.trials[r.worst];
            s.push_str(&format!(
                "| {} | {} | {} | {} | {:.1} | {} | {} | {} | {}/{} | {} | {} | {} seed {} ({}{:.1} %) |\n",
                r.policy,
                r.pose,
                r.trials,
                r.area.show(1),
                r.min_area_pct,
                r.vs_scripted.map_or("-".to_string(), |d| d.show(1)),
                r.collided.show(),
                by_kind.join(" / "),
                r.reached_90,
                r.trials,
                if r.ratio_90.n == 0 {
                    "-".to_string()
                } else {
                    fmt_opt(Some(r.ratio_90.mean), 2)
                },
                r.failed,
                worst.environment,
                worst.seed,
                if worst.collided { "collided, " } else { "" },
                worst.area_pct
            ));
        }
        s
    }

    /// Draws the worst trial of each row into `dir` (`worst-POLICY-POSE.png`).
    pub fn write_pictures(&self, dir: &Path) -> Result<Vec<PathBuf>, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut written = Vec::new();
        for r in &self.rows {
            let t = &self.trials[r.worst];
            let Some(room) = self.rooms.iter().find(|g| g.map.name == t.environment) else {
                continue;
            };
            let png = crate::pictures::trajectory_picture(&room.map, t)?;
            let path = dir.join(format!("worst-{}-{}.png", r.policy, r.pose));
            std::fs::write(&path, png).map_err(|e| format!("{}: {e}", path.display()))?;
            written.push(path);
        }
        Ok(written)
    }
}
