//! `scoutflow eval`: the paper's evaluation cases on a stricter protocol.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use scoutflow_eval::{
    Case1Options, Case2Options, Case3Options, Case3Row, Contender, GeneraliseOptions,
    GlobalOptions, PaperReference, RoomsOptions, StateOptions, SwarmOptions, eval_case1,
    eval_case2, eval_case3, eval_generalise, eval_global, eval_rooms, eval_swarm,
};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::RoomKind;
use scoutflow_vehicle::{Limits, ModelKind};

use crate::collect::SourceArg;

/// Run an evaluation case (SPEC.md "Evaluation cases") and print its table beside the paper's.
///
/// case1: every search planner in the 10 m x 10 m room, empty and with one central obstacle,
/// clean and noisy pose, `--trials` seeded trials each (start poses drawn from the seeds); a trial
/// ends at 180 s, at a collision, or when every cell is explored. case2: transit across the
/// Figure 7 world from sub-map-1 to sub-map-2, half the trials clean, half noisy. True coverage,
/// iris model. The scripted planner runs in every table as the classical baseline. case3: the
/// three Case 3 worlds, clean and noisy, searched to 50 % of every room, in process, and one
/// world (`--launched-world`) also through the launched graph (`dataflow.yaml`: every node a
/// process, iceoryx2 and Zenoh), each beside its kinematic lower bound. global: the mission's
/// exact and greedy planners and every global policy in `--policies` against the exact plan
/// (dynamic programming over location and searched set, moves charged the shortest transit
/// through any rooms), in every state of the six four-room graphs and the maps (office-8,
/// floor-12, the Case 3 worlds): optimality gap in transit seconds and optimal actions, by the
/// distance-aware cost or `--paper-cost` (docs/eval/global.md). swarm: 1, 2, 4 and 8 vehicles
/// (`--vehicles`) on the Case 3 worlds and the larger maps (`--worlds`), `--trials` noisy runs
/// each, and each run again with vehicle 1 killed at 40 % of its time (docs/eval/swarm.md).
/// cover: the privileged coverage teacher (or a learner, `--policy`) on the case 1 trials.
///
/// One policy at a time (a selection check on tuning seeds; figures as JSON with `--figures`):
///   scoutflow eval case1 --policy policies/search-iris-cover-obstacle.onnx --rooms one-obstacle
///     --seed 1000 --trials 20 --figures eval-case1.json
///   scoutflow eval case2 --policy policies/transit-dart.onnx --seed 2000 --trials 20
///   scoutflow eval cover --rooms one-obstacle --view-radius 1 --seed 1000 --trials 20
///
/// Examples:
///   scoutflow eval case1 --trials 20 --out docs/eval
///   scoutflow eval swarm --worlds case3-four-rooms --vehicles 1,4 --trials 5
///   scoutflow eval swarm --json > swarm.json
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Which case: case1, rooms, case2, cover, case3, global, swarm, generalise or all.
    pub case: Case,
    /// Trials per cell (case1, default 50), in all (case2, default 100: half clean, half
    /// noisy), rooms (rooms, default 200, each flown clean and noisy), or runs per row (swarm,
    /// default 20).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Seed of the first trial (trial i uses seed + i). Default: each case's own seeds in the
    /// evaluation block (SPEC.md: 1,000,000 to 1,999,999, held out from every tuning step).
    #[arg(long)]
    pub seed: Option<u64>,
    /// View radius of the camera, metres (case1).
    #[arg(long, default_value_t = 1.0)]
    pub view_radius: f64,
    /// Vehicle model the trials fly.
    #[arg(long, default_value = "iris")]
    pub model: ModelKind,
    /// Folder with the case maps.
    #[arg(long, default_value = "maps")]
    pub maps: PathBuf,
    /// The paper's figures, to print beside ours.
    #[arg(long, default_value = "data/paper/walker2019.json")]
    pub paper: PathBuf,
    /// Folder of policies: every search policy (case1) or transit policy (case2) in it joins.
    #[arg(long, default_value = "policies")]
    pub policies: PathBuf,
    /// Only the classical planners (the scripted planner and, in case 1, the lane search; no
    /// learned policies).
    #[arg(long)]
    pub scripted_only: bool,
    /// Write the report (markdown), the JSON and the pictures into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object `{"case": ..., "rows": [...]}` instead of the table.
    #[arg(long)]
    pub json: bool,
    /// case3: the world also flown through the launched graph ("none": no launched rows).
    #[arg(long, default_value = "case3-four-rooms")]
    pub launched_world: String,
    /// case3: the graph file of the launched rows.
    #[arg(long, default_value = "dataflow.yaml")]
    pub graph: PathBuf,
    /// case3: noisy trials per world and stack (the seeds after the clean mission's).
    #[arg(long, default_value_t = 40)]
    pub noisy_trials: u64,
    /// swarm: the swarm sizes, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8")]
    pub vehicles: Vec<usize>,
    /// swarm: the worlds (map names in --maps), comma-separated; default: the Case 3 worlds,
    /// office-8 and floor-12.
    #[arg(long, value_delimiter = ',')]
    pub worlds: Vec<String>,
    /// swarm: no killed runs.
    #[arg(long)]
    pub no_kill: bool,
    /// swarm: clean pose instead of noisy.
    #[arg(long)]
    pub clean: bool,
    /// case1, case2: also run every planner with the collision-prevention filter on (rows
    /// named `<planner>+guard`; scoutflow_local_planner::guard).
    #[arg(long)]
    pub guard: bool,
    /// With --guard: only the guarded rows.
    #[arg(long, requires = "guard")]
    pub guard_only: bool,
    /// global: judge actions optimal by the paper's cost (+1 / -1 / -0.1 a move of any
    /// length) instead of the distance-aware one; the gaps stay transit seconds.
    #[arg(long)]
    pub paper_cost: bool,
    /// case3: the learned stack's search policies (files in --policies; each searches the
    /// room kinds its sidecar names), comma-separated. Chosen on the tuning block.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "search-iris-dart.onnx,search-iris-cover-obstacle.onnx"
    )]
    pub learned_search: Vec<String>,
    /// case3: the learned stack's transit policy (a file in --policies).
    #[arg(long, default_value = "transit-dart.onnx")]
    pub learned_transit: String,
    /// case3: mark the belief the old, optimistic way (from the raw estimate, full view
    /// radius), to measure what the conservative belief costs.
    #[arg(long)]
    pub optimistic_belief: bool,
    /// case3: after the table, where the time of every in-process mission that misses the goal
    /// went (every mission with --per-trial): stretches of idle, search and transit per room,
    /// each beside its share of the bound, with the distance flown and the cells it saw.
    #[arg(long)]
    pub breakdown: bool,
    /// case3: write every in-process mission's trace into DIR (STACK-WORLD-POSE-SEED.jsonl,
    /// for `scoutflow render --trace`).
    #[arg(long, value_name = "DIR")]
    pub traces: Option<PathBuf>,
    /// generalise: generated buildings in the held-out set (single rooms: --trials, default 50).
    #[arg(long)]
    pub buildings: Option<usize>,
    /// rooms: map seed of the first generated room (default: the held-out block's first,
    /// 1000000; a seed below it picks rooms of the training block, for checks while tuning).
    #[arg(long, value_name = "SEED")]
    pub map_seed: Option<u64>,
    /// case1, case2: write each policy's figures (with the command, seeds, CPU and engine)
    /// into the `evaluation` of its sidecar in --policies.
    #[arg(long)]
    pub write_sidecars: bool,
    /// Fly even when a room of a case's map cannot be reached from one of its starts
    /// (`scoutflow check-map`); the reasons are printed as warnings.
    #[arg(long)]
    pub allow_unreachable: bool,
    /// case1, case2: fly only this policy file (a search policy in case1, a transit policy in
    /// case2), without the baseline rows; cover: this learner flies instead of the teacher.
    #[arg(long, value_name = "FILE")]
    pub policy: Option<PathBuf>,
    /// case1, cover: the room kinds flown, comma-separated. Default: in case1 each planner's own
    /// (a policy's from its sidecar), in cover both.
    #[arg(long, value_enum, value_delimiter = ',', value_name = "KIND,KIND")]
    pub rooms: Vec<RoomArg>,
    /// case1, case2: also write the figures as JSON into FILE (protocol, command, seed, totals
    /// and the table's rows; the totals pool every row, so give --policy for one policy's).
    #[arg(long, value_name = "FILE")]
    pub figures: Option<PathBuf>,
    /// case1, case2: print every trial (seed, time, area, start) after the table; cover: every
    /// trial's true and believed area as it ends.
    #[arg(long)]
    pub per_trial: bool,
    /// cover: what the teacher reads.
    #[arg(long, value_enum, default_value_t = SourceArg::Truth)]
    pub source: SourceArg,
    /// cover: the teacher's least distance from a lane to a side wall, metres [default: 0.6].
    #[arg(long, value_name = "M")]
    pub wall: Option<f64>,
    /// cover: how near a lane's end comes to the wall ahead, metres [default: 0.6].
    #[arg(long, value_name = "M")]
    pub end_wall: Option<f64>,
    /// cover: the teacher's hazard avoidance safe distance, metres [default: 0.5].
    #[arg(long, value_name = "M")]
    pub d_safe: Option<f64>,
    /// cover: the braking the teacher assumes, m/s^2 [default: 0.5].
    #[arg(long, value_name = "MPS2")]
    pub brake: Option<f64>,
    /// cover: the least obstacle clearance of a point the teacher flies to, metres [default:
    /// no check].
    #[arg(long, value_name = "M")]
    pub aim_clear: Option<f64>,
    /// cover: how far the teacher takes the velocity to lag its setpoint, seconds [default:
    /// 0.4].
    #[arg(long, value_name = "S")]
    pub lag: Option<f64>,
    /// cover: how far from every obstacle the teacher's straight line keeps before it detours,
    /// metres [default: 0.4].
    #[arg(long, value_name = "M")]
    pub pass_clear: Option<f64>,
    /// cover: write every trial's true path as JSON into DIR (ROOM-POSE-SEED.json) and its
    /// picture (ROOM-POSE-SEED.png).
    #[arg(long, value_name = "DIR")]
    pub paths: Option<PathBuf>,
    /// cover, with --policy: in that seed's trials the teacher labels every step the learner
    /// flies, and twice a second a line on stderr gives the pose, the measured velocity, the
    /// learner's and the teacher's next setpoints (body x, y, yaw rate) and the eight sector
    /// distances: a label the learner cannot see the reason for, or one it fails to fit.
    #[arg(long, value_name = "SEED", requires = "policy")]
    pub diag: Option<u64>,
}

