//! Scoutflow's learning environments, with Gymnasium semantics.
//!
//! - [`SearchEnv`] (observation 47): search one generated room; +10 per newly explored cell of
//!   true coverage, -500 and terminated on a collision, terminated when every explorable cell is
//!   explored, truncated at `max_steps`.
//! - [`TransitEnv`] (observation 48): follow the transit sub-map of a multi-room map from a random
//!   room to a random other room; +10 per transit cell consumed, -500 on a collision, terminated
//!   on arrival.
//! - [`GlobalEnv`]: the paper's global MDP over rooms (the six connected four-room graphs, or the
//!   N-room graph of a map with action masks); rewards +1 / -1 / -0.1 or distance-aware.
//! - [`VecEnv`]: N copies stepped at once into caller-owned buffers, auto-resetting finished
//!   copies (Stable-Baselines3 convention).
//!
//! One env step is 0.1 s, the local-planner step: two 0.05 s ticks of the simulator and the map
//! manager, exactly as `scoutflow_runner::run_mission` runs them, with the same operators
//! ([`scoutflow_simulator::Simulator`], [`scoutflow_map_manager::MapManager`],
//! [`scoutflow_local_planner::apply_action`]). The action given to a local env is three numbers
//! in [-0.25, 0.25] (clipped by `apply_action`). Same seed, same episode.

mod any;
mod global;
mod graphs;
mod local;
mod options;
mod roomgen;
mod search;
mod transit;
mod vec;

#[cfg(test)]
mod tests;

pub use any::AnyEnv;
pub use global::{GlobalConfig, GlobalEnv, LocationEncoding, MAX_GLOBAL_ROOMS, MoveCost};
pub use graphs::{FOUR_ROOM_GRAPHS, four_room_adjacency, upper_triangle_len};
pub use options::{CASE2_TRANSIT_YAML, LocalOptions, RoomGen, SearchConfig, TransitConfig};
pub use roomgen::{START_CLEARANCE_M, generate_room, sample_start};
pub use search::{STEP_S, SearchEnv};
pub use transit::TransitEnv;
pub use vec::VecEnv;

/// Reward per newly explored (search) or consumed (transit) cell.
pub const CELL_REWARD: f32 = 10.0;
/// Reward of a collision (the episode terminates).
pub const COLLISION_REWARD: f32 = -500.0;

/// What one step reports beside the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Steps taken in this episode, this one included.
    pub steps: u32,
    /// Simulated time of the episode, seconds (0 for the global env).
    pub time_s: f64,
    /// Cells rewarded this step: newly explored true cells (search), transit cells consumed
    /// (transit), rooms newly searched (global).
    pub new_cells: u32,
    /// Whether the vehicle collided this step.
    pub collision: bool,
    /// Whether the episode's goal was reached: every cell explored, the target room reached,
    /// every room searched.
    pub success: bool,
    /// Progress in [0, 1]: true area fraction (search), fraction of transit cells consumed
    /// (transit), fraction of rooms searched (global).
    pub progress: f64,
}

/// The outcome of one step (Gymnasium's `reward, terminated, truncated, info`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepOut {
    /// Reward of the step.
    pub reward: f32,
    /// The episode ended in a terminal state (collision, goal reached).
    pub terminated: bool,
    /// The episode was cut at the step limit.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// Why an environment refused a call.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// The action has the wrong length or value.
    #[error("bad action: {0}")]
    BadAction(String),
    /// A buffer has the wrong length.
    #[error("{what} has {got} values, expected {expected}")]
    BadBuffer {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length needed.
        expected: usize,
    },
    /// `step` was called before `reset` or after the episode ended.
    #[error("the episode has ended (or never began): call reset first")]
    NeedsReset,
    /// A configuration value is out of range.
    #[error("bad configuration: {0}")]
    BadConfig(String),
    /// A map could not be loaded or generated.
    #[error("map: {0}")]
    Map(String),
    /// No episode could be set up (no clear start pose, no transit path).
    #[error("cannot start an episode: {0}")]
    NoEpisode(String),
}

/// An environment with Gymnasium semantics, writing into caller-owned buffers.
pub trait Env {
    /// Length of the observation vector.
    fn obs_len(&self) -> usize;
    /// Length of the action vector (3 for local envs; 1, a room index, for the global env).
    fn action_len(&self) -> usize;
    /// Number of discrete actions (rooms) of a discrete env, 0 for a continuous one.
    fn discrete_actions(&self) -> usize {
        0
    }
    /// Starts an episode; `Some(seed)` reseeds, `None` goes on with the env's own generator.
    fn reset_into(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError>;
    /// Takes one step.
    fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOut, EnvError>;
    /// Steps several envs of this type, one action and one observation buffer each: the same
    /// results as [`Env::step_into`] on each in turn. [`VecEnv`] steps its copies two at a
    /// time through it; [`SearchEnv`] overrides it to step its copies' vehicle models together
    /// (the iris model's substeps interleave: `cargo bench -p scoutflow-env --bench step`).
    fn step_many_into(
        envs: &mut [&mut Self],
        actions: &[&[f32]],
        obs: &mut [&mut [f32]],
    ) -> Vec<Result<StepOut, EnvError>>
    where
        Self: Sized,
    {
        step_each(envs, actions, obs)
    }
    /// The observation now.
    fn observation(&self) -> &[f32];
    /// Which discrete actions are useful now (all true for continuous envs).
    fn action_mask_into(&self, mask: &mut [bool]) {
        mask.fill(true);
    }
    /// [`Env::reset_into`] returning a fresh vector.
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>, EnvError> {
        let mut obs = vec![0.0; self.obs_len()];
        self.reset_into(seed, &mut obs)?;
        Ok(obs)
    }
    /// [`Env::step_into`] keeping the observation inside (read it with [`Env::observation`]).
    fn step(&mut self, action: &[f32]) -> Result<StepOut, EnvError> {
        let mut obs = vec![0.0; self.obs_len()];
        self.step_into(action, &mut obs)
    }
}

/// [`Env::step_into`] on each env in turn: what [`Env::step_many_into`] does unless an env
/// overrides it, and what an override falls back to.
pub(crate) fn step_each<E: Env + ?Sized>(
    envs: &mut [&mut E],
    actions: &[&[f32]],
    obs: &mut [&mut [f32]],
) -> Vec<Result<StepOut, EnvError>> {
    envs.iter_mut()
        .zip(actions)
        .zip(obs.iter_mut())
        .map(|((env, action), o)| env.step_into(action, o))
        .collect()
}

pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), EnvError> {
    if got == expected {
        Ok(())
    } else {
        Err(EnvError::BadBuffer {
            what,
            got,
            expected,
        })
    }
}
