//! Scoutflow's imitation learning data: what the learned local planners are taught from.
//!
//! - [`dataset`]: imitation data sets (DART, Laskey et al. 2017; DAgger, Ross et al. 2011).
//!   Random single rooms and starts, missions flown through the in-process runner
//!   (`scoutflow_runner::run_mission_with`) by an expert (the scripted search or transit, the
//!   lane search, or [`cover`]'s teacher) with noise on its actions, or by a learner with the
//!   expert labelling every step; the labels (action, target setpoint, goal); the parallel
//!   collection (rows in episode order whatever the thread count) and the `PREFIX.bin` +
//!   `PREFIX.json` format (docs/imitation.md).
//! - [`cover`]: the privileged coverage teacher of the DAgger rounds, a stateless boustrophedon
//!   that reads, through `scoutflow_runner::run_mission_watched`, the true pose and the true
//!   coverage or the belief, and goes round obstacles on a grid path.
//! - [`collect`]: one collection of any of the six kinds of data set, as `scoutflow collect`
//!   runs it (checked settings, the episodes drawn, flown and written).
//! - [`learner`]: the policy a DAgger round flies (an MLP weights JSON or an ONNX policy).

pub mod collect;
pub mod cover;
pub mod dataset;
pub mod learner;
