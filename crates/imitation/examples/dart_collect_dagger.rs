//! DAgger round for the search policy (Ross et al. 2011) on the iris model: the *learned* policy
//! flies (its MLP read from the weights JSON that `python -m scoutflow.imitate2 ... --weights`
//! writes, or, for `LEARNER.onnx`, the policy file itself run by `scoutflow-policy`, which is
//! how a recurrent policy, `[policy] memory`, flies here), the scripted search expert runs
//! beside it on every observation and its label (the setpoint its clean action leads to,
//! `Label::Target`) is recorded.
//!
//! ```text
//! cargo run -p scoutflow-imitation --example dart_collect_dagger -- \
//!     WEIGHTS.json|LEARNER.onnx OUT_PREFIX [EPISODES] [SEED] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [BETA] [VIEW_RADIUS]
//! ```
//!
//! Episodes as `dart_collect_obstacle` draws them; with probability `BETA` (default 0) per step
//! the expert's action flies instead of the learner's. Writes `OUT_PREFIX.bin`/`.json`
//! (format `scoutflow-dart-target/1`).
//!
//! With `VIEW_RADIUS`, the expert is the lane search (`scoutflow_local_planner::lanes`) for
//! that view radius, the camera has it too, and the shipped rooms are both case 1 rooms, as
//! `dart_collect_lanes` draws them. The lane search keeps state (its lane, its distance from
//! the wall it began at); beside the learner it keeps tracking the vehicle, so its label is
//! what it would do from where the learner took it. Its rows carry its goal
//! (`LocalPolicy::goal`), not where its clipped step leads.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use scoutflow_imitation::dataset::{
    DaggerRecorder, Label, collect_parallel, draw_episodes_with, episode_config, write_and_report,
};
use scoutflow_local_planner::lanes::LaneSearch;
use scoutflow_local_planner::recording::RecordBuffer;
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::load_map;
use scoutflow_msg::{BodyVelocity, LocalAction};
use scoutflow_policy::OnnxLocalPolicy;
use scoutflow_runner::{Goal, run_mission_with};
use serde::Deserialize;

const TIME_LIMIT_S: f64 = 180.0;

/// The MLP as `imitate2 --weights` writes it.
#[derive(Debug, Clone, Deserialize)]
struct Mlp {
    mean: Vec<f32>,
    std: Vec<f32>,
    clip: f32,
    /// (weight [out][in], bias [out]) per layer; tanh between layers.
    layers: Vec<(Vec<Vec<f32>>, Vec<f32>)>,
    target: bool,
    target_scale: f32,
    action_scale: f32,
    step_gain: f32,
    /// `[policy] ray_period_m`: for each period, sin and cos of 2 pi ray / period for each
    /// hazard ray follow the normalised observation (absent or null: none).
    #[serde(default)]
    ray_period_m: Option<Vec<f32>>,
}

impl Mlp {
    fn act(&self, obs: &[f32]) -> [f32; 3] {
        let mut x: Vec<f32> = obs
            .iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(o, (m, s))| ((o - m) / s).clamp(-self.clip, self.clip))
            .collect();
        for p in self.ray_period_m.iter().flatten() {
            let rays = &obs[..scoutflow_msg::HAZARD_RAYS.min(obs.len())];
            let phase: Vec<f32> = rays.iter().map(|h| h * std::f32::consts::TAU / p).collect();
            x.extend(phase.iter().map(|a| a.sin()));
            x.extend(phase.iter().map(|a| a.cos()));
        }
        for (i, (w, b)) in self.layers.iter().enumerate() {
            let mut y: Vec<f32> = w
                .iter()
                .zip(b)
                .map(|(row, bi)| row.iter().zip(&x).map(|(a, v)| a * v).sum::<f32>() + bi)
                .collect();
            if i + 1 < self.layers.len() {
                y.iter_mut().for_each(|v| *v = v.tanh());
            }
            x = y;
        }
        let mut out = [0.0f32; 3];
        let vel = &obs[obs.len().saturating_sub(3)..];
        for (k, o) in out.iter_mut().enumerate() {
            let r = x.get(k).copied().unwrap_or(0.0).clamp(-1.0, 1.0);
            *o = if self.target {
                let goal = r * self.target_scale;
                (self.step_gain * (goal - vel.get(k).copied().unwrap_or(0.0)))
                    .clamp(-self.action_scale, self.action_scale)
            } else {
                r * self.action_scale
            };
        }
        out
    }
}

/// The policy being trained: an MLP from its weights, or a policy file (with memory or not).
enum Learner {
    Mlp(Mlp),
    Onnx(Box<OnnxLocalPolicy>),
}

impl LocalPolicy for Learner {
    fn name(&self) -> String {
        "learner".into()
    }

    /// Its action for `obs`; a policy with memory steps its state on every call.
    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        match self {
            Learner::Mlp(m) => {
                let a = m.act(obs);
                LocalAction {
                    dvx_mps: a[0],
                    dvy_mps: a[1],
                    dyaw_rate_radps: a[2],
                }
            }
            Learner::Onnx(p) => p.act(obs, setpoint),
        }
    }

    fn reset(&mut self) {
        if let Learner::Onnx(p) = self {
            p.reset();
        }
    }
}

