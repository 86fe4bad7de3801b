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
//! The models are one enum, [`VehicleModel`], stepped at the local planner's rate (0.1 s) with
//! [`VehicleModel::step`]. Equations, parameters and the interpretation choices are written up in
//! `docs/vehicle-models.md`.

mod approximate;
mod error;
pub mod identify;
mod iris;
mod kinematics;
mod model;
mod noise;
pub mod speed;
mod table;

pub use approximate::{ApproximateModel, TABLE_STEP_S};
pub use error::VehicleError;
pub use iris::{IrisModel, IrisParams};
pub use kinematics::integrate_pose;
pub use model::VehicleModel;
pub use noise::PoseNoise;
pub use speed::top_ground_speed_mps;
pub use table::{ResponseTable, TableRow};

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
        Self {
            max_vel_xy_mps: 0.5,
            max_yaw_rate_radps: 0.5,
        }
    }
}

impl Limits {
    /// Clamps a setpoint to the limits.
    pub fn clamp(&self, v: BodyVelocity) -> BodyVelocity {
        BodyVelocity::new(
            v.vx_mps.clamp(-self.max_vel_xy_mps, self.max_vel_xy_mps),
            v.vy_mps.clamp(-self.max_vel_xy_mps, self.max_vel_xy_mps),
            v.yaw_rate_radps
                .clamp(-self.max_yaw_rate_radps, self.max_yaw_rate_radps),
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

impl ModelKind {
    /// Every model kind, in the order `basic`, `approximate`, `iris`.
    pub const ALL: [ModelKind; 3] = [ModelKind::Basic, ModelKind::Approximate, ModelKind::Iris];

    /// The model's name as used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Basic => "basic",
            ModelKind::Approximate => "approximate",
            ModelKind::Iris => "iris",
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ModelKind {
    type Err = VehicleError;

    /// Parses `basic`, `approximate` or `iris` (ASCII case and surrounding blanks ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let wanted = s.trim();
        ModelKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(wanted))
            .ok_or_else(|| VehicleError::UnknownModel(s.to_string()))
    }
}

#[cfg(test)]
mod kind_tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for kind in ModelKind::ALL {
            assert_eq!(kind.to_string().parse::<ModelKind>().unwrap(), kind);
        }
        assert_eq!(" Iris ".parse::<ModelKind>().unwrap(), ModelKind::Iris);
    }

    #[test]
    fn unknown_name_lists_the_valid_ones() {
        let err = "gazebo".parse::<ModelKind>().unwrap_err().to_string();
        assert!(err.contains("gazebo"), "{err}");
        for name in ["basic", "approximate", "iris"] {
            assert!(err.contains(name), "{err}");
        }
    }

    #[test]
    fn serde_names_match_display() {
        for kind in ModelKind::ALL {
            assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{kind}\""));
        }
    }
}
