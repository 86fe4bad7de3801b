//! The link's configuration, as a graph file's `config:` block gives it, and its check.

use crate::failsafe::FailsafeConfig;
use crate::frames::WorldAnchor;
use scoutflow_vehicle::Limits;
use serde::{Deserialize, Serialize};

/// Configuration of the link's protocol.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkConfig {
    /// Our MAVLink system id (a companion computer shares its vehicle's, usually 1).
    pub system_id: u8,
    /// Our MAVLink component id (191: MAV_COMP_ID_ONBOARD_COMPUTER).
    pub component_id: u8,
    /// The autopilot's system id; `None` takes the first autopilot heard.
    pub target_system: Option<u8>,
    /// Failsafe timings.
    pub failsafe: FailsafeConfig,
    /// Period of the setpoint stream when no new setpoint comes sooner, seconds (the local
    /// planner's 0.1 s).
    pub setpoint_period_s: f64,
    /// Period of our heartbeat, seconds.
    pub heartbeat_period_s: f64,
    /// How long setpoints stream before OFFBOARD is requested (PX4 wants > 2 Hz first), seconds.
    pub prestream_s: f64,
    /// Wait for a COMMAND_ACK before resending, seconds.
    pub command_timeout_s: f64,
    /// Attempts at arming and at OFFBOARD before giving up (hold is retried for ever).
    pub command_attempts: u32,
    /// How long after an accepted request the autopilot's heartbeat may take to show it, seconds.
    pub confirm_timeout_s: f64,
    /// Where the autopilot's local frame lies in the world.
    pub anchor: WorldAnchor,
    /// Limits every setpoint is clamped to (the low-level-control operator's).
    pub limits: Limits,
    /// Height to hold with a vertical-speed term while flying (`None`: zero vertical speed),
    /// metres above the local origin.
    pub hold_altitude_m: Option<f64>,
    /// After a setpoint-loss hold, fly again when setpoints come back.
    pub resume_after_failsafe: bool,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            system_id: 1,
            component_id: 191,
            target_system: None,
            failsafe: FailsafeConfig::default(),
            setpoint_period_s: 0.1,
            heartbeat_period_s: 1.0,
            prestream_s: 1.0,
            command_timeout_s: 0.5,
            command_attempts: 5,
            confirm_timeout_s: 3.0,
            anchor: WorldAnchor::default(),
            limits: Limits::default(),
            hold_altitude_m: None,
            resume_after_failsafe: true,
        }
    }
}

/// A [`LinkConfig`] that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A time is not a positive finite number of seconds (`prestream_s` may be 0).
    #[error("MAVLink config: {name} = {value} must be a positive number of seconds")]
    BadTime {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The setpoint stream would be slower than the 2 Hz PX4 requires to stay in OFFBOARD.
    #[error("MAVLink config: setpoint_period_s = {0} is over 0.5 s; PX4 needs more than 2 Hz")]
    StreamTooSlow(f64),
    /// Hold would be requested before the hover.
    #[error(
        "MAVLink config: failsafe.hold_after_s = {hold} must be more than failsafe.hover_after_s = {hover}"
    )]
    HoldBeforeHover {
        /// `hover_after_s`.
        hover: f64,
        /// `hold_after_s`.
        hold: f64,
    },
    /// No attempt at all.
    #[error("MAVLink config: command_attempts must be at least 1")]
    NoAttempts,
    /// The hold altitude is not a finite number.
    #[error("MAVLink config: hold_altitude_m = {0} is not a finite number")]
    BadAltitude(f64),
}

impl LinkConfig {
    /// Checks that the configuration can work.
    pub fn check(&self) -> Result<(), ConfigError> {
        let f = &self.failsafe;
        for (name, value) in [
            ("setpoint_period_s", self.setpoint_period_s),
            ("heartbeat_period_s", self.heartbeat_period_s),
            ("command_timeout_s", self.command_timeout_s),
            ("confirm_timeout_s", self.confirm_timeout_s),
            ("failsafe.hover_after_s", f.hover_after_s),
            ("failsafe.hold_after_s", f.hold_after_s),
            ("failsafe.link_timeout_s", f.link_timeout_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::BadTime { name, value });
            }
        }
        if !(self.prestream_s.is_finite() && self.prestream_s >= 0.0) {
            return Err(ConfigError::BadTime {
                name: "prestream_s",
                value: self.prestream_s,
            });
        }
        if self.setpoint_period_s > 0.5 {
            return Err(ConfigError::StreamTooSlow(self.setpoint_period_s));
        }
        if f.hold_after_s <= f.hover_after_s {
            return Err(ConfigError::HoldBeforeHover {
                hover: f.hover_after_s,
                hold: f.hold_after_s,
            });
        }
        if self.command_attempts == 0 {
            return Err(ConfigError::NoAttempts);
        }
        if let Some(h) = self.hold_altitude_m
            && !h.is_finite()
        {
            return Err(ConfigError::BadAltitude(h));
        }
        Ok(())
    }
}
