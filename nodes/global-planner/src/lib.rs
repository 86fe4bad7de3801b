//! The global planner operator of Scoutflow (the paper's Global Planner module).
//!
//! Event-driven: it is asked for a macro action only when the previous one is complete. Its
//! observation is the paper's: where the vehicle is and which rooms are searched. Its action is a
//! room index: the current room means "search it", another room means "move there".
//!
//! Two planners live here now; a trained policy joins them in the learning issue:
//! - [`GlobalPlannerKind::Exact`]: dynamic programming over (location, searched set), minimising
//!   the total transit distance still to fly (Held-Karp over the unsearched rooms). It is the
//!   yardstick every global policy is measured against.
//! - [`GlobalPlannerKind::Greedy`]: the nearest unsearched room.

use serde::{Deserialize, Serialize};

pub mod claims;

pub use claims::{ClaimBoard, ClaimError, NO_ROOM, allocate};
pub use scoutflow_msg::{GlobalObservation, RoomClaim};

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum GlobalPlannerKind {
    /// Exact dynamic programming over (location, searched set).
    #[default]
    Exact,
    /// Nearest unsearched room.
    Greedy,
}

impl std::str::FromStr for GlobalPlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "exact" => Ok(Self::Exact),
            "greedy" => Ok(Self::Greedy),
            other => Err(format!(
                "unknown global planner {other:?}; choose exact or greedy"
            )),
        }
    }
}

/// Why a global planner could not be built or asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GlobalPlannerError {
    /// The distance matrix is not square or has a negative or NaN entry.
    #[error("distance matrix is not a square matrix of non-negative numbers")]
    BadDistances,
    /// The exact planner's table would be too large.
    #[error("{0} rooms is too many for the exact planner (at most {MAX_EXACT_ROOMS})")]
    TooManyRooms(usize),
    /// The observation does not fit the map.
    #[error(
        "observation names room {location} of {rooms}, or its searched list has the wrong length"
    )]
    BadObservation {
        /// Location in the observation.
        location: usize,
        /// Rooms the planner knows.
        rooms: usize,
    },
}

/// The largest room count the exact planner accepts (its table has `n * 2^n` entries).
pub const MAX_EXACT_ROOMS: usize = 20;

/// The global planner operator: a plain state machine, no I/O.
#[derive(Debug, Clone)]
pub struct GlobalPlanner {
    kind: GlobalPlannerKind,
    /// `dist_m[i][j]`: transit path length from room i to room j, metres (`INFINITY` if none).
    dist_m: Vec<Vec<f64>>,
}

impl GlobalPlanner {
    /// A planner over rooms whose pairwise transit distances are `dist_m` (metres).
    pub fn new(kind: GlobalPlannerKind, dist_m: Vec<Vec<f64>>) -> Result<Self, GlobalPlannerError> {
        let n = dist_m.len();
        if dist_m
            .iter()
            .any(|row| row.len() != n || row.iter().any(|d| d.is_nan() || *d < 0.0))
        {
            return Err(GlobalPlannerError::BadDistances);
        }
        if kind == GlobalPlannerKind::Exact && n > MAX_EXACT_ROOMS {
            return Err(GlobalPlannerError::TooManyRooms(n));
        }
        Ok(Self { kind, dist_m })
    }

    /// Which planner this is.
    pub fn kind(&self) -> GlobalPlannerKind {
        self.kind
    }

    /// The next macro action (a room index), or `None` when every room is searched or no
    /// unsearched room can be reached.
    pub fn decide(&self, obs: &GlobalObservation) -> Result<Option<usize>, GlobalPlannerError> {
        let n = self.dist_m.len();
        if obs.location >= n || obs.searched.len() != n {
            return Err(GlobalPlannerError::BadObservation {
                location: obs.location,
                rooms: n,
            });
        }
        if !obs.searched[obs.location] {
            return Ok(Some(obs.location));
        }
        let next = match self.kind {
            GlobalPlannerKind::Greedy => self.nearest_unsearched(obs),
            GlobalPlannerKind::Exact => {
                let todo: Vec<usize> = (0..n).filter(|&r| !obs.searched[r]).collect();
                best_order(&self.dist_m, obs.location, &todo).and_then(|(_, o)| o.first().copied())
            }
        };
        Ok(next)
    }

    fn nearest_unsearched(&self, obs: &GlobalObservation) -> Option<usize> {
        let row = &self.dist_m[obs.location];
        (0..row.len())
            .filter(|&r| !obs.searched[r] && row[r].is_finite())
            .min_by(|&a, &b| row[a].total_cmp(&row[b]).then(a.cmp(&b)))
    }
}