/// A case 1 room kind (`--rooms`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoomArg {
    /// maps/case1-empty.yaml.
    Empty,
    /// maps/case1-one-obstacle.yaml.
    OneObstacle,
}

impl RoomArg {
    /// The kind's name in map files (and case1-NAME.yaml).
    pub fn name(self) -> &'static str {
        self.kind().as_str()
    }
    fn kind(self) -> RoomKind {
        match self {
            RoomArg::Empty => RoomKind::Empty,
            RoomArg::OneObstacle => RoomKind::OneObstacle,
        }
    }
}

/// The map files a case flies (the reachability check before flight).
fn case_maps(args: &EvalArgs) -> Vec<PathBuf> {
    let names: Vec<String> = match args.case {
        Case::Case1 | Case::Cover => vec!["case1-empty".into(), "case1-one-obstacle".into()],
        Case::Case2 => vec!["case2-transit".into()],
        Case::Case3 => scoutflow_eval::CASE3_WORLDS
            .iter()
            .map(|w| w.to_string())
            .collect(),
        Case::Global => scoutflow_eval::GLOBAL_MAPS
            .iter()
            .map(|w| w.to_string())
            .collect(),
        Case::Swarm if !args.worlds.is_empty() => args.worlds.clone(),
        Case::Swarm => scoutflow_eval::SWARM_WORLDS
            .iter()
            .map(|w| w.to_string())
            .collect(),
        // Generated in memory (crates/eval/tests/generalise.rs checks that each is reachable).
        Case::Generalise | Case::Rooms | Case::All => Vec::new(),
    };
    names
        .iter()
        .map(|n| args.maps.join(format!("{n}.yaml")))
        .collect()
}

