//! Local planners made of shipped policies: discovery in a folder, and planners for `run`/`eval`.

use std::path::{Path, PathBuf};

use scoutflow_eval::Contender;
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_map::RoomKind;
use scoutflow_policy::{OnnxLocalPolicy, Policy, PolicyKind};
use scoutflow_vehicle::Limits;

/// Every policy of `kind` in `dir` (by its sidecar), sorted by name. A policy that fails to load
/// is reported on stderr, naming the file and the reason, and left out.
pub fn discover(dir: &Path, kind: PolicyKind) -> Vec<Policy> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        eprintln!("warning: no policy folder {}", dir.display());
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "onnx"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        match Policy::load(&f) {
            Ok(p) if p.kind() == kind => out.push(p),
            Ok(_) => {}
            Err(e) => eprintln!("warning: policy refused: {e}"),
        }
    }
    out
}

/// A contender for case 1 or 2 made of one policy: a search policy searches its room kinds (the
/// scripted planner transits), a transit policy transits (the scripted planner searches).
pub fn contender(policy: Policy, limits: Limits) -> Contender {
    let name = policy.name().to_string();
    let kinds = policy.sidecar().room_kinds.clone();
    let is_search = policy.kind() == PolicyKind::Search;
    Contender {
        name,
        room_kinds: if is_search {
            kinds
        } else {
            vec![RoomKind::Empty, RoomKind::OneObstacle]
        },
        make: Box::new(move || {
            let onnx = OnnxLocalPolicy::new(policy.clone()).map_err(|e| e.to_string())?;
            Ok(if is_search {
                LocalPlanner::new(
                    limits,
                    Box::new(onnx),
                    Box::new(ScriptedTransit::new(limits)),
                )
            } else {
                LocalPlanner::new(
                    limits,
                    Box::new(ScriptedSearch::new(limits)),
                    Box::new(onnx),
                )
            })
        }),
    }
}

pub use scoutflow_launch::policies::planner;
