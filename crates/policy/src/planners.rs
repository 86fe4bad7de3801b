//! Loaded policies plugged into the planners: [`OnnxLocalPolicy`] (a
//! [`scoutflow_local_planner::LocalPolicy`]) and [`OnnxGlobalPolicy`].

use std::path::Path;

use scoutflow_local_planner::{LocalPolicy, MAX_ACTION};
use scoutflow_msg::{BodyVelocity, LocalAction};

use crate::error::PolicyError;
use crate::runtime::Policy;
use crate::sidecar::PolicyKind;

fn wrong_kind(policy: &Policy, expected: &str) -> PolicyError {
    PolicyError::InvalidSidecar {
        path: crate::runtime::sidecar_path(policy.onnx_path()),
        field: "kind".into(),
        reason: format!(
            "is {:?}, this planner needs a {expected} policy",
            policy.kind().as_str()
        ),
    }
}

/// A search or transit policy from an ONNX file, acting through the local planner's trait.
///
/// On an inference error it returns the zero action (the setpoint stays) and counts the error;
/// callers read [`error_count`](Self::error_count) and [`last_error`](Self::last_error).
///
/// A recurrent policy's state lives here: zeros when wrapped, fed to each step and replaced by
/// the step's next state, zeroed again by [`LocalPolicy::reset`] (a new room or transit) and
/// by an inference error.
#[derive(Debug, Clone)]
pub struct OnnxLocalPolicy {
    policy: Policy,
    state: Vec<f32>,
    errors: u64,
    last_error: Option<String>,
}

impl OnnxLocalPolicy {
    /// Wraps a loaded policy; refuses a global one.
    pub fn new(policy: Policy) -> Result<Self, PolicyError> {
        if !policy.kind().is_local() {
            return Err(wrong_kind(&policy, "search or transit"));
        }
        Ok(Self {
            state: vec![0.0; policy.state_size()],
            policy,
            errors: 0,
            last_error: None,
        })
    }

    /// Loads `onnx_path` (with its sidecar) and wraps it.
    pub fn load(onnx_path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        Self::new(Policy::load(onnx_path)?)
    }

    /// The wrapped policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Inference errors since creation (each one produced a zero action).
    pub fn error_count(&self) -> u64 {
        self.errors
    }

    /// The message of the latest inference error, if any.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// The recurrent state the next step starts from (empty for a stateless policy).
    pub fn state(&self) -> &[f32] {
        &self.state
    }

    /// The action for `obs`, or the error (no counting; [`LocalPolicy::act`] counts). A
    /// recurrent policy's state advances on success and is zeroed on an error.
    pub fn try_act(&mut self, obs: &[f32]) -> Result<LocalAction, PolicyError> {
        let (out, next) = match self.policy.act_with_state(obs, &self.state) {
            Ok(step) => step,
            Err(e) => {
                self.state.fill(0.0);
                return Err(e);
            }
        };
        self.state = next;
        let clip = |v: f32| v.clamp(-MAX_ACTION, MAX_ACTION);
        Ok(LocalAction {
            dvx_mps: clip(out[0]),
            dvy_mps: clip(out[1]),
            dyaw_rate_radps: clip(out[2]),
        })
    }
}

impl LocalPolicy for OnnxLocalPolicy {
    fn name(&self) -> String {
        self.policy.name().to_string()
    }

    fn act(&mut self, obs: &[f32], _setpoint: &BodyVelocity) -> LocalAction {
        match self.try_act(obs) {
            Ok(a) => a,
            Err(e) => {
                self.errors += 1;
                self.last_error = Some(e.to_string());
                LocalAction::default()
            }
        }
    }

    fn reset(&mut self) {
        self.state.fill(0.0);
    }
}

/// A global policy from an ONNX file: the next room is the argmax of its logits.
#[derive(Debug, Clone)]
pub struct OnnxGlobalPolicy {
    policy: Policy,
    errors: u64,
    last_error: Option<String>,
}

impl OnnxGlobalPolicy {
    /// Wraps a loaded policy; refuses a local one.
    pub fn new(policy: Policy) -> Result<Self, PolicyError> {
        if policy.kind() != PolicyKind::Global {
            return Err(wrong_kind(&policy, "global"));
        }
        Ok(Self {
            policy,
            errors: 0,
            last_error: None,
        })
    }

    /// Loads `onnx_path` (with its sidecar) and wraps it.
    pub fn load(onnx_path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        Self::new(Policy::load(onnx_path)?)
    }

    /// The wrapped policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Number of rooms (logits) the policy chooses among.
    pub fn n_rooms(&self) -> usize {
        self.policy.output_size()
    }

    /// Inference errors (and masks of the wrong length) since creation.
    pub fn error_count(&self) -> u64 {
        self.errors
    }

    /// The message of the latest error, if any.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// The room with the largest logit, every room allowed. `None` on an inference error.
    pub fn decide(&mut self, obs: &[f32]) -> Option<usize> {
        let all = vec![true; self.n_rooms()];
        self.decide_masked(obs, &all)
    }

    /// The allowed room (`allowed[i]`) with the largest logit (the lowest index on a tie).
    /// `None` when no room is allowed, on an inference error, or when `allowed` does not have
    /// one entry per room (the last two are counted as errors).
    pub fn decide_masked(&mut self, obs: &[f32], allowed: &[bool]) -> Option<usize> {
        if allowed.len() != self.n_rooms() {
            self.errors += 1;
            self.last_error = Some(format!(
                "policy {}: action mask has {} entries, expected {}",
                self.policy.onnx_path().display(),
                allowed.len(),
                self.n_rooms()
            ));
            return None;
        }
        match self.policy.act(obs) {
            Ok(logits) => masked_argmax(&logits, allowed),
            Err(e) => {
                self.errors += 1;
                self.last_error = Some(e.to_string());
                None
            }
        }
    }
}

/// Index of the largest `values[i]` with `allowed[i]`; the first one on ties.
pub fn masked_argmax(values: &[f32], allowed: &[bool]) -> Option<usize> {
    values
        .iter()
        .zip(allowed)
        .enumerate()
        .filter(|(_, (_, ok))| **ok)
        .fold(None, |best: Option<(usize, f32)>, (i, (v, _))| match best {
            Some((_, b)) if b >= *v => best,
            _ => Some((i, *v)),
        })
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::masked_argmax;

    #[test]
    fn argmax_respects_mask_and_ties() {
        assert_eq!(
            masked_argmax(&[0.1, 0.9, 0.5], &[true, true, true]),
            Some(1)
        );
        assert_eq!(
            masked_argmax(&[0.1, 0.9, 0.5], &[true, false, true]),
            Some(2)
        );
        assert_eq!(masked_argmax(&[0.5, 0.5], &[true, true]), Some(0));
        assert_eq!(masked_argmax(&[0.5, 0.5], &[false, false]), None);
        assert_eq!(masked_argmax(&[-3.0, -1.0], &[true, true]), Some(1));
    }
}
