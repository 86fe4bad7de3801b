//! Local planners made of shipped policies, for `run`, `eval` and the local-planner node.

use std::path::{Path, PathBuf};

use anyhow::Context;
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_policy::{OnnxLocalPolicy, Policy, PolicyKind};
use scoutflow_vehicle::Limits;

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