/// The learned stack of case 3: search policy files and the transit policy file.
#[derive(Debug, Clone)]
struct LearnedStack {
    search: Vec<PathBuf>,
    transit: PathBuf,
}

fn learned_stack(args: &EvalArgs) -> anyhow::Result<LearnedStack> {
    let search: Vec<PathBuf> = args
        .learned_search
        .iter()
        .map(|f| args.policies.join(f))
        .collect();
    let transit = args.policies.join(&args.learned_transit);
    for f in search.iter().chain(std::iter::once(&transit)) {
        anyhow::ensure!(
            f.exists(),
            "case3: learned-stack policy {} does not exist (see --learned-search, --learned-transit)",
            f.display()
        );
    }
    Ok(LearnedStack { search, transit })
}

/// A case 3 contender flying the learned stack, guarded or not.
fn learned_contender(stack: LearnedStack, name: &str, guard: bool) -> Contender {
    Contender {
        name: name.to_string(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle, RoomKind::General],
        make: Box::new(move || {
            let (mut lp, _) =
                crate::policies::planner(&stack.search, Some(&stack.transit), Limits::default())
                    .map_err(|e| format!("{e:#}"))?;
            if guard {
                lp.set_guard(Some(scoutflow_local_planner::guard::GuardConfig::default()));
            }
            Ok(lp)
        }),
    }
}

/// The evaluation cases.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Case {
    /// Search policies in one room.
    Case1,
    /// The case 1 protocol on generated single rooms of the held-out block (200 by default,
    /// every room kind), clean and noisy, each row beside the scripted planner's, the worst
    /// trial of each row drawn.
    Rooms,
    /// The privileged coverage teacher (the DAgger teacher of the cover search policies) on the
    /// case 1 trials, or a learner (`--policy`) on the same table; not a case 1 contender (it
    /// reads the belief and the pose estimate, not the observation).
    Cover,
    /// Transit between rooms.
    Case2,
    /// The whole framework on three multi-room worlds, in process and launched.
    Case3,
    /// The global policies against the exact solver.
    Global,
    /// Several vehicles sharing one map (SPEC.md "Swarm").
    Swarm,
    /// Every stack on held-out generated rooms and buildings (`scoutflow map generate`'s
    /// held-out seeds), 1, 2 and 4 vehicles, clean and noisy.
    Generalise,
    /// Every report of docs/eval, from nothing (`--out` required): case1 with the guard rows at
    /// the 1 m and the 0.5 m camera, the generalisation rooms, case2, case3, global, swarm;
    /// writes every policy's figures into its sidecar.
    All,
}

