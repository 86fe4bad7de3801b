//! The local planner operator of Scoutflow (the paper's Local Planner module).
//!
//! At 10 Hz it takes the observation vector the map manager made (search: 47 values, transit:
//! 48, SPEC.md), picks the policy for the current room kind or for transit, and turns the
//! policy's action (three numbers in [-0.25, 0.25]) into a new velocity setpoint, clamped to the
//! limits. Policies implement [`LocalPolicy`]; the classical [`scripted`] planner lives here, the
//! learned ONNX policies plug in through the same trait.

pub mod guard;
pub mod lanes;
pub mod recording;
pub mod scripted;
pub mod separation;

use std::collections::BTreeMap;

use scoutflow_map::RoomKind;
use scoutflow_msg::{BodyVelocity, LocalAction, SEARCH_OBS_LEN, TRANSIT_OBS_LEN};
use scoutflow_vehicle::Limits;

/// A local policy: observation in, action out. Policies may keep state between calls.
pub trait LocalPolicy: Send {
    /// A short name for reports (`scripted-search`, a policy file name, ...).
    fn name(&self) -> String;
    /// The action for this observation. `setpoint` is the velocity setpoint now in force (a
    /// learned policy may ignore it; the paper's policies see only the observation).
    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction;
    /// Forgets any state (a new room or a new transit begins).
    fn reset(&mut self) {}
    /// The setpoint the last [`act`](Self::act) steered toward, before the per-step limit
    /// of [`MAX_ACTION`] cut the step (`None` for policies without one, such as a learned
    /// one). Unlike the action, it does not depend on the setpoint in force: imitation learns
    /// it (`Label::Goal` of the DART data sets).
    fn goal(&self) -> Option<BodyVelocity> {
        None
    }
    /// Steps on which this policy could not act (a learned policy's inference failed) and
    /// held the setpoint instead. A mission with any counts as failed.
    fn errors(&self) -> u64 {
        0
    }
}

/// What the local planner is asked to do this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LocalInput<'a> {
    /// Search the current room, of this kind, with a 47-value observation.
    Search {
        /// The room's kind: picks the search policy.
        kind: RoomKind,
        /// The search observation.
        obs: &'a [f32],
    },
    /// Follow the transit sub-map with a 48-value observation.
    Transit {
        /// The transit observation.
        obs: &'a [f32],
    },
    /// Nothing to do: bring the setpoint to zero (hover).
    Hover,
}

/// Why the local planner refused an input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalPlannerError {
    /// The observation has the wrong length for its mode.
    #[error("{mode} observation has {got} values, expected {expected}")]
    BadObservation {
        /// `search` or `transit`.
        mode: &'static str,
        /// Values received.
        got: usize,
        /// Values expected.
        expected: usize,
    },
}

/// The local planner operator: a plain state machine, no I/O.
pub struct LocalPlanner {
    limits: Limits,
    setpoint: BodyVelocity,
    search: BTreeMap<RoomKind, Box<dyn LocalPolicy>>,
    fallback_search: Box<dyn LocalPolicy>,
    transit: Box<dyn LocalPolicy>,
    last_mode: Option<(bool, Option<RoomKind>)>,
    guard: Option<guard::GuardConfig>,
}

impl std::fmt::Debug for LocalPlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalPlanner")
            .field("setpoint", &self.setpoint)
            .field("search", &self.search.keys().collect::<Vec<_>>())
            .field("fallback_search", &self.fallback_search.name())
            .field("transit", &self.transit.name())
            .finish()
    }
}

/// Caps the component of `v` along the unit vector `u` at `allowed` (the safety filters'
/// one operation: speed towards a hazard or a neighbour cut, speed across it kept).
pub(crate) fn cap_along(v: &mut [f64; 2], u: [f64; 2], allowed: f64) {
    let closing = v[0] * u[0] + v[1] * u[1];
    if closing > allowed {
        let cut = closing - allowed;
        v[0] -= cut * u[0];
        v[1] -= cut * u[1];
    }
}

/// Hazard rays at the head of the search and transit observations (SPEC.md).
const HAZARD_RAYS: usize = 36;