fn arg<T: std::str::FromStr>(args: &[String], i: usize, default: T) -> Result<T, String> {
    match args.get(i) {
        None => Ok(default),
        Some(s) => s
            .parse()
            .map_err(|_| format!("argument {i} ({s:?}) is not valid")),
    }
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: dart_collect_dagger WEIGHTS.json|LEARNER.onnx OUT_PREFIX [EPISODES] [SEED] [THREADS] [P_OBSTACLE] [SHIPPED_EVERY] [BETA] [VIEW_RADIUS]";
    let weights = args.get(1).ok_or(usage)?;
    let prefix = PathBuf::from(args.get(2).ok_or(usage)?);
    let episodes: usize = arg(&args, 3, 400)?;
    let seed: u64 = arg(&args, 4, 100)?;
    scoutflow_runner::seeds::tuning_seeds("dart_collect_dagger", seed, 1)
        .map_err(|e| e.to_string())?;
    let threads: usize = arg(&args, 5, 2)?;
    let p_obstacle: f64 = arg(&args, 6, 0.85)?;
    let shipped_every: usize = arg(&args, 7, 3)?;
    let beta: f64 = arg(&args, 8, 0.0)?;
    let view_radius: Option<f64> = match args.get(9) {
        None => None,
        Some(_) => Some(arg(&args, 9, 0.0)?).filter(|r: &f64| r.is_finite() && *r > 0.0),
    };
    if args.get(9).is_some() && view_radius.is_none() {
        return Err("VIEW_RADIUS must be a positive number of metres".into());
    }
    // Loaded once: a policy file is checked here (its sidecar, its shapes), then cloned.
    let onnx = if weights.ends_with(".onnx") {
        Some(OnnxLocalPolicy::load(weights).map_err(|e| e.to_string())?)
    } else {
        None
    };
    let mlp: Option<Mlp> = match onnx {
        Some(_) => None,
        None => {
            let text = std::fs::read_to_string(weights).map_err(|e| format!("{weights}: {e}"))?;
            Some(serde_json::from_str(&text).map_err(|e| format!("{weights}: {e}"))?)
        }
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let names: &[&str] = if view_radius.is_some() {
        &["case1-empty.yaml", "case1-one-obstacle.yaml"]
    } else {
        &["case1-one-obstacle.yaml"]
    };
    let mut shipped = Vec::new();
    for name in names {
        shipped.push(load_map(&root.join("maps").join(name)).map_err(|e| e.to_string())?);
    }
    let eps = draw_episodes_with(seed, episodes, &shipped, shipped_every, p_obstacle);
    let collected = collect_parallel(eps.len(), threads, false, |i| {
        let ep = &eps[i];
        let mut cfg = episode_config(
            &ep.map,
            ep.start,
            Goal::SearchAll,
            ep.noisy_pose,
            ep.seed,
            TIME_LIMIT_S,
        );
        if let Some(r) = view_radius {
            cfg.world.view_radius_m = r;
        }
        let expert: Box<dyn LocalPolicy> = match view_radius {
            Some(r) => Box::new(LaneSearch::new(cfg.limits, r)),
            None => Box::new(ScriptedSearch::new(cfg.limits)),
        };
        let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
        let learner = match (&mlp, &onnx) {
            (Some(m), _) => Learner::Mlp(m.clone()),
            (None, Some(p)) => Learner::Onnx(Box::new(p.clone())),
            (None, None) => return Err("no learner".into()),
        };
        let policy = DaggerRecorder::new(
            Box::new(learner),
            expert,
            cfg.limits,
            buffer.clone(),
            beta,
            ep.seed ^ 0xDA66_0000_0000_0003,
        );
        // The lane search's rows carry its goal, not where its clipped step leads.
        let policy = if view_radius.is_some() {
            policy.with_goal()
        } else {
            policy
        };
        let lp = LocalPlanner::new(
            cfg.limits,
            Box::new(policy),
            Box::new(ScriptedTransit::new(cfg.limits)),
        );
        let s = run_mission_with(&cfg, lp, "dagger", None).map_err(|e| e.to_string())?;
        let buf = match buffer.lock() {
            Ok(mut b) => std::mem::take(&mut *b),
            Err(p) => std::mem::take(&mut *p.into_inner()),
        };
        let area = s.rooms.first().map_or(0.0, |r| r.area_pct);
        Ok((area, s.collisions, buf))
    })?;
    let header = collected.header(
        Label::Target.dataset_format(),
        seed,
        [0.0; 3],
        match view_radius {
            Some(r) => format!("lane-search(r={r}), goal labels (dagger: learner flies)"),
            None => "scripted-search (dagger: learner flies)".into(),
        },
        format!(
            "cargo run -p scoutflow-imitation --example dart_collect_dagger -- {}",
            args[1..].join(" ")
        ),
    );
    write_and_report(
        &prefix,
        &collected,
        &header,
        "mean area with the learner flying",
    )?;
    Ok(())
}
