//! Removing what a vehicle's iceoryx2 domain leaves behind, so a launcher leaves no files in
//! `/dev/shm` (or under iceoryx2's root path) after its nodes exit or are killed.
//!
//! First the iceoryx2 way: every node of the domain that is dead (its process is gone) has its
//! stale resources removed by iceoryx2 itself (`DeadNodeView::try_remove_stale_resources`). Then,
//! only when no node of the domain is alive, any file still carrying the domain's prefix is
//! deleted.

use std::path::{Path as StdPath, PathBuf};

use iceoryx2::prelude::*;

use crate::onboard::{OnboardError, VehicleScope};

/// What [`clean_domain`] found and did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources iceoryx2 removed.
    pub dead_nodes_removed: usize,
    /// Nodes still alive (nothing of theirs was touched).
    pub alive_nodes: usize,
    /// Nodes that could not be inspected or cleaned (permissions, another cleaner).
    pub failed_nodes: usize,
    /// Files with the domain's prefix deleted afterwards.
    pub files_removed: Vec<PathBuf>,
}

/// Why cleanup failed.
#[derive(Debug, thiserror::Error)]
pub enum CleanupError {
    /// The scope's configuration could not be made.
    #[error(transparent)]
    Scope(#[from] OnboardError),
    /// The node list could not be read.
    #[error("cannot list iceoryx2 nodes: {0}")]
    List(String),
    /// A leftover file could not be removed.
    #[error("cannot remove {path}: {source}")]
    Remove {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// The directories where iceoryx2 puts files of a domain, with how deep to look: `/dev/shm`
/// and `/tmp` themselves, and the configured root path (`/tmp/iceoryx2/`) with its subfolders.
fn domain_dirs(config: &Config) -> Vec<(PathBuf, usize)> {
    let root = String::from_utf8_lossy(config.global.root_path().as_bytes()).to_string();
    let mut dirs = vec![(PathBuf::from("/dev/shm"), 0), (PathBuf::from("/tmp"), 0)];
    if !root.is_empty() {
        dirs.push((PathBuf::from(root), 3));
    }
    dirs
}

fn collect_prefixed(dir: &StdPath, prefix: &str, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if entry.file_name().to_string_lossy().starts_with(prefix) {
            out.push(path);
        } else if is_dir && depth > 0 {
            collect_prefixed(&path, prefix, depth - 1, out);
        }
    }
}

/// Files and directories that still carry the scope's prefix.
pub fn leftover_files(scope: &VehicleScope) -> Result<Vec<PathBuf>, CleanupError> {
    let config = scope.config()?;
    let prefix = scope.file_prefix();
    let mut out = Vec::new();
    for (dir, depth) in domain_dirs(&config) {
        collect_prefixed(&dir, &prefix, depth, &mut out);
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// Cleans the scope's iceoryx2 domain: removes the resources of dead nodes, and when no node is
/// alive, every file left with the domain's prefix. Safe to call while nodes run (alive nodes
/// are left alone) and when nothing is there.
pub fn clean_domain(scope: &VehicleScope) -> Result<CleanupReport, CleanupError> {
    let config = scope.config()?;
    let mut report = CleanupReport::default();
    Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => report.alive_nodes += 1,
            NodeState::Dead(view) => match view.try_remove_stale_resources() {
                Ok(()) => report.dead_nodes_removed += 1,
                Err(e) => {
                    tracing::warn!(error = %e, "could not remove a dead iceoryx2 node");
                    report.failed_nodes += 1;
                }
            },
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => report.failed_nodes += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(|e| CleanupError::List(format!("{e:?}")))?;
    if report.alive_nodes == 0 {
        for path in leftover_files(scope)? {
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            match removed {
                Ok(()) => report.files_removed.push(path),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(source) => return Err(CleanupError::Remove { path, source }),
            }
        }
    }
    Ok(report)
}
