//! Scoutflow's policy runtime: learned policies as ONNX files, run by our own deterministic
//! evaluator (the same bits on every CPU) or, for a graph it does not support, by `tract-onnx`.
//!
//! A policy is a file pair `NAME.onnx` + `NAME.json` (the sidecar; `docs/policy-format.md`).
//! [`Policy::load`] refuses a pair whose files are missing, truncated, of the wrong shape, or
//! whose sidecar disagrees, with an error that names the file; [`Policy::act`] runs the
//! deterministic action (a recurrent policy carries a state: [`Policy::act_with_state`]).
//! [`OnnxLocalPolicy`] plugs a search or transit policy into the local
//! planner, [`OnnxGlobalPolicy`] picks the next room from a global policy's logits. [`build`]
//! is our own export pipeline: it writes ONNX from Rust. [`Policy::inference`] says which
//! engine runs a policy ([`Inference`]; docs/policy-format.md, "Deterministic inference").

pub mod build;
mod error;
mod exact;
pub mod golden;
mod graph_check;
mod planners;
mod runtime;
pub mod sidecar;

pub use error::PolicyError;
pub use exact::Inference;
pub use planners::{OnnxGlobalPolicy, OnnxLocalPolicy, masked_argmax};
pub use runtime::{Policy, sha256_hex, sidecar_path};
pub use sidecar::{PolicyKind, Sidecar, StateSpec};