/// `eval all`: every report of `--out`, one case after the other, with the figures of
/// record's settings (each case's defaults, the guard rows, the sidecars written).
fn run_all(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let out = args.out.clone().context(
        "eval all writes the reports: give --out DIR (docs/eval for the reports of record)",
    )?;
    let base = EvalArgs {
        json: false,
        ..args.clone()
    };
    let mut steps: Vec<(String, EvalArgs)> = Vec::new();
    steps.push((
        "case1 (1 m camera, +guard rows)".to_string(),
        EvalArgs {
            case: Case::Case1,
            guard: true,
            write_sidecars: true,
            ..base.clone()
        },
    ));
    steps.push((
        "case1 (0.5 m camera, +guard rows)".to_string(),
        EvalArgs {
            case: Case::Case1,
            guard: true,
            view_radius: 0.5,
            write_sidecars: true,
            out: Some(out.join("view-radius-0.5")),
            ..base.clone()
        },
    ));
    let gen_dir = args.maps.join("generalise");
    let mut sets: Vec<PathBuf> = std::fs::read_dir(&gen_dir)
        .with_context(|| format!("reading {}", gen_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    sets.sort();
    for set in sets {
        let name = set
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        steps.push((
            format!("case1 in the unseen rooms {name} (+guard rows)"),
            EvalArgs {
                case: Case::Case1,
                guard: true,
                maps: set.clone(),
                paper: args.paper.clone(),
                out: Some(out.join("generalise").join(&name)),
                ..base.clone()
            },
        ));
    }
    steps.push((
        "case2 (+guard rows)".to_string(),
        EvalArgs {
            case: Case::Case2,
            guard: true,
            write_sidecars: true,
            ..base.clone()
        },
    ));
    for (label, case) in [
        ("case3", Case::Case3),
        ("global", Case::Global),
        ("swarm", Case::Swarm),
        (
            "generalise (generated held-out rooms and buildings)",
            Case::Generalise,
        ),
    ] {
        steps.push((
            label.to_string(),
            EvalArgs {
                case,
                ..base.clone()
            },
        ));
    }
    let total = steps.len();
    let started = std::time::Instant::now();
    for (i, (label, step)) in steps.iter().enumerate() {
        eprintln!(
            "== eval all, step {}/{total}: {label} ({:.0} s so far)",
            i + 1,
            started.elapsed().as_secs_f64()
        );
        let code = run(step)?;
        if code != ExitCode::SUCCESS {
            return Ok(code);
        }
    }
    eprintln!(
        "== eval all: {total} reports under {} in {:.0} s",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

fn scripted() -> Contender {
    Contender {
        name: "scripted".to_string(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle],
        make: Box::new(|| Ok(LocalPlanner::scripted(Limits::default()))),
    }
}

/// The policies of `--policies` the case takes (search policies for case1, transit for case2),
/// none with `--scripted-only`, only `--policy` when given. Refused files in `--policies` are
/// reported once, here; a refused `--policy` is an error.
fn case_policies(args: &EvalArgs) -> anyhow::Result<Vec<scoutflow_policy::Policy>> {
    let kind = match args.case {
        Case::Case1 | Case::Rooms => scoutflow_policy::PolicyKind::Search,
        Case::Case2 => scoutflow_policy::PolicyKind::Transit,
        Case::Case3 | Case::Global | Case::Swarm | Case::Generalise | Case::All | Case::Cover => {
            return Ok(Vec::new());
        }
    };
    if let Some(file) = &args.policy {
        let p = scoutflow_policy::Policy::load(file)
            .map_err(|e| anyhow::anyhow!("--policy {}: {e}", file.display()))?;
        anyhow::ensure!(
            p.kind() == kind,
            "--policy {}: a {:?} policy; {} flies a {kind:?} policy",
            file.display(),
            p.kind(),
            if kind == scoutflow_policy::PolicyKind::Search {
                "case1 and rooms"
            } else {
                "case2"
            }
        );
        return Ok(vec![p]);
    }
    if args.scripted_only {
        return Ok(Vec::new());
    }
    Ok(crate::policies::discover(&args.policies, kind))
}

/// The scripted planner (and, for case 1, the lane search for the view radius) and a contender
/// for each of `policies` (fresh factories each call); only the policies with `--policy`. With
/// `--rooms`, every contender flies those room kinds.
fn contenders_for(args: &EvalArgs, policies: &[scoutflow_policy::Policy]) -> Vec<Contender> {
    let mut contenders = Vec::new();
    if args.policy.is_none() {
        contenders.push(scripted());
        if matches!(args.case, Case::Case1 | Case::Rooms) {
            contenders.push(scoutflow_eval::lanes_contender(
                Limits::default(),
                args.view_radius,
            ));
        }
    }
    for p in policies {
        contenders.push(crate::policies::contender(p.clone(), Limits::default()));
    }
    if !args.rooms.is_empty() {
        let kinds: Vec<RoomKind> = args.rooms.iter().map(|r| r.kind()).collect();
        for c in &mut contenders {
            c.room_kinds = kinds.clone();
        }
    }
    contenders
}

/// Refuses the flags the case does not take, naming them.
fn check_case_flags(args: &EvalArgs) -> anyhow::Result<()> {
    let case = args.case;
    let is = |cases: &[Case]| cases.contains(&case);
    let mut given: Vec<(&str, bool, &[Case])> = vec![
        (
            "--policy",
            args.policy.is_some(),
            &[Case::Case1, Case::Rooms, Case::Case2, Case::Cover],
        ),
        ("--map-seed", args.map_seed.is_some(), &[Case::Rooms]),
        ("--breakdown", args.breakdown, &[Case::Case3]),
        ("--traces", args.traces.is_some(), &[Case::Case3]),
        (
            "--rooms",
            !args.rooms.is_empty(),
            &[Case::Case1, Case::Cover],
        ),
        (
            "--figures",
            args.figures.is_some(),
            &[Case::Case1, Case::Rooms, Case::Case2],
        ),
        (
            "--per-trial",
            args.per_trial,
            &[
                Case::Case1,
                Case::Rooms,
                Case::Case2,
                Case::Cover,
                Case::Case3,
            ],
        ),
        ("--wall", args.wall.is_some(), &[Case::Cover]),
        ("--end-wall", args.end_wall.is_some(), &[Case::Cover]),
        ("--d-safe", args.d_safe.is_some(), &[Case::Cover]),
        ("--brake", args.brake.is_some(), &[Case::Cover]),
        ("--aim-clear", args.aim_clear.is_some(), &[Case::Cover]),
        ("--lag", args.lag.is_some(), &[Case::Cover]),
        ("--pass-clear", args.pass_clear.is_some(), &[Case::Cover]),
        ("--paths", args.paths.is_some(), &[Case::Cover]),
        ("--diag", args.diag.is_some(), &[Case::Cover]),
        ("--source", args.source != SourceArg::Truth, &[Case::Cover]),
    ];
    if case == Case::Cover {
        given.push(("--guard", args.guard, &[]));
        given.push(("--write-sidecars", args.write_sidecars, &[]));
    }
    for (flag, set, cases) in given {
        if set && !is(cases) {
            let names: Vec<String> = cases
                .iter()
                .filter_map(|c| {
                    clap::ValueEnum::to_possible_value(c).map(|v| v.get_name().to_string())
                })
                .collect();
            anyhow::bail!(
                "{flag} is not an option of eval {} ({})",
                clap::ValueEnum::to_possible_value(&case)
                    .map(|v| v.get_name().to_string())
                    .unwrap_or_default(),
                if names.is_empty() {
                    "no case takes it there".to_string()
                } else {
                    format!("it is for {}", names.join(", "))
                }
            );
        }
    }
    anyhow::ensure!(
        !(args.policy.is_some() && args.scripted_only),
        "--policy and --scripted-only: give one (--policy flies only that policy)"
    );
    Ok(())
}

/// The command line, for the figures' `command`.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("scoutflow {}", args.join(" "))
}

/// Every trial of case 1 or 2 that reached sub-map-2 (case 2): its policy, its time over the
/// path at 0.5 m/s (the shortest transit route from its start), and its seed.
fn case2_ratios(
    report: &scoutflow_eval::Case2Report,
    maps: &std::path::Path,
) -> anyhow::Result<Vec<(String, f64, u64)>> {
    let file = maps.join("case2-transit.yaml");
    let map =
        scoutflow_map::load_map(&file).with_context(|| format!("loading {}", file.display()))?;
    let world = scoutflow_world::World::new(map.clone(), scoutflow_world::WorldConfig::default());
    let to = map
        .room_index("sub-map-2")
        .context("case2-transit.yaml has no room sub-map-2")?;
    Ok(report
        .trials
        .iter()
        .filter(|t| t.completed)
        .map(|t| {
            let path_m = world
                .transit_route([t.start[0], t.start[1]], to)
                .map_or(f64::NAN, |r| r.length_m);
            (t.policy.clone(), t.time_s / (path_m / 0.5), t.seed)
        })
        .collect())
}

/// The policies of the rows, in the rows' order, once each.
fn row_policies<'a>(names: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for n in names {
        if !out.contains(&n) {
            out.push(n);
        }
    }
    out
}

/// Every trial, one line each (`--per-trial`).
fn per_trial_lines(trials: &[scoutflow_eval::Trial]) -> String {
    let mut s = String::new();
    for t in trials {
        s.push_str(&format!(
            "{} {} {} seed {}: {:.1} s, {:.1} %, start [{:.2}, {:.2}, {:.2}]{}\n",
            t.policy,
            t.environment,
            t.pose,
            t.seed,
            t.time_s,
            t.area_pct,
            t.start[0],
            t.start[1],
            t.start[2],
            if t.collided { ", collided" } else { "" }
        ));
    }
    s
}

fn write_figures(file: &std::path::Path, doc: &serde_json::Value) -> anyhow::Result<()> {
    std::fs::write(file, serde_json::to_string_pretty(doc)? + "\n")
        .with_context(|| format!("--figures: writing {}", file.display()))
}

/// Runs the subcommand.
pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    if args.case == Case::All {
        return run_all(args);
    }
    anyhow::ensure!(args.trials != Some(0), "--trials must be at least 1");
    check_case_flags(args)?;
    for file in case_maps(args) {
        // A missing map is the case's own error to report.
        if let Ok(map) = scoutflow_map::load_map(&file) {
            crate::check_map::preflight_or_warn(
                &map,
                &file,
                &scoutflow_world::WorldConfig::default(),
                None,
                args.allow_unreachable,
            )?;
        }
    }
    if let Some(seed) = args.seed
        && !scoutflow_runner::seeds::is_evaluation_seed(seed)
        && !args.json
    {
        eprintln!(
            "note: --seed {seed} is outside the evaluation block (1,000,000 to 1,999,999): these \
             trials may share seeds with training and selection"
        );
    }
    anyhow::ensure!(
        args.view_radius.is_finite() && args.view_radius > 0.0,
        "--view-radius must be positive"
    );
    anyhow::ensure!(
        !args.guard || matches!(args.case, Case::Case1 | Case::Rooms | Case::Case2),
        "--guard is for case1, rooms and case2 (the local planners in one room or one transit)"
    );
    let paper = match PaperReference::load(&args.paper) {
        Ok(p) => Some(p),
        Err(e) => {
            eprintln!("warning: no paper figures beside ours: {e}");
            None
        }
    };
    let policies = case_policies(args)?;
    let mut contenders = contenders_for(args, &policies);
    if args.guard {
        // Each contender's factory makes fresh planners; the guarded twins get their own.
        let cfg = scoutflow_local_planner::guard::GuardConfig::default();
        let twins: Vec<Contender> = contenders_for(args, &policies)
            .into_iter()
            .map(|c| c.guarded(cfg))
            .collect();
        if args.guard_only {
            contenders = twins;
        } else {
            contenders.extend(twins);
        }
    }
    let quiet = args.json;
    // Printed after the table (not with --json): per-policy totals and --per-trial's lines.
    let mut extra = String::new();
    let (markdown, json, pictures) = match args.case {
        Case::Cover => {
            let (md, json) = crate::eval_cover::run(args, quiet)?;
            (md, json, None)
        }
        Case::Case1 => {
            let opts = Case1Options {
                trials: args.trials.unwrap_or(Case1Options::default().trials),
                seed: args.seed.unwrap_or(Case1Options::default().seed),
                view_radius_m: args.view_radius,
                model: args.model,
                maps_dir: args.maps.clone(),
                ..Case1Options::default()
            };
            let report = eval_case1(&contenders, &opts, &mut |r| {
                if !quiet {
                    eprintln!(
                        "  {:<24} {:<12} {:<5} {:>3} trials: area {:5.1} %, {} collisions",
                        r.policy, r.environment, r.pose, r.trials, r.mean_area_pct, r.collisions
                    );
                }
            })?;
            let mut total = 0;
            for name in row_policies(report.rows.iter().map(|r| r.policy.as_str())) {
                let n: usize = report
                    .rows
                    .iter()
                    .filter(|r| r.policy == name)
                    .map(|r| r.collisions)
                    .sum();
                total += n;
                extra.push_str(&format!("{name}: collisions in all cells: {n}\n"));
            }
            if args.per_trial {
                extra.push_str(&per_trial_lines(&report.trials));
            }
            if let Some(file) = &args.figures {
                let doc = serde_json::json!({
                    "case": "case1",
                    "protocol": "SPEC.md case 1: maps/case1-*.yaml, iris, 180 s, clean and noisy pose",
                    "command": command_line(),
                    "seed": opts.seed,
                    "view_radius_m": opts.view_radius_m,
                    "trials_per_cell": opts.trials,
                    "collisions": total,
                    "rows": report.rows,
                });
                write_figures(file, &doc)?;
            }
            if args.write_sidecars {
                let n = crate::sidecars::write_case1(&report, &policies)?;
                if !quiet {
                    eprintln!("wrote {n} evaluation entries into the sidecars");
                }
            }
            let pics = args
                .out
                .as_ref()
                .map(|d| report.write_pictures(&d.join("case1"), &args.maps));
            (
                report.markdown(paper.as_ref()),
                serde_json::to_string(&report)?,
                pics,
            )
        }
        Case::Rooms => {
            let defaults = RoomsOptions::default();
            let opts = RoomsOptions {
                rooms: args.trials.unwrap_or(defaults.rooms),
                first_map_seed: args.map_seed.unwrap_or(defaults.first_map_seed),
                seed: args.seed.unwrap_or(defaults.seed),
                view_radius_m: args.view_radius,
                model: args.model,
                ..defaults
            };
            if !scoutflow_mapgen::HELD_OUT_SEEDS.contains(&opts.first_map_seed) && !quiet {
                eprintln!(
                    "note: --map-seed {} is outside the held-out block of generated maps \
                     (1,000,000 to 1,999,999): rooms a tuning step may have seen",
                    opts.first_map_seed
                );
            }
            let started = std::time::Instant::now();
            let report = eval_rooms(&contenders, &opts, &mut |r| {
                if !quiet {
                    eprintln!(
                        "  {:<30} {:<5} {:>3} rooms: area {:5.1} %, {} collided ({:.0} s)",
                        r.policy,
                        r.pose,
                        r.trials,
                        r.area.mean,
                        r.collided.k,
                        started.elapsed().as_secs_f64()
                    );
                }
            })?;
            if args.per_trial {
                extra.push_str(&per_trial_lines(&report.trials));
            }
            if let Some(file) = &args.figures {
                let doc = serde_json::json!({
                    "case": "rooms",
                    "protocol": "case 1 protocol on generated single rooms (scoutflow map generate --kind room), iris, 180 s, clean and noisy pose",
                    "command": command_line(),
                    "first_map_seed": opts.first_map_seed,
                    "seed": opts.seed,
                    "view_radius_m": opts.view_radius_m,
                    "rooms": opts.rooms,
                    "rows": report.rows,
                });
                write_figures(file, &doc)?;
            }
            let pics = args
                .out
                .as_ref()
                .map(|d| report.write_pictures(&d.join("rooms")));
            (report.markdown(), serde_json::to_string(&report)?, pics)
        }
        Case::Case2 => {
            let opts = Case2Options {
                trials: args.trials.unwrap_or(Case2Options::default().trials),
                seed: args.seed.unwrap_or(Case2Options::default().seed),
                model: args.model,
                maps_dir: args.maps.clone(),
                ..Case2Options::default()
            };
            let report = eval_case2(&contenders, &opts, &mut |r| {
                if !quiet {
                    eprintln!(
                        "  {:<24} {:<5} {:>3} trials: {} reached",
                        r.policy, r.pose, r.trials, r.reached
                    );
                }
            })?;
            let ratios = case2_ratios(&report, &args.maps)?;
            for name in row_policies(report.rows.iter().map(|r| r.policy.as_str())) {
                let rows = report.rows.iter().filter(|r| r.policy == name);
                let (reached, trials, collisions) = rows.fold((0, 0, 0), |(a, b, c), r| {
                    (a + r.reached, b + r.trials, c + r.collisions)
                });
                extra.push_str(&format!(
                    "{name}: reached {reached} of {trials}, collisions {collisions}"
                ));
                let mine: Vec<(f64, u64)> = ratios
                    .iter()
                    .filter(|(p, _, _)| p == name)
                    .map(|&(_, r, seed)| (r, seed))
                    .collect();
                if !mine.is_empty() {
                    let mean = mine.iter().map(|(r, _)| r).sum::<f64>() / mine.len() as f64;
                    // The first of equal worst ratios, in the trials' order.
                    let (worst, seed) = mine.iter().copied().fold((f64::NAN, 0), |w, x| {
                        if x.0 > w.0 || w.0.is_nan() { x } else { w }
                    });
                    extra.push_str(&format!(
                        "; time / (path / 0.5 m/s): mean {mean:.2}, worst {worst:.2} (seed {seed})"
                    ));
                }
                extra.push('\n');
            }
            if args.per_trial {
                extra.push_str(&per_trial_lines(&report.trials));
            }
            if let Some(file) = &args.figures {
                let reached: usize = report.rows.iter().map(|r| r.reached).sum();
                let trials: usize = report.rows.iter().map(|r| r.trials).sum();
                let collisions: usize = report.rows.iter().map(|r| r.collisions).sum();
                let mean = ratios.iter().map(|r| r.1).sum::<f64>() / ratios.len().max(1) as f64;
                let worst = ratios.iter().map(|r| r.1).fold(f64::NAN, f64::max);
                let round = |x: f64| (!ratios.is_empty()).then_some((x * 1000.0).round() / 1000.0);
                let doc = serde_json::json!({
                    "case": "case2",
                    "protocol": "SPEC.md case 2: maps/case2-transit.yaml, sub-map-1 to sub-map-2, iris, half clean, half noisy",
                    "command": command_line(),
                    "seed": opts.seed,
                    "trials": trials,
                    "reached": reached,
                    "collisions": collisions,
                    "mean_ratio": round(mean),
                    "worst_ratio": round(worst),
                    "rows": report.rows,
                });
                write_figures(file, &doc)?;
            }
            if args.write_sidecars {
                let n = crate::sidecars::write_case2(&report, &policies, opts.seed)?;
                if !quiet {
                    eprintln!("wrote {n} evaluation entries into the sidecars");
                }
            }
            let pics = args
                .out
                .as_ref()
                .map(|d| report.write_pictures(&d.join("case2"), &args.maps));
            (
                report.markdown(paper.as_ref()),
                serde_json::to_string(&report)?,
                pics,
            )
        }
        Case::Case3 => {
            let defaults = Case3Options::default();
            let first = args.seed.unwrap_or(defaults.clean_seed);
            let opts = Case3Options {
                clean_seed: first,
                noisy_seeds: (1..=args.noisy_trials).map(|i| first + i).collect(),
                model: args.model,
                view_radius_m: args.view_radius,
                maps_dir: args.maps.clone(),
                ..defaults
            };
            let mut stacks = vec![contenders.remove(0)];
            if !args.scripted_only {
                let learned = learned_stack(args)?;
                stacks.push(learned_contender(learned.clone(), "learned", false));
                stacks.push(learned_contender(learned, "learned+guard", true));
            }
            let opts = Case3Options {
                optimistic_belief: args.optimistic_belief,
                keep_traces: args.breakdown || args.traces.is_some(),
                ..opts
            };
            let mut report = eval_case3(&opts, &stacks, &mut |r| {
                if !quiet {
                    eprintln!(
                        "  {:<14} {:<28} {:<5} seed {:>7} {:<11} {} (bound {:.1} s)",
                        r.planner,
                        r.world,
                        r.pose,
                        r.seed,
                        r.runner,
                        r.time_s
                            .map_or("not completed".to_string(), |t| format!("{t:.1} s")),
                        r.bound_s
                    );
                }
            })?;
            // The launched graph flies the graph's own world settings (iris, view radius 1 m).
            let graph_settings = args.model == ModelKind::Iris && args.view_radius == 1.0;
            if !graph_settings && args.launched_world != "none" && !quiet {
                eprintln!("  (no launched rows: the graph flies iris at view radius 1 m)");
            }
            if graph_settings && args.launched_world != "none" {
                let seeds = [(first, "clean"), (first + 1, "noisy")];
                for (seed, pose) in seeds {
                    let row = launched_row(args, &args.launched_world, seed, pose)?;
                    if !quiet {
                        eprintln!(
                            "  {:<28} {:<5} seed {:>5} launched    {} (bound {:.1} s)",
                            row.world,
                            row.pose,
                            row.seed,
                            row.time_s
                                .map_or("not completed".to_string(), |t| format!("{t:.1} s")),
                            row.bound_s
                        );
                    }
                    report.push(row);
                }
            }
            if let Some(dir) = &args.traces {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("--traces: creating {}", dir.display()))?;
                for t in &report.traces {
                    let r = &report.rows[t.row];
                    let file = dir.join(format!(
                        "{}-{}-{}-{}.jsonl",
                        r.planner, r.world, r.pose, r.seed
                    ));
                    std::fs::write(&file, &t.jsonl)
                        .with_context(|| format!("--traces: writing {}", file.display()))?;
                }
                if !quiet {
                    eprintln!(
                        "wrote {} traces under {}",
                        report.traces.len(),
                        dir.display()
                    );
                }
            }
            if args.breakdown {
                for t in &report.traces {
                    let r = &report.rows[t.row];
                    if args.per_trial || !r.meets_goal() {
                        let name = format!("{} {} {} seed {}", r.planner, r.world, r.pose, r.seed);
                        extra.push_str(
                            &scoutflow_eval::breakdown(&name, &t.config, &t.jsonl)
                                .map_err(anyhow::Error::msg)?,
                        );
                    }
                }
            }
            report.attach_paper(paper.as_ref());
            let pics = args
                .out
                .as_ref()
                .map(|d| report.write_pictures(&d.join("case3"), &args.maps));
            (
                report.markdown(paper.as_ref()),
                serde_json::to_string(&report)?,
                pics,
            )
        }
        Case::Swarm => {
            let defaults = SwarmOptions::default();
            anyhow::ensure!(
                args.vehicles.iter().all(|&n| (1..=64).contains(&n)),
                "--vehicles: each size must be 1 to 64"
            );
            let opts = SwarmOptions {
                worlds: if args.worlds.is_empty() {
                    defaults.worlds.clone()
                } else {
                    args.worlds.clone()
                },
                sizes: args.vehicles.clone(),
                runs: args.trials.unwrap_or(defaults.runs),
                first_seed: args.seed.unwrap_or(defaults.first_seed),
                with_kills: !args.no_kill,
                noisy: !args.clean,
                model: args.model,
                view_radius_m: args.view_radius,
                maps_dir: args.maps.clone(),
                ..defaults
            };
            let started = std::time::Instant::now();
            let mut last = 0.0f64;
            let report = eval_swarm(&opts, &mut |done, total| {
                let t = started.elapsed().as_secs_f64();
                if !quiet && (done == total || t - last >= 2.0) {
                    last = t;
                    eprintln!("  swarm missions {done}/{total} ({t:.0} s)");
                }
            })?;
            let pics = args
                .out
                .as_ref()
                .map(|d| report.write_pictures(&d.join("swarm"), &args.maps));
            (report.markdown(), serde_json::to_string(&report)?, pics)
        }
        Case::Generalise => {
            let defaults = GeneraliseOptions::default();
            anyhow::ensure!(
                args.vehicles.iter().all(|&n| (1..=8).contains(&n)),
                "--vehicles: each size must be 1 to 8 (a generated map has at most 8 starts)"
            );
            let vehicles = if args.vehicles == [1, 2, 4, 8] {
                defaults.vehicles.clone()
            } else {
                args.vehicles.clone()
            };
            let opts = GeneraliseOptions {
                rooms: args.trials.unwrap_or(defaults.rooms),
                buildings: args.buildings.unwrap_or(defaults.buildings),
                first_seed: args.seed.unwrap_or(defaults.first_seed),
                vehicles,
                model: args.model,
                view_radius_m: args.view_radius,
                ..defaults
            };
            let mut stacks = vec![scripted()];
            if !args.scripted_only {
                let learned = learned_stack(args)?;
                stacks.push(learned_contender(learned.clone(), "learned", false));
                stacks.push(learned_contender(learned, "learned+guard", true));
            }
            let started = std::time::Instant::now();
            let report = eval_generalise(&opts, &stacks, &mut |r| {
                if !quiet {
                    eprintln!(
                        "  {:<14} {:<8} {} x{}: {}/{} completed, {} collided ({:.0} s)",
                        r.stack,
                        r.set,
                        r.pose,
                        r.vehicles,
                        r.completed,
                        r.missions,
                        r.collided,
                        started.elapsed().as_secs_f64()
                    );
                }
            })?;
            let pics = args
                .out
                .as_ref()
                .map(|d| report.write_pictures(&d.join("generalise-generated")));
            (report.markdown(), serde_json::to_string(&report)?, pics)
        }
        Case::All => anyhow::bail!("eval all runs each case in turn (run_all)"),
        Case::Global => {
            use scoutflow_policy::PolicyKind;
            let policies = crate::policies::discover(&args.policies, PolicyKind::Global);
            anyhow::ensure!(
                !policies.is_empty(),
                "no global policy in {}",
                args.policies.display()
            );
            let defaults = GlobalOptions::default();
            let opts = GlobalOptions {
                maps_dir: args.maps.clone(),
                // The env's cost enum by its name (this crate does not name scoutflow-env).
                cost: if args.paper_cost {
                    "paper".parse()?
                } else {
                    defaults.cost
                },
                states: StateOptions::default(),
                ..defaults
            };
            let report = eval_global(&policies, &opts, &mut |r| {
                if !quiet {
                    let what = r.score.as_ref().map_or_else(
                        || r.note.clone().unwrap_or_default(),
                        |s| {
                            format!(
                                "{} of {} states optimal, gap mean {} s, worst {} s, {} incomplete",
                                s.optimal,
                                s.states,
                                s.mean_gap_s.map_or("-".to_string(), |g| format!("{g:.2}")),
                                s.max_gap_s.map_or("-".to_string(), |g| format!("{g:.1}")),
                                s.incomplete
                            )
                        },
                    );
                    let mode = if r.masked { "masked" } else { "" };
                    eprintln!("  {:<14} {:<6} {:<28} {what}", r.policy, mode, r.world);
                }
            })?;
            (report.markdown(), serde_json::to_string(&report)?, None)
        }
    };
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let name = match args.case {
            Case::Case1 => "case1",
            Case::Rooms => "rooms",
            Case::Cover => "cover",
            Case::Case2 => "case2",
            Case::Case3 => "case3",
            Case::Global => "global",
            Case::Swarm => "swarm",
            Case::Generalise => "generalise",
            Case::All => "all",
        };
        std::fs::write(dir.join(format!("{name}.md")), &markdown)?;
        std::fs::write(dir.join(format!("{name}.json")), &json)?;
        if let Some(p) = pictures {
            let files = p.map_err(|e| anyhow::anyhow!(e))?;
            if !quiet {
                eprintln!("wrote {} pictures under {}", files.len(), dir.display());
            }
        }
    }
    if args.json {
        println!("{json}");
    } else {
        print!("{markdown}");
        print!("{extra}");
    }
    Ok(ExitCode::SUCCESS)
}

