//! The link's configuration, as a graph file's `config.mavlink` block gives it, and its check.

use crate::failsafe::FailsafeConfig;
use crate::frames::WorldAnchor;
use crate::px4::Px4Mode;
use scoutflow_vehicle::Limits;
use serde::{Deserialize, Serialize};

/// The height held when the configuration names none (the default), metres above the
/// autopilot's local origin.
pub const DEFAULT_HOLD_ALTITUDE_M: f64 = 1.5;
/// The lowest hold altitude accepted, metres (lower is ground effect, or the ground).
pub const MIN_HOLD_ALTITUDE_M: f64 = 0.3;
/// The highest hold altitude accepted, metres.
pub const MAX_HOLD_ALTITUDE_M: f64 = 120.0;

/// A flight mode in which an airborne, armed vehicle may be taken over (switched to OFFBOARD).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TakeoverMode {
    /// PX4 AUTO.LOITER ("Hold", QGroundControl's name; "loiter" is accepted too).
    #[serde(alias = "loiter")]
    Hold,
    /// PX4 POSCTL ("Position").
    Position,
    /// PX4 ALTCTL ("Altitude").
    Altitude,
    /// PX4 OFFBOARD already (another offboard program was flying it).
    Offboard,
}

impl TakeoverMode {
    /// Whether a PX4 mode is this one.
    pub fn matches(self, mode: Px4Mode) -> bool {
        match self {
            Self::Hold => mode.is_hold(),
            Self::Position => mode.main == crate::px4::MAIN_POSCTL,
            Self::Altitude => mode.main == crate::px4::MAIN_ALTCTL,
            Self::Offboard => mode.is_offboard(),
        }
    }

    /// Its name in a configuration.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Position => "position",
            Self::Altitude => "altitude",
            Self::Offboard => "offboard",
        }
    }
}

/// What the height is held on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightReference {
    /// The height above the floor from the autopilot's downward rangefinder (DISTANCE_SENSOR
    /// facing down) while it reports one, else the autopilot's height estimate: the floor's
    /// level in the estimate's frame is learned from the rangefinder, so that a drifting
    /// estimate no longer carries the vehicle to the floor or the ceiling.
    #[default]
    Auto,
    /// The autopilot's height estimate only (above its local origin).
    Estimate,
}

impl HeightReference {
    /// Its name in a configuration.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Estimate => "estimate",
        }
    }
}

fn default_takeover_modes() -> Vec<TakeoverMode> {
    vec![TakeoverMode::Hold, TakeoverMode::Position]
}

/// Configuration of the link's protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Attempts at each request (OFFBOARD, arming, take-off) before giving up (hold is retried
    /// for ever).
    pub command_attempts: u32,
    /// How long after an accepted request the autopilot's heartbeat may take to show it, seconds.
    pub confirm_timeout_s: f64,
    /// Where the autopilot's local frame lies in the world.
    pub anchor: WorldAnchor,
    /// Limits every setpoint is clamped to (the low-level-control operator's).
    pub limits: Limits,
    /// The height flown, metres above the floor (the autopilot's downward rangefinder, with
    /// `height_reference: auto`) or above the autopilot's local origin (where its estimator
    /// started, normally the take-off point): sent as the position-z target of every setpoint.
    pub hold_altitude_m: f64,
    /// What the height is held on.
    pub height_reference: HeightReference,
    /// The fastest the height target moves from the height at take-over to `hold_altitude_m`,
    /// metres per second.
    pub vertical_speed_mps: f64,
    /// The modes in which an airborne, armed vehicle may be taken over.
    pub takeover_modes: Vec<TakeoverMode>,
    /// Whether a vehicle on the ground may be armed and taken off (PX4's own take-off,
    /// MAV_CMD_NAV_TAKEOFF, to `hold_altitude_m`) before OFFBOARD. Off: a vehicle on the ground
    /// is refused and never armed.
    pub takeoff: bool,
    /// How long the take-off may take from its acceptance to the hold altitude, seconds.
    pub takeoff_timeout_s: f64,
    /// After a setpoint-loss hold, fly again when setpoints come back (never after a lost link,
    /// an autopilot reboot or a pilot's take-over).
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
            hold_altitude_m: DEFAULT_HOLD_ALTITUDE_M,
            height_reference: HeightReference::Auto,
            vertical_speed_mps: 0.5,
            takeover_modes: default_takeover_modes(),
            takeoff: false,
            takeoff_timeout_s: 30.0,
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
    /// The hold altitude is not a finite number in range.
    #[error(
        "MAVLink config: hold_altitude_m = {0} must be a height from {MIN_HOLD_ALTITUDE_M} to {MAX_HOLD_ALTITUDE_M} m (above the floor or the autopilot's local origin)"
    )]
    BadAltitude(f64),
    /// The vertical speed is not a positive finite number.
    #[error("MAVLink config: vertical_speed_mps = {0} must be a positive speed (at most 3 m/s)")]
    BadVerticalSpeed(f64),
    /// A setpoint limit is not a positive finite number.
    #[error("MAVLink config: limits.{name} = {value} must be a positive number")]
    BadLimit {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

impl ConfigError {
    /// The field at fault, as a configuration names it (`failsafe.hold_after_s`).
    pub fn field(&self) -> &'static str {
        match self {
            Self::BadTime { name, .. } => name,
            Self::StreamTooSlow(_) => "setpoint_period_s",
            Self::HoldBeforeHover { .. } => "failsafe.hold_after_s",
            Self::NoAttempts => "command_attempts",
            Self::BadAltitude(_) => "hold_altitude_m",
            Self::BadVerticalSpeed(_) => "vertical_speed_mps",
            Self::BadLimit { .. } => "limits",
        }
    }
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
            ("takeoff_timeout_s", self.takeoff_timeout_s),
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
        let h = self.hold_altitude_m;
        if !(h.is_finite() && (MIN_HOLD_ALTITUDE_M..=MAX_HOLD_ALTITUDE_M).contains(&h)) {
            return Err(ConfigError::BadAltitude(h));
        }
        let v = self.vertical_speed_mps;
        if !(v.is_finite() && v > 0.0 && v <= 3.0) {
            return Err(ConfigError::BadVerticalSpeed(v));
        }
        for (name, value) in [
            ("max_vel_xy_mps", self.limits.max_vel_xy_mps),
            ("max_yaw_rate_radps", self.limits.max_yaw_rate_radps),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::BadLimit { name, value });
            }
        }
        Ok(())
    }

    /// Whether an airborne, armed vehicle in `mode` may be taken over.
    pub fn may_take_over(&self, mode: Px4Mode) -> bool {
        self.takeover_modes.iter().any(|m| m.matches(mode))
    }

    /// The modes that may be taken over, by name (`hold, position`).
    pub fn takeover_mode_names(&self) -> String {
        if self.takeover_modes.is_empty() {
            return "none".to_string();
        }
        self.takeover_modes
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", ")
    }
}
