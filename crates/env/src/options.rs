//! Configuration of the local environments.

use std::str::FromStr;

use scoutflow_vehicle::{Limits, ModelKind, PoseNoise};
use scoutflow_world::WorldConfig;

use crate::EnvError;

/// How the search env makes a room at each reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoomGen {
    /// Zero or one obstacle, 50/50.
    #[default]
    General,
    /// Never an obstacle.
    Empty,
    /// Always one obstacle.
    OneObstacle,
}

impl RoomGen {
    /// The name used in options (`general`, `empty`, `one-obstacle`).
    pub fn name(self) -> &'static str {
        match self {
            RoomGen::General => "general",
            RoomGen::Empty => "empty",
            RoomGen::OneObstacle => "one-obstacle",
        }
    }
}

impl FromStr for RoomGen {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "general" => Ok(RoomGen::General),
            "empty" => Ok(RoomGen::Empty),
            "one-obstacle" => Ok(RoomGen::OneObstacle),
            other => Err(EnvError::BadConfig(format!(
                "unknown room_gen {other:?}; choose general, empty or one-obstacle"
            ))),
        }
    }
}

/// Options shared by the search and transit envs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalOptions {
    /// Vehicle model.
    pub model: ModelKind,
    /// Whether pose estimates carry the SPEC.md noise.
    pub noisy: bool,
    /// Camera footprint radius, metres (SPEC.md default 1.0).
    pub view_radius_m: f64,
    /// Steps (0.1 s each) before truncation (default 1800).
    pub max_steps: u32,
    /// Velocity limits.
    pub limits: Limits,
}

impl Default for LocalOptions {
    fn default() -> Self {
        Self {
            model: ModelKind::Basic,
            noisy: false,
            view_radius_m: 1.0,
            max_steps: 1800,
            limits: Limits::default(),
        }
    }
}

impl LocalOptions {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(self.view_radius_m.is_finite()
            && self.view_radius_m > 0.0
            && self.view_radius_m <= 15.0)
        {
            return Err(EnvError::BadConfig(format!(
                "view_radius must be in (0, 15] m, got {}",
                self.view_radius_m
            )));
        }
        if self.max_steps == 0 {
            return Err(EnvError::BadConfig("max_steps must be at least 1".into()));
        }
        Ok(())
    }

    /// The pose noise these options ask for.
    pub fn noise(&self) -> PoseNoise {
        PoseNoise::when(self.noisy)
    }

    /// The world model settings (SPEC.md defaults but the view radius).
    pub fn world(&self) -> WorldConfig {
        WorldConfig {
            view_radius_m: self.view_radius_m,
            ..WorldConfig::default()
        }
    }
}

/// Configuration of [`crate::SearchEnv`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SearchConfig {
    /// Model, noise, view radius, step limit.
    pub local: LocalOptions,
    /// Which rooms are generated.
    pub room_gen: RoomGen,
    /// Random room sides, 4 to 10 m on the 0.5 m grid (else 10 m x 10 m).
    pub random_size: bool,
    /// Random obstacle shape (box of random size and yaw, or a random convex polygon) and place
    /// (else the centred 2 m x 2 m box of maps/case1-one-obstacle.yaml).
    pub random_shapes: bool,
}

/// Configuration of [`crate::TransitEnv`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransitConfig {
    /// Model, noise, view radius, step limit.
    pub local: LocalOptions,
    /// The map file; `None` is `maps/case2-transit.yaml` (built into the crate).
    pub map_path: Option<std::path::PathBuf>,
}

/// The text of `maps/case2-transit.yaml`, the transit env's default map.
pub const CASE2_TRANSIT_YAML: &str = include_str!("../../../maps/case2-transit.yaml");