/// One Case 3 mission through the launched graph: every node a process, in lockstep.
fn launched_row(args: &EvalArgs, world: &str, seed: u64, pose: &str) -> anyhow::Result<Case3Row> {
    use scoutflow_graph::{Overrides, PoseKind};
    use scoutflow_launch::Shutdown;
    use scoutflow_launch::supervisor::{LaunchOptions, launch};
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("finding a free port for the Zenoh router")?
        .port();
    let opts = LaunchOptions {
        graph: args.graph.clone(),
        overrides: Overrides {
            mission: Some(format!("eval-{}-{seed}", std::process::id())),
            map: Some(args.maps.join(format!("{world}.yaml"))),
            seed: Some(seed),
            pose: Some(if pose == "noisy" {
                PoseKind::Noisy
            } else {
                PoseKind::Clean
            }),
            listen: Some(format!("tcp/127.0.0.1:{port}")),
            ..Overrides::default()
        },
        run_dir: None,
        trace: None,
        health_every: None,
        relay_output: false,
        allow_unreachable: args.allow_unreachable,
        machine: None,
        connect: None,
        record: false,
        foxglove: None,
    };
    let shutdown = Shutdown::on_signals().context("installing the signal handlers")?;
    let report = launch(&opts, &shutdown)?;
    let summary = report.summary.ok_or_else(|| {
        anyhow::anyhow!(
            "the launched mission on {world} wrote no summary (exit {}); run `scoutflow launch {} --map {}/{world}.yaml` to see why",
            report.exit_code,
            args.graph.display(),
            args.maps.display()
        )
    })?;
    Ok(Case3Row::from_summary_json("launched", &summary, world)?)
}