/// The order of visiting every room of `todo` from `start` that minimises the summed distance
/// (an open path, Held-Karp). Returns the length and the order, or `None` if some room of `todo`
/// is unreachable or there are too many. Ties go to the lower room index, so the answer is
/// deterministic.
pub fn best_order(dist_m: &[Vec<f64>], start: usize, todo: &[usize]) -> Option<(f64, Vec<usize>)> {
    let k = todo.len();
    if k == 0 {
        return Some((0.0, Vec::new()));
    }
    if k > MAX_EXACT_ROOMS || start >= dist_m.len() || todo.iter().any(|&r| r >= dist_m.len()) {
        return None;
    }
    let full = (1usize << k) - 1;
    // cost[mask][j]: least length from `start` visiting the set `mask`, ending at todo[j].
    let mut cost = vec![f64::INFINITY; (full + 1) * k];
    let mut prev = vec![usize::MAX; (full + 1) * k];
    for j in 0..k {
        cost[(1 << j) * k + j] = dist_m[start][todo[j]];
    }
    for mask in 1..=full {
        for j in 0..k {
            let c = cost[mask * k + j];
            if mask & (1 << j) == 0 || !c.is_finite() {
                continue;
            }
            for nj in 0..k {
                if mask & (1 << nj) != 0 {
                    continue;
                }
                let nmask = mask | (1 << nj);
                let nc = c + dist_m[todo[j]][todo[nj]];
                if nc < cost[nmask * k + nj] {
                    cost[nmask * k + nj] = nc;
                    prev[nmask * k + nj] = j;
                }
            }
        }
    }
    let (mut end, mut best) = (usize::MAX, f64::INFINITY);
    for j in 0..k {
        if cost[full * k + j] < best {
            best = cost[full * k + j];
            end = j;
        }
    }
    if !best.is_finite() {
        return None;
    }
    let mut order = Vec::with_capacity(k);
    let mut mask = full;
    while end != usize::MAX {
        order.push(todo[end]);
        let p = prev[mask * k + end];
        mask &= !(1 << end);
        end = p;
    }
    order.reverse();
    Some((best, order))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four rooms in a line: 0 - 1 - 2 - 3, 10 m apart.
    fn line4() -> Vec<Vec<f64>> {
        (0..4)
            .map(|i| (0..4).map(|j| 10.0 * (i as f64 - j as f64).abs()).collect())
            .collect()
    }

    #[test]
    fn searches_the_current_room_first() {
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, line4()).unwrap();
        let obs = GlobalObservation {
            location: 1,
            searched: vec![false; 4],
        };
        assert_eq!(p.decide(&obs).unwrap(), Some(1));
    }

    #[test]
    fn exact_goes_to_the_short_side_first() {
        // From room 1 with 0 and 3 left: 1->0->3 costs 10+30=40, 1->3->0 costs 20+30=50.
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, line4()).unwrap();
        let obs = GlobalObservation {
            location: 1,
            searched: vec![false, true, true, false],
        };
        assert_eq!(p.decide(&obs).unwrap(), Some(0));
        let (len, order) = best_order(&line4(), 1, &[0, 3]).unwrap();
        assert_eq!((len, order), (40.0, vec![0, 3]));
    }

    #[test]
    fn exact_beats_greedy_where_greedy_is_wrong() {
        // Rooms on a line at x = 0, 1, -2, 3. From room 0, greedy flies 0->1->3->2 (1+2+5 = 8);
        // the best order is 0->2->1->3 (2+3+2 = 7).
        let x = [0.0f64, 1.0, -2.0, 3.0];
        let d: Vec<Vec<f64>> = x
            .iter()
            .map(|a| x.iter().map(|b| (a - b).abs()).collect())
            .collect();
        let obs = GlobalObservation {
            location: 0,
            searched: vec![true, false, false, false],
        };
        let greedy = GlobalPlanner::new(GlobalPlannerKind::Greedy, d.clone()).unwrap();
        let exact = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
        assert_eq!(greedy.decide(&obs).unwrap(), Some(1));
        assert_eq!(exact.decide(&obs).unwrap(), Some(2));
        assert_eq!(best_order(&d, 0, &[1, 2, 3]).unwrap(), (7.0, vec![2, 1, 3]));
    }

    #[test]
    fn done_when_all_searched_and_bad_input_refused() {
        let p = GlobalPlanner::new(GlobalPlannerKind::Greedy, line4()).unwrap();
        let obs = GlobalObservation {
            location: 2,
            searched: vec![true; 4],
        };
        assert_eq!(p.decide(&obs).unwrap(), None);
        let bad = GlobalObservation {
            location: 9,
            searched: vec![true; 4],
        };
        assert!(p.decide(&bad).is_err());
        assert!(GlobalPlanner::new(GlobalPlannerKind::Exact, vec![vec![0.0, 1.0]]).is_err());
        assert!(GlobalPlanner::new(GlobalPlannerKind::Exact, vec![vec![f64::NAN]]).is_err());
    }

    #[test]
    fn unreachable_rooms_are_skipped() {
        let inf = f64::INFINITY;
        let d = vec![vec![0.0, inf], vec![inf, 0.0]];
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
        let obs = GlobalObservation {
            location: 0,
            searched: vec![true, false],
        };
        assert_eq!(p.decide(&obs).unwrap(), None);
        let g = GlobalPlanner::new(GlobalPlannerKind::Greedy, d).unwrap();
        assert_eq!(g.decide(&obs).unwrap(), None);
    }
}
