//! The link's failsafe: what to fly when the planner's setpoints stop or the autopilot goes
//! quiet. A pure function of explicit times, so it is tested without sleeping.
//!
//! - setpoints older than `hover_after_s` (0.5 s): **hover**, zero velocity setpoints keep
//!   streaming, so PX4 stays in offboard (its own offboard-loss failsafe never fires);
//! - setpoints older than `hold_after_s` (1.5 s), or no autopilot heartbeat for
//!   `link_timeout_s` (3 s): **hold**, the autopilot's own hold mode (PX4 AUTO.LOITER) is
//!   requested, so the vehicle holds position on its own estimator whatever happens to us.

use serde::{Deserialize, Serialize};

/// The failsafe's timings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailsafeConfig {
    /// Age of the last setpoint after which a hover is commanded, seconds.
    pub hover_after_s: f64,
    /// Age of the last setpoint after which the autopilot's hold mode is requested, seconds.
    pub hold_after_s: f64,
    /// Age of the autopilot's last heartbeat after which the link counts as quiet and hold is
    /// requested, seconds.
    pub link_timeout_s: f64,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            hover_after_s: 0.5,
            hold_after_s: 1.5,
            link_timeout_s: 3.0,
        }
    }
}

/// Why hold was requested.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HoldReason {
    /// No setpoint from the planner for `hold_after_s`.
    SetpointsStopped,
    /// No heartbeat from the autopilot for `link_timeout_s`.
    LinkQuiet,
    /// Asked for by the caller (the failsafe itself never says this).
    Requested,
}

impl core::fmt::Display for HoldReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::SetpointsStopped => "the planner's setpoints stopped",
            Self::LinkQuiet => "no heartbeat from the autopilot: link lost",
            Self::Requested => "requested",
        })
    }
}

/// What the failsafe says to fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FailsafeStage {
    /// The planner's setpoints are fresh: fly them.
    Nominal,
    /// The planner's setpoints are stale: zero velocity.
    Hover,
    /// Hand over to the autopilot's hold mode.
    Hold(HoldReason),
}

/// The failsafe state machine: setpoint and heartbeat times in, a stage out.
#[derive(Debug, Clone)]
pub struct Failsafe {
    config: FailsafeConfig,
    last_setpoint_s: Option<f64>,
    last_heartbeat_s: Option<f64>,
    stage: FailsafeStage,
}

impl Failsafe {
    /// A failsafe with these timings; until a setpoint arrives it says hover.
    pub fn new(config: FailsafeConfig) -> Self {
        Self {
            config,
            last_setpoint_s: None,
            last_heartbeat_s: None,
            stage: FailsafeStage::Hover,
        }
    }

    /// Its timings.
    pub fn config(&self) -> &FailsafeConfig {
        &self.config
    }

    /// A planner setpoint arrived at `time_s`.
    pub fn on_setpoint(&mut self, time_s: f64) {
        self.last_setpoint_s = Some(time_s);
    }

    /// An autopilot heartbeat arrived at `time_s`.
    pub fn on_heartbeat(&mut self, time_s: f64) {
        self.last_heartbeat_s = Some(time_s);
    }

    /// Whether the planner's last setpoint is fresh at `time_s`.
    pub fn setpoints_fresh(&self, time_s: f64) -> bool {
        self.last_setpoint_s
            .is_some_and(|t| time_s - t <= self.config.hover_after_s)
    }

    /// Whether the autopilot's heartbeat has been missing for `link_timeout_s` at `time_s`
    /// (false before the first heartbeat: a link that never spoke is not a lost one).
    pub fn link_quiet(&self, time_s: f64) -> bool {
        self.last_heartbeat_s
            .is_some_and(|t| time_s - t > self.config.link_timeout_s)
    }

    /// The stage at `time_s`, and the stage before when it changed.
    pub fn update(&mut self, time_s: f64) -> (FailsafeStage, Option<FailsafeStage>) {
        let stage = if self.link_quiet(time_s) {
            FailsafeStage::Hold(HoldReason::LinkQuiet)
        } else {
            match self.last_setpoint_s.map(|t| time_s - t) {
                Some(age) if age <= self.config.hover_after_s => FailsafeStage::Nominal,
                Some(age) if age > self.config.hold_after_s => {
                    FailsafeStage::Hold(HoldReason::SetpointsStopped)
                }
                _ => FailsafeStage::Hover,
            }
        };
        let before = (stage != self.stage).then_some(self.stage);
        self.stage = stage;
        (stage, before)
    }

    /// The stage of the last [`update`](Self::update).
    pub fn stage(&self) -> FailsafeStage {
        self.stage
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_setpoints_hover_then_hold_and_fresh_ones_recover() {
        let mut f = Failsafe::new(FailsafeConfig::default());
        f.on_heartbeat(0.0);
        assert_eq!(f.update(0.0).0, FailsafeStage::Hover, "no setpoint yet");
        f.on_setpoint(1.0);
        assert_eq!(
            f.update(1.0),
            (FailsafeStage::Nominal, Some(FailsafeStage::Hover))
        );
        f.on_heartbeat(1.0);
        assert_eq!(
            f.update(1.5),
            (FailsafeStage::Nominal, None),
            "0.5 s is fresh"
        );
        assert_eq!(
            f.update(1.51),
            (FailsafeStage::Hover, Some(FailsafeStage::Nominal))
        );
        assert_eq!(f.update(2.5), (FailsafeStage::Hover, None));
        assert_eq!(
            f.update(2.51),
            (
                FailsafeStage::Hold(HoldReason::SetpointsStopped),
                Some(FailsafeStage::Hover)
            )
        );
        f.on_setpoint(3.0);
        assert_eq!(f.update(3.0).0, FailsafeStage::Nominal);
        assert!(f.setpoints_fresh(3.4) && !f.setpoints_fresh(3.6));
    }

    #[test]
    fn a_quiet_link_holds_whatever_the_setpoints_and_recovers_with_a_heartbeat() {
        let mut f = Failsafe::new(FailsafeConfig::default());
        assert!(!f.link_quiet(100.0), "never heard: not lost");
        f.on_heartbeat(0.0);
        for t in [1.0, 2.0, 3.0] {
            f.on_setpoint(t);
            assert_eq!(f.update(t).0, FailsafeStage::Nominal, "t={t}");
        }
        f.on_setpoint(3.01);
        assert_eq!(
            f.update(3.01),
            (
                FailsafeStage::Hold(HoldReason::LinkQuiet),
                Some(FailsafeStage::Nominal)
            )
        );
        f.on_heartbeat(3.2);
        f.on_setpoint(3.2);
        assert_eq!(f.update(3.2).0, FailsafeStage::Nominal);
    }

    #[test]
    fn custom_timings_apply() {
        let mut f = Failsafe::new(FailsafeConfig {
            hover_after_s: 0.2,
            hold_after_s: 0.4,
            link_timeout_s: 1.0,
        });
        f.on_setpoint(0.0);
        assert_eq!(f.update(0.3).0, FailsafeStage::Hover);
        assert_eq!(
            f.update(0.41).0,
            FailsafeStage::Hold(HoldReason::SetpointsStopped)
        );
        assert_eq!(f.config().link_timeout_s, 1.0);
    }
}
