//! Why a policy file pair was refused, or why one inference failed.

use std::path::PathBuf;

/// Everything that can go wrong loading or running a policy. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The ONNX file does not exist (or could not be opened).
    #[error("policy file {} is missing or unreadable: {source}", .path.display())]
    MissingOnnx {
        /// The ONNX file asked for.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The JSON sidecar next to the ONNX file does not exist (or could not be opened).
    #[error(
        "policy sidecar {} is missing or unreadable (every policy ONNX file needs a JSON sidecar of the same name): {source}",
        .path.display()
    )]
    MissingSidecar {
        /// The sidecar path looked for.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The ONNX file is truncated, garbage, or a model tract cannot run.
    #[error("policy file {} is not a usable ONNX model: {reason}", .path.display())]
    BadOnnx {
        /// The ONNX file.
        path: PathBuf,
        /// What the decoder or tract said.
        reason: String,
    },
    /// The sidecar is not valid JSON or one of its fields is wrong.
    #[error("policy sidecar {}: field `{field}` {reason}", .path.display())]
    InvalidSidecar {
        /// The sidecar file.
        path: PathBuf,
        /// The offending field, as a path (`output.size`, `observation[1].count`, `(json)`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The ONNX file's sha256 differs from the one its sidecar records.
    #[error("policy file {} has sha256 {actual} but its sidecar records {expected}", .path.display())]
    ShaMismatch {
        /// The ONNX file.
        path: PathBuf,
        /// The sidecar's `sha256`.
        expected: String,
        /// The file's actual digest.
        actual: String,
    },
    /// A graph input or output has another name, type or shape than the sidecar says.
    #[error("policy file {}: {what} is {got}, expected {expected}", .path.display())]
    ShapeMismatch {
        /// The ONNX file.
        path: PathBuf,
        /// Which tensor or property (`input`, `output`, `input count`, ...).
        what: String,
        /// What the sidecar (or SPEC.md) requires.
        expected: String,
        /// What the graph has.
        got: String,
    },
    /// `act` was given an observation of the wrong length.
    #[error("policy {}: observation has {got} values, expected {expected}", .path.display())]
    ObservationLength {
        /// The ONNX file of the policy.
        path: PathBuf,
        /// Values expected (batch times the input size).
        expected: usize,
        /// Values received.
        got: usize,
    },
    /// A recurrent policy was given a state of the wrong length.
    #[error("policy {}: state has {got} values, expected {expected}", .path.display())]
    StateLength {
        /// The ONNX file of the policy.
        path: PathBuf,
        /// Values expected (batch times the state size; 0 for a stateless policy).
        expected: usize,
        /// Values received.
        got: usize,
    },
    /// A recurrent policy's next state holds a NaN or an infinity.
    #[error("policy {}: state output value {index} is not finite ({value})", .path.display())]
    NonFiniteState {
        /// The ONNX file of the policy.
        path: PathBuf,
        /// Flat index of the first bad value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// The graph produced a NaN or an infinity.
    #[error("policy {}: output value {index} is not finite ({value})", .path.display())]
    NonFiniteOutput {
        /// The ONNX file of the policy.
        path: PathBuf,
        /// Flat index of the first bad value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// The graph holds an operator (or a form of one) that the exact inference path does not
    /// support, and that path was required (`Policy::load_with(path, Inference::Exact)`).
    #[error("policy file {}: the deterministic inference path cannot run op {op}: {reason}", .path.display())]
    NotExact {
        /// The ONNX file.
        path: PathBuf,
        /// The operator type (`(graph)` for a property of the whole graph).
        op: String,
        /// Which node, and what about it is not supported.
        reason: String,
    },
    /// tract (or the exact path) failed while running the plan.
    #[error("policy {}: inference failed: {reason}", .path.display())]
    Inference {
        /// The ONNX file of the policy.
        path: PathBuf,
        /// What tract (or the exact path) said.
        reason: String,
    },
}
