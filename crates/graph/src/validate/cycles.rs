//! Loops of trigger inputs must pass through the clock source: otherwise nothing starts them, or
//! they spin without simulated time.

use super::Checker;
use super::nodes::Draft;

/// The most cycles named in one report.
const MAX_CYCLES: usize = 16;

/// Cycles of the trigger graph that avoid node `skip`: each as its node indices in order, plus
/// the line of the input that closes it. A depth-first search names one cycle per back edge, so
/// every graph with a cycle gets at least one; duplicates (rotations) are dropped.
pub(crate) fn cycles_without(
    drafts: &[Draft],
    skip: Option<usize>,
) -> Vec<(Vec<usize>, Option<usize>)> {
    let n = drafts.len();
    // succ[u] = (v, line of v's input fed by u)
    let mut succ: Vec<Vec<(usize, Option<usize>)>> = vec![Vec::new(); n];
    for (v, d) in drafts.iter().enumerate() {
        for &(u, line) in &d.triggers {
            if Some(u) != skip && Some(v) != skip && u < n {
                succ[u].push((v, line));
            }
        }
    }
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    let mut mark = vec![Mark::New; n];
    let mut found: Vec<(Vec<usize>, Option<usize>)> = Vec::new();
    let mut seen: Vec<Vec<usize>> = Vec::new();
    for root in 0..n {
        if mark[root] != Mark::New || Some(root) == skip {
            continue;
        }
        // The path from root: (node, next successor to look at).
        let mut path: Vec<(usize, usize)> = vec![(root, 0)];
        mark[root] = Mark::Open;
        while let Some(top) = path.last_mut() {
            let u = top.0;
            let Some(&(v, line)) = succ[u].get(top.1) else {
                mark[u] = Mark::Done;
                path.pop();
                continue;
            };
            top.1 += 1;
            match mark[v] {
                Mark::New => {
                    mark[v] = Mark::Open;
                    path.push((v, 0));
                }
                Mark::Open => {
                    let start = path.iter().position(|&(w, _)| w == v).unwrap_or(0);
                    let cycle: Vec<usize> = path[start..].iter().map(|&(w, _)| w).collect();
                    let mut key = cycle.clone();
                    if let Some(min) = (0..key.len()).min_by_key(|&i| key[i]) {
                        key.rotate_left(min);
                    }
                    if !seen.contains(&key) {
                        seen.push(key);
                        found.push((cycle, line));
                    }
                }
                Mark::Done => {}
            }
        }
    }
    found
}

impl Checker<'_> {
    /// Name every loop of trigger inputs that avoids the clock source.
    pub(crate) fn cycles(&mut self, source: &str, drafts: &[Draft]) {
        let skip = drafts.iter().position(|d| d.id == source);
        let found = cycles_without(drafts, skip);
        for (cycle, line) in found.iter().take(MAX_CYCLES) {
            let mut names: Vec<&str> = cycle.iter().map(|&k| drafts[k].id.as_str()).collect();
            if let Some(first) = names.first().copied() {
                names.push(first);
            }
            self.at_line(
                *line,
                format!(
                    "cycle {} has no clock: every loop of trigger inputs must pass through \
                     clock.source ({source})",
                    names.join(" -> ")
                ),
            );
        }
        if found.len() > MAX_CYCLES {
            self.at_line(
                None,
                format!(
                    "{} more cycles without the clock are not listed",
                    found.len() - MAX_CYCLES
                ),
            );
        }
    }
}
