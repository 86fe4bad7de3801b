//! Local planners made of shipped policies: discovery in a folder, and planners for `run`/`eval`.

use std::path::{Path, PathBuf};

use anyhow::Context;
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

/// The local planner for `run`: scripted, with the given search policies for the room kinds
/// their sidecars name and the given transit policy. Any policy that fails to load stops here
/// with its reason: no mission starts with a refused policy.
pub fn planner(
    search: &[PathBuf],
    transit: Option<&Path>,
    limits: Limits,
) -> anyhow::Result<(LocalPlanner, String)> {
    let mut names = Vec::new();
    let transit_policy: Box<dyn scoutflow_local_planner::LocalPolicy> = match transit {
        Some(p) => {
            let onnx = OnnxLocalPolicy::load(p)
                .with_context(|| format!("transit policy {}", p.display()))?;
            anyhow::ensure!(
                onnx.policy().kind() == PolicyKind::Transit,
                "{} is not a transit policy",
                p.display()
            );
            names.push(onnx.policy().name().to_string());
            Box::new(onnx)
        }
        None => Box::new(ScriptedTransit::new(limits)),
    };
    let mut lp = LocalPlanner::new(
        limits,
        Box::new(ScriptedSearch::new(limits)),
        transit_policy,
    );
    for p in search {
        let policy = Policy::load(p).with_context(|| format!("search policy {}", p.display()))?;
        anyhow::ensure!(
            policy.kind() == PolicyKind::Search,
            "{} is not a search policy",
            p.display()
        );
        names.push(policy.name().to_string());
        for kind in policy.sidecar().room_kinds.clone() {
            lp.set_search_policy(kind, Box::new(OnnxLocalPolicy::new(policy.clone())?));
        }
    }
    let name = if names.is_empty() {
        "scripted".to_string()
    } else {
        names.join("+")
    };
    Ok((lp, name))
}
