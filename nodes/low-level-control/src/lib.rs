//! The low-level control operator of Scoutflow (the paper's Low-Level Control module).
//!
//! It turns the local planner's velocity setpoints into commands for a vehicle backend and
//! passes the backend's pose and velocity back up. Backends: the simulator now (its command is
//! the body-frame velocity setpoint itself); a MAVLink autopilot in a later issue. Whatever the
//! backend, the operator enforces the limits and a failsafe: when setpoints stop arriving for
//! longer than `setpoint_timeout_s`, it commands a hover (zero velocity) and says so.

use scoutflow_msg::BodyVelocity;
use scoutflow_vehicle::Limits;

/// Configuration of the operator.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LowLevelConfig {
    /// Velocity limits enforced on every command.
    pub limits: Limits,
    /// Age after which the last setpoint is stale and a hover is commanded, seconds.
    pub setpoint_timeout_s: f64,
}

impl Default for LowLevelConfig {
    fn default() -> Self {
        Self {
            limits: Limits::default(),
            setpoint_timeout_s: 0.5,
        }
    }
}

/// What the operator commands the backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Body-frame velocity setpoint for the backend.
    pub setpoint: BodyVelocity,
    /// Whether this is the failsafe hover.
    pub failsafe: bool,
}

/// The low-level control operator: a plain state machine, no I/O.
#[derive(Debug, Clone)]
pub struct LowLevelControl {
    config: LowLevelConfig,
    last: Option<(f64, BodyVelocity)>,
    failsafe_events: u64,
    in_failsafe: bool,
}

impl LowLevelControl {
    /// The operator with this configuration.
    pub fn new(config: LowLevelConfig) -> Self {
        Self {
            config,
            last: None,
            failsafe_events: 0,
            in_failsafe: false,
        }
    }

    /// A setpoint from the local planner, received at `time_s`. Non-finite components read 0.
    pub fn on_setpoint(&mut self, time_s: f64, setpoint: BodyVelocity) {
        let f = |x: f64| if x.is_finite() { x } else { 0.0 };
        let sp = BodyVelocity::new(
            f(setpoint.vx_mps),
            f(setpoint.vy_mps),
            f(setpoint.yaw_rate_radps),
        );
        self.last = Some((time_s, self.config.limits.clamp(sp)));
    }

    /// The command to send the backend at `time_s`.
    pub fn command(&mut self, time_s: f64) -> Command {
        let fresh = self
            .last
            .filter(|(t, _)| time_s - t <= self.config.setpoint_timeout_s);
        match fresh {
            Some((_, sp)) => {
                self.in_failsafe = false;
                Command {
                    setpoint: sp,
                    failsafe: false,
                }
            }
            None => {
                if !self.in_failsafe {
                    self.failsafe_events += 1;
                    self.in_failsafe = true;
                }
                Command {
                    setpoint: BodyVelocity::default(),
                    failsafe: true,
                }
            }
        }
    }

    /// How many times the failsafe has engaged.
    pub fn failsafe_events(&self) -> u64 {
        self.failsafe_events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_fresh_setpoints_clamped() {
        let mut llc = LowLevelControl::new(LowLevelConfig::default());
        llc.on_setpoint(1.0, BodyVelocity::new(0.9, -0.2, f64::NAN));
        let c = llc.command(1.1);
        assert!(!c.failsafe);
        assert_eq!(c.setpoint, BodyVelocity::new(0.5, -0.2, 0.0));
    }

    #[test]
    fn hovers_when_setpoints_stop() {
        let mut llc = LowLevelControl::new(LowLevelConfig::default());
        assert!(llc.command(0.0).failsafe, "no setpoint yet: hover");
        llc.on_setpoint(1.0, BodyVelocity::new(0.3, 0.0, 0.0));
        assert!(!llc.command(1.5).failsafe);
        let c = llc.command(1.6);
        assert!(c.failsafe && c.setpoint == BodyVelocity::default());
        llc.command(1.7);
        assert_eq!(
            llc.failsafe_events(),
            2,
            "one event per engagement, not per tick"
        );
    }
}
