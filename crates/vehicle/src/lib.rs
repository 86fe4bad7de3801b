//! Scoutflow's vehicle models, selectable by name (SPEC.md "Vehicle"):
//!
//! - `basic`: the velocity equals the setpoint after one step.
//! - `approximate`: the velocity moves toward the setpoint by a response coefficient looked up by
//!   the size of the remaining difference (the paper's section 4.2.1 transition tables).
//! - `iris`: a planar PX4-like cascade (velocity loop to tilt, first-order attitude lag, tilt
//!   limit, drag) integrated at 1 kHz: the model evaluation runs on.
//!
//! Plus pose noise and the identification procedure that derives a response table from the
//! `iris` model's step responses.
//!
//! SKELETON: signatures fixed by the lead; bodies are filled in by the vehicle-model work.

use scoutflow_msg::{BodyVelocity, Pose2};

/// Velocity limits of the vehicle (SPEC.md defaults in [`Limits::default`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    /// Limit on |body x| and on |body y| velocity, each, metres per second (0.5).
    pub max_vel_xy_mps: f64,
    /// Limit on |yaw rate|, radians per second (0.5).
    pub max_yaw_rate_radps: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_vel_xy_mps: 0.5, max_yaw_rate_radps: 0.5 }
    }
}

impl Limits {
    /// Clamps a setpoint to the limits.
    pub fn clamp(&self, v: BodyVelocity) -> BodyVelocity {
        BodyVelocity::new(
            v.vx_mps.clamp(-self.max_vel_xy_mps, self.max_vel_xy_mps),
            v.vy_mps.clamp(-self.max_vel_xy_mps, self.max_vel_xy_mps),
            v.yaw_rate_radps.clamp(-self.max_yaw_rate_radps, self.max_yaw_rate_radps),
        )
    }
}

/// The true state of a simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VehicleState {
    /// True pose in the world frame.
    pub pose: Pose2,
    /// True velocity in the body frame.
    pub vel: BodyVelocity,
}

/// Which vehicle model, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Velocity equals the setpoint after one step.
    Basic,
    /// Response-table model of the paper's section 4.2.1.
    Approximate,
    /// PX4-like cascade, the evaluation model.
    Iris,
}