/// The largest change one action may make to each setpoint component (SPEC.md).
pub const MAX_ACTION: f32 = 0.25;

impl LocalPlanner {
    /// A planner with one search policy for every room kind and a transit policy.
    pub fn new(
        limits: Limits,
        search: Box<dyn LocalPolicy>,
        transit: Box<dyn LocalPolicy>,
    ) -> Self {
        Self {
            limits,
            setpoint: BodyVelocity::default(),
            search: BTreeMap::new(),
            fallback_search: search,
            transit,
            last_mode: None,
            guard: None,
        }
    }

    /// Puts the collision-prevention filter ([`guard`]) between the policies and low-level
    /// control (`None`: off, the default). It caps each new setpoint against the observation's
    /// hazard rays.
    pub fn set_guard(&mut self, cfg: Option<guard::GuardConfig>) {
        self.guard = cfg;
    }

    /// The collision-prevention filter in force, if any.
    pub fn guard(&self) -> Option<guard::GuardConfig> {
        self.guard
    }

    /// The classical planner of this crate for search and transit.
    pub fn scripted(limits: Limits) -> Self {
        Self::new(
            limits,
            Box::new(scripted::ScriptedSearch::new(limits)),
            Box::new(scripted::ScriptedTransit::new(limits)),
        )
    }

    /// Uses `policy` to search rooms of every kind that has no policy of its own (the
    /// scripted search unless changed; `scoutflow run --lanes` puts the lane search here).
    pub fn set_fallback_search(&mut self, policy: Box<dyn LocalPolicy>) {
        self.fallback_search = policy;
    }

    /// Uses `policy` to search rooms of `kind` (other kinds use the general search policy).
    pub fn set_search_policy(&mut self, kind: RoomKind, policy: Box<dyn LocalPolicy>) {
        self.search.insert(kind, policy);
    }

    /// The velocity setpoint now in force.
    pub fn setpoint(&self) -> BodyVelocity {
        self.setpoint
    }

    /// Steps on which a policy of this planner could not act (inference errors), all policies
    /// together.
    pub fn inference_errors(&self) -> u64 {
        self.search.values().map(|p| p.errors()).sum::<u64>()
            + self.fallback_search.errors()
            + self.transit.errors()
    }

    /// The whole local stack as it flies: the search policy of each room kind that has one of
    /// its own, the search policy of every other kind, the transit policy, and the guard, e.g.
    /// `one-obstacle=search-iris-cover-obstacle search=scripted-search transit=transit-dart
    /// guard`.
    pub fn stack_name(&self) -> String {
        let mut parts: Vec<String> = self
            .search
            .iter()
            .map(|(kind, p)| format!("{}={}", kind.as_str(), p.name()))
            .collect();
        parts.push(format!("search={}", self.fallback_search.name()));
        parts.push(format!("transit={}", self.transit.name()));
        if self.guard.is_some() {
            parts.push("guard".to_string());
        }
        parts.join(" ")
    }

    /// Name of the policy that would act on `input`.
    pub fn policy_name(&self, input: &LocalInput<'_>) -> String {
        match input {
            LocalInput::Search { kind, .. } => self
                .search
                .get(kind)
                .unwrap_or(&self.fallback_search)
                .name(),
            LocalInput::Transit { .. } => self.transit.name(),
            LocalInput::Hover => "hover".to_string(),
        }
    }

    /// One 10 Hz step: the new velocity setpoint.
    pub fn step(&mut self, input: &LocalInput<'_>) -> Result<BodyVelocity, LocalPlannerError> {
        let setpoint = self.setpoint;
        let action = match *input {
            LocalInput::Search { kind, obs } => {
                check_len("search", obs, SEARCH_OBS_LEN)?;
                self.switch_to((false, Some(kind)));
                let policy = match self.search.get_mut(&kind) {
                    Some(p) => p,
                    None => &mut self.fallback_search,
                };
                policy.act(obs, &setpoint)
            }
            LocalInput::Transit { obs } => {
                check_len("transit", obs, TRANSIT_OBS_LEN)?;
                self.switch_to((true, None));
                self.transit.act(obs, &setpoint)
            }
            LocalInput::Hover => {
                self.last_mode = None;
                toward(&setpoint, &BodyVelocity::default())
            }
        };
        let mut next = apply_action(&self.limits, &setpoint, &action);
        if let (Some(cfg), LocalInput::Search { obs, .. } | LocalInput::Transit { obs }) =
            (&self.guard, input)
        {
            next = guard::guard(cfg, next, &obs[..HAZARD_RAYS]);
        }
        self.setpoint = next;
        Ok(self.setpoint)
    }

