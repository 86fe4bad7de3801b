//! `scoutflow eval cover`: the privileged coverage teacher (`scoutflow_imitation::cover`, the
//! DAgger teacher of the cover search policies) on the case 1 trials, or a learner on the same
//! table (`--policy`). Not a contender of the case 1 table: the teacher reads the explored-cell
//! belief and the pose estimate, not the observation. (Was the `case1_cover` example.)

use std::sync::{Arc, Mutex};

use anyhow::Context;
use scoutflow_eval::{Case1Options, trial_config};
use scoutflow_imitation::cover::{CoverParams, CoverSearch, CoverSource, CoverView, watch};
use scoutflow_imitation::dataset::expert_next_setpoint;
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::load_map;
use scoutflow_policy::OnnxLocalPolicy;
use scoutflow_runner::run_mission_watched;

use crate::collect::SourceArg;
use crate::eval::{EvalArgs, RoomArg};

/// One row of the cover table: a room kind and a pose.
#[derive(Debug, Clone, serde::Serialize)]
struct CoverRow {
    room: String,
    pose: &'static str,
    trials: u64,
    mean_area_pct: f64,
    min_area_pct: f64,
    collisions: u32,
    mean_time_s: f64,
}

/// The teacher's parameters for the camera of `--view-radius` and the options given.
fn params(args: &EvalArgs) -> anyhow::Result<CoverParams> {
    let mut params = CoverParams::for_view_radius(args.view_radius);
    // One value per option, in OPTIONS' order (a missing one would not compile).
    let values: [Option<f64>; CoverParams::OPTIONS.len()] = [
        args.wall,
        args.end_wall,
        args.d_safe,
        args.brake,
        args.aim_clear,
        args.lag,
        args.pass_clear,
    ];
    for (name, v) in CoverParams::OPTIONS.iter().zip(values) {
        if let Some(v) = v {
            params
                .set_option(name, &v.to_string())
                .map_err(anyhow::Error::msg)?;
        }
    }
    Ok(params)
}

