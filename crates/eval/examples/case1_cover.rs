//! The privileged coverage expert (`scoutflow_imitation::cover`, the DAgger teacher of the
//! small-camera search policy) on the case 1 trials: the same seeded starts as `scoutflow eval
//! case1` (seeds FIRST.., 1 m clear, any heading), clean and noisy pose, true area. Not a
//! contender of the case 1 table: it reads the explored-cell belief and the pose estimate, not
//! the observation.
//!
//! `cargo run -p scoutflow-eval --example case1_cover -- [--rooms empty,one-obstacle]
//! [--trials N] [--seed FIRST] [--view-radius M] [--source truth|belief|belief-map]
//! [--wall M] [--end-wall M] [--d-safe M] [--brake MPS2] [--policy X.onnx]`
//! - `--policy`: a learned policy flies instead, for the same table.
//! - `--wall`, `--end-wall`, `--d-safe`, `--brake`: the teacher's `CoverParams` (defaults 0.6,
//!   0.6, 0.5 m, 0.5 m/s^2); the same options as `dart_collect_cover`'s.
//! - `COVER_PATHS=DIR` writes every true path as JSON; `COVER_VERBOSE=1` prints every trial,
//!   with the area the vehicle believed searched beside the true area.
//! - `COVER_DIAG=SEED` (with `--policy`): in that seed's trials the teacher labels every step
//!   the learner flies, and twice a second one line gives the teacher's pose, the measured
//!   velocity, the learner's and the teacher's next setpoints (body x, y, yaw rate) and the
//!   eight sector distances. This is how a learner's stall is told apart: a label it cannot
//!   see the reason for, or one it fails to fit.

use std::path::Path;
use std::sync::{Arc, Mutex};

use scoutflow_eval::{Case1Options, trial_config};
use scoutflow_imitation::cover::{CoverParams, CoverSearch, CoverSource, CoverView, watch};
use scoutflow_imitation::dataset::expert_next_setpoint;
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::load_map;
use scoutflow_policy::OnnxLocalPolicy;
use scoutflow_runner::run_mission_watched;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rooms = arg(&args, "--rooms").unwrap_or_else(|| "empty".into());
    let trials: u64 = arg(&args, "--trials")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(20);
    let first: u64 = arg(&args, "--seed")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(1000);
    // A selection tool: tuning seeds only (SPEC.md "Seeds and held-out sets").
    scoutflow_runner::seeds::tuning_seeds("case1_cover", first, trials)?;
    let r: f64 = arg(&args, "--view-radius")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(0.5);
    let source = match arg(&args, "--source").as_deref() {
        None | Some("truth") => CoverSource::Truth,
        Some("belief") => CoverSource::Belief,
        Some("belief-map") => CoverSource::BeliefMap,
        Some(other) => {
            return Err(format!("--source {other:?}: truth, belief or belief-map").into());
        }
    };
    let learner = match arg(&args, "--policy") {
        Some(path) => Some(OnnxLocalPolicy::load(&path)?),
        None => None,
    };
    let mut params = CoverParams::for_view_radius(r);
    for name in CoverParams::OPTIONS {
        if let Some(v) = arg(&args, name) {
            params.set_option(name, &v)?;
        }
    }
    // Every option is known: a mistyped one is refused, not ignored.
    const KNOWN: [&str; 6] = [
        "--rooms",
        "--trials",
        "--seed",
        "--view-radius",
        "--source",
        "--policy",
    ];
    if let Some(bad) = args
        .iter()
        .step_by(2)
        .find(|a| !(KNOWN.contains(&a.as_str()) || CoverParams::OPTIONS.contains(&a.as_str())))
    {
        return Err(format!(
            "{bad}: not an option (they are {} and {})",
            KNOWN.join(", "),
            CoverParams::OPTIONS.join(", ")
        )
        .into());
    }
    let diag: Option<u64> = std::env::var("COVER_DIAG")
        .ok()
        .map(|s| s.parse())
        .transpose()
        .map_err(|e| format!("COVER_DIAG: a seed, {e}"))?;
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps");
    // The trials of `scoutflow eval case1` (iris, 180 s, seeds from `--seed`).
    let opts = Case1Options {
        view_radius_m: r,
        ..Case1Options::default()
    };
    println!("| room | pose | trials | mean area % | min area % | collisions | mean time s |");
    println!("|---|---|---|---|---|---|---|");
    for room in rooms.split(',') {
        let map = load_map(&maps.join(format!("case1-{room}.yaml")))?;
        for noisy in [false, true] {
            let (mut sum, mut min, mut hits, mut time) = (0.0, f64::INFINITY, 0, 0.0);
            for seed in first..first + trials {
                let cfg = trial_config(&map, seed, noisy, &opts)?;
                let view = Arc::new(Mutex::new(CoverView::default()));
                let search: Box<dyn LocalPolicy> = match &learner {
                    Some(p) if diag == Some(seed) => Box::new(Diag {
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
                if let Some(dir) = std::env::var_os("COVER_PATHS") {
                    let f = Path::new(&dir).join(format!(
                        "{room}-{}-{seed}.json",
                        if noisy { "noisy" } else { "clean" }
                    ));
                    std::fs::write(f, serde_json::to_string(&s.path)?)?;
                }
                if std::env::var_os("COVER_VERBOSE").is_some() {
                    eprintln!(
                        "{room} noisy={noisy} seed {seed}: {a:.1} % (belief {:.1} %) in {:.1} s, {} collisions",
                        s.rooms[0].belief_area_pct, s.sim_time_s, s.collisions
                    );
                }
                sum += a;
                min = f64::min(min, a);
                hits += s.collisions;
                time += s.sim_time_s;
            }
            let n = trials as f64;
            println!(
                "| {room} | {} | {trials} | {:.1} | {:.1} | {hits} | {:.1} |",
                if noisy { "noisy" } else { "clean" },
                sum / n,
                min,
                time / n
            );
        }
    }
    Ok(())
}

/// The learner flies; the teacher, on the same view, says what it would do (`COVER_DIAG`).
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
