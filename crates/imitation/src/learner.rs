//! The policy a DAgger round flies while an expert labels every step: an MLP read from the
//! weights JSON that `python -m scoutflow.imitate ... --weights` writes, or a policy file
//! (ONNX + sidecar, recurrent or not) run by `scoutflow-policy`.

use std::path::Path;

use scoutflow_local_planner::LocalPolicy;
use scoutflow_msg::{BodyVelocity, LocalAction};
use scoutflow_policy::{OnnxLocalPolicy, PolicyKind};
use serde::Deserialize;

/// The MLP as `imitate --weights` writes it.
#[derive(Debug, Clone, Deserialize)]
pub struct Mlp {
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
    /// Its action for `obs` (dvx, dvy, dyaw), within +-`action_scale`.
    pub fn act(&self, obs: &[f32]) -> [f32; 3] {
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
#[derive(Debug, Clone)]
pub enum Learner {
    /// From a weights JSON.
    Mlp(Mlp),
    /// From an ONNX file and its sidecar.
    Onnx(Box<OnnxLocalPolicy>),
}

impl Learner {
    /// Loads `path`: a policy file when it ends in `.onnx` (its sidecar and shapes checked
    /// here), else an MLP weights JSON. The error names the file and what is wrong.
    pub fn load(path: &Path) -> Result<Self, String> {
        let shown = path.display();
        if path.extension().is_some_and(|e| e == "onnx") {
            let p = OnnxLocalPolicy::load(path).map_err(|e| e.to_string())?;
            let kind = p.policy().kind();
            if kind != PolicyKind::Search {
                return Err(format!(
                    "{shown}: a {kind:?} policy; a DAgger round's learner must be a search policy"
                ));
            }
            Ok(Learner::Onnx(Box::new(p)))
        } else {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
            let mlp: Mlp = serde_json::from_str(&text).map_err(|e| {
                format!(
                    "{shown}: not an MLP weights JSON (imitate --weights) nor an .onnx file: {e}"
                )
            })?;
            Ok(Learner::Mlp(mlp))
        }
    }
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