/// Flies the trials; returns the markdown table and the JSON rows.
pub fn run(args: &EvalArgs, quiet: bool) -> anyhow::Result<(String, String)> {
    let rooms: Vec<RoomArg> = if args.rooms.is_empty() {
        vec![RoomArg::Empty, RoomArg::OneObstacle]
    } else {
        args.rooms.clone()
    };
    let trials = args.trials.unwrap_or(20) as u64;
    let first = args.seed.unwrap_or(Case1Options::default().seed);
    let source = match args.source {
        SourceArg::Truth => CoverSource::Truth,
        SourceArg::Belief => CoverSource::Belief,
        SourceArg::BeliefMap => CoverSource::BeliefMap,
    };
    let learner = match &args.policy {
        Some(path) => Some(
            OnnxLocalPolicy::load(path).with_context(|| format!("--policy {}", path.display()))?,
        ),
        None => None,
    };
    let params = params(args)?;
    if let Some(dir) = &args.paths {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--paths: creating {}", dir.display()))?;
    }
    // The trials of `scoutflow eval case1` (180 s, seeds from `--seed`).
    let opts = Case1Options {
        view_radius_m: args.view_radius,
        model: args.model,
        ..Case1Options::default()
    };
    let mut rows = Vec::new();
    for room in rooms {
        let room = room.name();
        let file = args.maps.join(format!("case1-{room}.yaml"));
        let map = load_map(&file).with_context(|| format!("loading {}", file.display()))?;
        for noisy in [false, true] {
            let pose = if noisy { "noisy" } else { "clean" };
            let (mut sum, mut min, mut hits, mut time) = (0.0, f64::INFINITY, 0, 0.0);
            for seed in first..first + trials {
                let cfg = trial_config(&map, seed, noisy, &opts)?;
                let view = Arc::new(Mutex::new(CoverView::default()));
                let search: Box<dyn LocalPolicy> = match &learner {
                    Some(p) if args.diag == Some(seed) => Box::new(Diag {
                        learner: Box::new(p.clone()),
                        teacher: CoverSearch::with_params(cfg.limits, params, view.clone()),
                        view: view.clone(),
                        limits: cfg.limits,
                        t: 0,
                    }),
                    Some(p) => Box::new(p.clone()),
                    None => Box::new(CoverSearch::with_params(cfg.limits, params, view.clone())),
                };
                let lp = LocalPlanner::new(
                    cfg.limits,
                    search,
                    Box::new(ScriptedTransit::new(cfg.limits)),
                );
                let s =
                    run_mission_watched(&cfg, lp, "cover", None, &mut |w| watch(&view, source, w))?;
                let a = s.rooms[0].area_pct;
                if let Some(dir) = &args.paths {
                    let f = dir.join(format!("{room}-{pose}-{seed}.json"));
                    std::fs::write(&f, serde_json::to_string(&s.path)?)
                        .with_context(|| format!("--paths: writing {}", f.display()))?;
                    // And the picture of the trial (the cells its true path saw).
                    let trial = scoutflow_eval::Trial {
                        policy: if learner.is_some() {
                            "learner"
                        } else {
                            "teacher"
                        }
                        .into(),
                        environment: map.name.clone(),
                        pose: pose.into(),
                        seed,
                        start: cfg
                            .start_pose
                            .map_or([0.0; 3], |p| [p.x_m, p.y_m, p.yaw_rad]),
                        view_radius_m: args.view_radius,
                        time_s: s.sim_time_s,
                        area_pct: a,
                        collided: s.collisions > 0,
                        completed: s.completed,
                        time_to_90_s: s.rooms[0].time_to_90_s,
                        bound_s: 0.0,
                        bound_90_s: None,
                        failed: false,
                        timeline: Vec::new(),
                        path: s.path.clone(),
                    };
                    let png = scoutflow_eval::trajectory_picture(&map, &trial)
                        .map_err(anyhow::Error::msg)?;
                    let f = f.with_extension("png");
                    std::fs::write(&f, png)
                        .with_context(|| format!("--paths: writing {}", f.display()))?;
                }
                if args.per_trial && !quiet {
                    eprintln!(
                        "{room} {pose} seed {seed}: {a:.1} % (belief {:.1} %) in {:.1} s, {} collisions",
                        s.rooms[0].belief_area_pct, s.sim_time_s, s.collisions
                    );
                }
                sum += a;
                min = f64::min(min, a);
                hits += s.collisions;
                time += s.sim_time_s;
            }
            let n = trials as f64;
            rows.push(CoverRow {
                room: room.to_string(),
                pose,
                trials,
                mean_area_pct: sum / n,
                min_area_pct: min,
                collisions: hits,
                mean_time_s: time / n,
            });
        }
    }
    let mut md = String::from(
        "| room | pose | trials | mean area % | min area % | collisions | mean time s |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.1} | {} | {:.1} |\n",
            r.room, r.pose, r.trials, r.mean_area_pct, r.min_area_pct, r.collisions, r.mean_time_s
        ));
    }
    let json = serde_json::json!({
        "case": "cover",
        "flier": if learner.is_some() { "policy" } else { "teacher" },
        "seed": first,
        "view_radius_m": args.view_radius,
        "rows": rows,
    });
    Ok((md, serde_json::to_string(&json)?))
}

/// The learner flies; the teacher, on the same view, says what it would do (`--diag SEED`).
struct Diag {
    learner: Box<dyn LocalPolicy>,
    teacher: CoverSearch,
    view: Arc<Mutex<CoverView>>,
    limits: scoutflow_vehicle::Limits,
    t: u64,
}

impl LocalPolicy for Diag {
    fn name(&self) -> String {
        "diag".into()
    }
    fn act(
        &mut self,
        obs: &[f32],
        setpoint: &scoutflow_msg::BodyVelocity,
    ) -> scoutflow_msg::LocalAction {
        let ta = self.teacher.act(obs, setpoint);
        let tg = expert_next_setpoint(&self.teacher, true, &self.limits, setpoint, &ta);
        let a = self.learner.act(obs, setpoint);
        let lg = scoutflow_local_planner::apply_action(&self.limits, setpoint, &a);
        self.t += 1;
        let pose = match self.view.lock() {
            Ok(v) => v.pose,
            Err(p) => p.into_inner().pose,
        };
        if let (0, Some(p), true) = (self.t % 5, pose, obs.len() >= 46) {
            eprintln!(
                "t {:5.1} pose {:5.2} {:5.2} {:5.2} vel {:5.2} {:5.2} | learner {:5.2} {:5.2} {:5.2} | teacher {:5.2} {:5.2} {:5.2} | sec {:?}",
                self.t as f64 / 10.0,
                p.x_m,
                p.y_m,
                p.yaw_rad,
                obs[44],
                obs[45],
                lg.vx_mps,
                lg.vy_mps,
                lg.yaw_rate_radps,
                tg.vx_mps,
                tg.vy_mps,
                tg.yaw_rate_radps,
                obs[36..44]
                    .iter()
                    .map(|x| (x * 10.0).round() / 10.0)
                    .collect::<Vec<_>>()
            );
        }
        a
    }
    fn reset(&mut self) {
        self.learner.reset();
        self.teacher.reset();
    }
}