    fn switch_to(&mut self, mode: (bool, Option<RoomKind>)) {
        if self.last_mode != Some(mode) {
            self.fallback_search.reset();
            self.search.values_mut().for_each(|p| p.reset());
            self.transit.reset();
            self.last_mode = Some(mode);
        }
    }
}

fn check_len(mode: &'static str, obs: &[f32], expected: usize) -> Result<(), LocalPlannerError> {
    if obs.len() == expected {
        Ok(())
    } else {
        Err(LocalPlannerError::BadObservation {
            mode,
            got: obs.len(),
            expected,
        })
    }
}

/// The new setpoint: the old one plus the action (each component clipped to +-0.25, NaN read as
/// 0), clamped to the limits.
pub fn apply_action(
    limits: &Limits,
    setpoint: &BodyVelocity,
    action: &LocalAction,
) -> BodyVelocity {
    let clip = |a: f32| {
        if a.is_finite() {
            a.clamp(-MAX_ACTION, MAX_ACTION) as f64
        } else {
            0.0
        }
    };
    limits.clamp(BodyVelocity::new(
        setpoint.vx_mps + clip(action.dvx_mps),
        setpoint.vy_mps + clip(action.dvy_mps),
        setpoint.yaw_rate_radps + clip(action.dyaw_rate_radps),
    ))
}

/// The action that moves `setpoint` toward `target` as far as one step allows.
pub fn toward(setpoint: &BodyVelocity, target: &BodyVelocity) -> LocalAction {
    let d = |t: f64, s: f64| ((t - s) as f32).clamp(-MAX_ACTION, MAX_ACTION);
    LocalAction {
        dvx_mps: d(target.vx_mps, setpoint.vx_mps),
        dvy_mps: d(target.vy_mps, setpoint.vy_mps),
        dyaw_rate_radps: d(target.yaw_rate_radps, setpoint.yaw_rate_radps),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_are_clipped_and_setpoints_clamped() {
        let limits = Limits::default();
        let sp = BodyVelocity::new(0.4, -0.4, 0.0);
        let a = LocalAction {
            dvx_mps: 1.0,
            dvy_mps: -0.1,
            dyaw_rate_radps: f32::NAN,
        };
        let next = apply_action(&limits, &sp, &a);
        assert_eq!(next, BodyVelocity::new(0.5, -0.5, 0.0));
        let b = LocalAction {
            dvx_mps: -1.0,
            dvy_mps: 0.0,
            dyaw_rate_radps: 0.2,
        };
        let next = apply_action(&limits, &sp, &b);
        assert!((next.vx_mps - 0.15).abs() < 1e-6 && (next.yaw_rate_radps - 0.2).abs() < 1e-6);
    }

    #[test]
    fn hover_brings_the_setpoint_to_zero() {
        let mut lp = LocalPlanner::scripted(Limits::default());
        lp.setpoint = BodyVelocity::new(0.5, -0.3, 0.4);
        for _ in 0..2 {
            lp.step(&LocalInput::Hover).unwrap();
        }
        // Actions are f32: zero to within their rounding.
        let sp = lp.setpoint().to_array();
        assert!(sp.iter().all(|v| v.abs() < 1e-6), "{sp:?}");
    }

    #[test]
    fn wrong_observation_length_is_refused() {
        let mut lp = LocalPlanner::scripted(Limits::default());
        let obs = [0.0f32; 10];
        let err = lp
            .step(&LocalInput::Search {
                kind: RoomKind::Empty,
                obs: &obs,
            })
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "search observation has 10 values, expected 47"
        );
    }
}
