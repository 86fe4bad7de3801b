//! Reading a graph file: text to the raw form to a validated [`Graph`].

use std::path::{Path, PathBuf};

use crate::error::{GraphError, GraphProblem};
use crate::model::{ClockMode, Graph, PoseKind};
use crate::raw::RawGraph;
use crate::validate;

/// Values that replace the file's before validation (the launcher's command-line flags). Each
/// `None` keeps the file's value. A problem with an overridden value has no line and says it
/// came from the overrides.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Replaces `mission`.
    pub mission: Option<String>,
    /// Replaces `world.map`; relative to the current directory, not the graph's folder.
    pub map: Option<PathBuf>,
    /// Replaces `world.seed`.
    pub seed: Option<u64>,
    /// Replaces `world.pose`.
    pub pose: Option<PoseKind>,
    /// Replaces `network.listen`.
    pub listen: Option<String>,
    /// Replaces `clock.mode`.
    pub clock_mode: Option<ClockMode>,
    /// Replaces `world.time_limit_s`.
    pub time_limit_s: Option<f64>,
    /// Replaces `fleet.vehicles` (a fleet graph only).
    pub vehicles: Option<u32>,
}

/// Read and validate the graph file at `path` (and the map it names). Every problem is
/// reported, each with the file and, where known, the line.
pub fn load_graph(path: &Path, overrides: &Overrides) -> Result<Graph, GraphError> {
    match std::fs::read_to_string(path) {
        Ok(text) => parse_graph(&text, path, overrides),
        Err(e) => Err(GraphError {
            file: path.display().to_string(),
            problems: vec![GraphProblem::new(
                None,
                format!("cannot read the graph file: {e}"),
            )],
        }),
    }
}

/// Parse and validate the YAML `text` of a graph. `path` names it in messages, and its parent
/// folder is the base of the relative paths in it (`world.map`, `path:`, config files).
pub fn parse_graph(text: &str, path: &Path, overrides: &Overrides) -> Result<Graph, GraphError> {
    let file = path.display().to_string();
    let raw: RawGraph = match serde_yaml_ng::from_str(text) {
        Ok(raw) => raw,
        Err(e) => {
            return Err(GraphError {
                file,
                problems: vec![yaml_problem(&e)],
            });
        }
    };
    validate::build(raw, text, path, overrides).map_err(|problems| GraphError { file, problems })
}

/// A syntax, type or unknown-field error from serde, at its line.
fn yaml_problem(e: &serde_yaml_ng::Error) -> GraphProblem {
    let mut message = e.to_string();
    let line = e.location().map(|loc| {
        let position = format!(" at line {} column {}", loc.line(), loc.column());
        message = message.replacen(&position, "", 1);
        loc.line()
    });
    if message.is_empty() {
        message = "not a valid graph file".to_string();
    }
    GraphProblem::new(line.filter(|&l| l > 0), message)
}
