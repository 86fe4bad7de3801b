//! The global planner operator of Scoutflow (the paper's Global Planner module).
//!
//! Event-driven: it is asked for a macro action only when the previous one is complete. Its
//! observation is the paper's: where the vehicle is and which rooms are searched. Its action is a
//! room index: the current room means "search it", another room means "move there".
//!
//! Two planners live here; a trained policy joins them in the launched graph
//! (`scoutflow-launch`):
//! - [`GlobalPlannerKind::Exact`]: dynamic programming over (location, searched set) ([`ExactPlan`]),
//!   minimising the total transit still to fly, where a move between two rooms costs the
//!   shortest transit **through any rooms** ([`metric_closure`]): a route that passes through a
//!   searched room, or through an unsearched one without searching it, is considered. It is
//!   the yardstick every global policy is measured against (`scoutflow eval global`).
//! - [`GlobalPlannerKind::Greedy`]: the nearest unsearched room (by the same shortest transits).
//!
//! # Why the closure, and what a move returns
//!
//! The room distances the runner gives (`scoutflow_runner::room_distances`) run from a point of
//! each room (its anchor) to the first cell inside the target room, so they break the triangle
//! inequality: on office-8, 5 -> 0 -> 6 is 13 + 3.5 m where 5 -> 6 is 21.5 m. A solver that only
//! ever moves straight to an unsearched room is then not optimal for the distances it is given.
//! Planning over the metric closure is.
//!
//! The planner still returns the room it will search next, not the first room of the route
//! there: the map manager executes a move as one transit path from where the vehicle is to the
//! target room, laid over the free space of the whole map (`scoutflow_world::World::transit_path`,
//! a shortest path with the vehicle's clearance that crosses whatever rooms lie between), so a
//! move to a far room already passes through rooms, and no stop in between can make it much
//! shorter (shortest paths obey the triangle inequality; the anchor distances are what do not). Returning the
//! intermediate room instead would cost a stop and a macro action at its door, and in the
//! paper's MDP a move more. So the model charges a move to room `j` the closure distance, and
//! the executed flight is the direct transit.
//!
//! Rooms no transit reaches (an infinite distance, also through other rooms) are skipped: the
//! plan searches as many rooms as can be reached, then minimises the transit.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

pub mod claims;

pub use claims::{ClaimBoard, ClaimError, NO_ROOM, allocate};
pub use scoutflow_msg::{GlobalObservation, RoomClaim};

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum GlobalPlannerKind {
    /// Exact dynamic programming over (location, searched set), transits through any rooms.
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

/// The shortest transit between every two rooms through any rooms: the metric closure of
/// `dist_m` (Floyd-Warshall; `d[i][i] = 0`, `INFINITY` where no chain of finite legs joins two
/// rooms). The result obeys the triangle inequality, and is never longer than `dist_m`.
/// Rows shorter than the matrix are read as unreachable beyond their end.
pub fn metric_closure(dist_m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = dist_m.len();
    let mut d: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    if i == j {
                        0.0
                    } else {
                        dist_m[i].get(j).copied().unwrap_or(f64::INFINITY)
                    }
                })
                .collect()
        })
        .collect();
    for k in 0..n {
        // Row k does not change in pass k (d[k][k] = 0).
        let via = d[k].clone();
        for row in d.iter_mut() {
            let dik = row[k];
            if !dik.is_finite() {
                continue;
            }
            for (dij, dkj) in row.iter_mut().zip(&via) {
                let c = dik + dkj;
                if c < *dij {
                    *dij = c;
                }
            }
        }
    }
    d
}

/// What is left to do from a state when the exact plan is followed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Remaining {
    /// Unsearched rooms the plan never reaches (0 on a map whose rooms all reach each other).
    pub unreached: usize,
    /// Least transit still to fly, metres (closure distances), to search every other room.
    pub transit_m: f64,
}

impl Remaining {
    /// Lexicographic: fewer rooms left unreached, then less transit.
    fn better_than(&self, other: &Self) -> bool {
        self.unreached < other.unreached
            || (self.unreached == other.unreached && self.transit_m < other.transit_m)
    }
}

/// The dynamic programme over `rooms` (a list of room indices): entry `(sub, i)` is what is
/// left from `rooms[i]` once the rooms of the bit set `sub` (over positions in `rooms`) are
/// searched, `rooms[i]` among them.
#[derive(Clone)]
struct Table {
    rooms: Vec<usize>,
    unreached: Vec<u8>,
    transit_m: Vec<f64>,
}

impl std::fmt::Debug for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Table")
            .field("rooms", &self.rooms)
            .field("entries", &self.transit_m.len())
            .finish()
    }
}

impl Table {
    /// Fills the table backwards over the searched sets (supersets first). Ties go to the
    /// lower room index (candidates are tried in ascending order and only a strictly better
    /// one replaces the best), so the answer is deterministic.
    fn new(closure: &[Vec<f64>], rooms: &[usize]) -> Self {
        let k = rooms.len();
        let full = (1usize << k) - 1;
        let mut t = Self {
            rooms: rooms.to_vec(),
            unreached: vec![0; (full + 1) * k],
            transit_m: vec![0.0; (full + 1) * k],
        };
        for sub in (0..full).rev() {
            let open = k - sub.count_ones() as usize;
            for i in (0..k).filter(|&i| sub & (1 << i) != 0) {
                // Nothing reachable: every open room is left.
                let mut best = Remaining {
                    unreached: open,
                    transit_m: 0.0,
                };
                for j in (0..k).filter(|&j| sub & (1 << j) == 0) {
                    let c = closure[rooms[i]][rooms[j]];
                    if !c.is_finite() {
                        continue;
                    }
                    let next = t.get(sub | 1 << j, j);
                    let cand = Remaining {
                        unreached: next.unreached,
                        transit_m: c + next.transit_m,
                    };
                    if cand.better_than(&best) {
                        best = cand;
                    }
                }
                let at = sub * k + i;
                t.unreached[at] = u8::try_from(best.unreached).unwrap_or(u8::MAX);
                t.transit_m[at] = best.transit_m;
            }
        }
        t
    }

    fn get(&self, sub: usize, i: usize) -> Remaining {
        let at = sub * self.rooms.len() + i;
        Remaining {
            unreached: usize::from(self.unreached[at]),
            transit_m: self.transit_m[at],
        }
    }

    /// The best first move from room `from` with the set `sub` searched (`from` searched):
    /// the position in `rooms` of the room to search next and what is left after the move, or
    /// `None` when no open room can be reached. The same sums, in the same order, as
    /// [`Table::new`]'s entry for `(sub, from)`.
    fn first_move(
        &self,
        closure: &[Vec<f64>],
        from: usize,
        sub: usize,
    ) -> Option<(usize, Remaining)> {
        let k = self.rooms.len();
        let mut best: Option<(usize, Remaining)> = None;
        for j in (0..k).filter(|&j| sub & (1 << j) == 0) {
            let c = closure[from][self.rooms[j]];
            if !c.is_finite() {
                continue;
            }
            let next = self.get(sub | 1 << j, j);
            let cand = Remaining {
                unreached: next.unreached,
                transit_m: c + next.transit_m,
            };
            if best.as_ref().is_none_or(|(_, b)| cand.better_than(b)) {
                best = Some((j, cand));
            }
        }
        best
    }
}

/// The exact plan of a whole map: the value of every (location, searched set) state, computed
/// once (`n 2^n` entries: 4.7 million, about 42 MB, for 18 rooms), so that each decision and
/// each value is a look-up. [`GlobalPlanner::decide`] without a table solves the same
/// programme over the unsearched rooms at each call and decides exactly as this does.
#[derive(Debug, Clone)]
pub struct ExactPlan {
    closure: Vec<Vec<f64>>,
    table: Table,
}

impl ExactPlan {
    /// The plan over rooms whose pairwise transit distances are `dist_m` (metres; any units
    /// work, the plan minimises their sum).
    pub fn new(dist_m: &[Vec<f64>]) -> Result<Self, GlobalPlannerError> {
        check_distances(dist_m)?;
        if dist_m.len() > MAX_EXACT_ROOMS {
            return Err(GlobalPlannerError::TooManyRooms(dist_m.len()));
        }
        let closure = metric_closure(dist_m);
        let rooms: Vec<usize> = (0..dist_m.len()).collect();
        let table = Table::new(&closure, &rooms);
        Ok(Self { closure, table })
    }

    /// Number of rooms.
    pub fn rooms(&self) -> usize {
        self.closure.len()
    }

    /// The shortest transits the plan uses ([`metric_closure`] of the given distances).
    pub fn closure(&self) -> &[Vec<f64>] {
        &self.closure
    }

    /// What is left from (`location`, `searched`) under the plan: the current room, if
    /// unsearched, is searched first (it costs no transit, and coming back later never does
    /// better).
    pub fn remaining(
        &self,
        location: usize,
        searched: &[bool],
    ) -> Result<Remaining, GlobalPlannerError> {
        let mask = self.mask(location, searched)? | 1 << location;
        if mask == (1usize << self.rooms()) - 1 {
            return Ok(Remaining {
                unreached: 0,
                transit_m: 0.0,
            });
        }
        Ok(self.table.get(mask, location))
    }

    /// The next macro action in (`obs.location`, `obs.searched`): the current room if it is
    /// unsearched, else the unsearched room the best route searches next; `None` when every
    /// room is searched or none left can be reached.
    pub fn decide(&self, obs: &GlobalObservation) -> Result<Option<usize>, GlobalPlannerError> {
        let mask = self.mask(obs.location, &obs.searched)?;
        if mask & (1 << obs.location) == 0 {
            return Ok(Some(obs.location));
        }
        Ok(self
            .table
            .first_move(&self.closure, obs.location, mask)
            .map(|(j, _)| self.table.rooms[j]))
    }

    fn mask(&self, location: usize, searched: &[bool]) -> Result<usize, GlobalPlannerError> {
        let n = self.rooms();
        if location >= n || searched.len() != n {
            return Err(GlobalPlannerError::BadObservation { location, rooms: n });
        }
        Ok((0..n).filter(|&r| searched[r]).map(|r| 1 << r).sum())
    }
}

fn check_distances(dist_m: &[Vec<f64>]) -> Result<(), GlobalPlannerError> {
    let n = dist_m.len();
    if dist_m
        .iter()
        .any(|row| row.len() != n || row.iter().any(|d| d.is_nan() || *d < 0.0))
    {
        return Err(GlobalPlannerError::BadDistances);
    }
    Ok(())
}

/// The global planner operator: a plain state machine, no I/O.
#[derive(Debug, Clone)]
pub struct GlobalPlanner {
    kind: GlobalPlannerKind,
    /// `closure_m[i][j]`: shortest transit from room i to room j through any rooms, metres
    /// (`INFINITY` if none): [`metric_closure`] of the given distances.
    closure_m: Vec<Vec<f64>>,
    /// The exact plan of every state, when built up front ([`GlobalPlanner::tabulated`]).
    plan: Option<Arc<ExactPlan>>,
}

impl GlobalPlanner {
    /// A planner over rooms whose pairwise transit distances are `dist_m` (metres). The exact
    /// planner solves its programme at each decision, over the unsearched rooms only (missions
    /// ask a few dozen times).
    pub fn new(kind: GlobalPlannerKind, dist_m: Vec<Vec<f64>>) -> Result<Self, GlobalPlannerError> {
        check_distances(&dist_m)?;
        let n = dist_m.len();
        if kind == GlobalPlannerKind::Exact && n > MAX_EXACT_ROOMS {
            return Err(GlobalPlannerError::TooManyRooms(n));
        }
        Ok(Self {
            kind,
            closure_m: metric_closure(&dist_m),
            plan: None,
        })
    }

    /// The same planner with the exact plan of every state built up front ([`ExactPlan`]):
    /// each decision is then a look-up, for evaluations that ask every state. It decides
    /// exactly as [`GlobalPlanner::new`]'s.
    pub fn tabulated(
        kind: GlobalPlannerKind,
        dist_m: Vec<Vec<f64>>,
    ) -> Result<Self, GlobalPlannerError> {
        let plan = match kind {
            GlobalPlannerKind::Exact => Some(Arc::new(ExactPlan::new(&dist_m)?)),
            GlobalPlannerKind::Greedy => None,
        };
        Ok(Self {
            plan,
            ..Self::new(kind, dist_m)?
        })
    }

    /// Which planner this is.
    pub fn kind(&self) -> GlobalPlannerKind {
        self.kind
    }

    /// The shortest transits it plans with ([`metric_closure`]).
    pub fn closure(&self) -> &[Vec<f64>] {
        &self.closure_m
    }

    /// The next macro action (a room index): the current room if it is unsearched ("search
    /// it"), else the unsearched room to search next ("move there": the map manager lays one
    /// transit path to it, crossing whatever rooms lie between; see the crate docs), or `None`
    /// when every room is searched or no unsearched room can be reached.
    pub fn decide(&self, obs: &GlobalObservation) -> Result<Option<usize>, GlobalPlannerError> {
        let n = self.closure_m.len();
        if obs.location >= n || obs.searched.len() != n {
            return Err(GlobalPlannerError::BadObservation {
                location: obs.location,
                rooms: n,
            });
        }
        if !obs.searched[obs.location] {
            return Ok(Some(obs.location));
        }
        let next = match (self.kind, &self.plan) {
            (GlobalPlannerKind::Greedy, _) => self.nearest_unsearched(obs),
            (GlobalPlannerKind::Exact, Some(plan)) => plan.decide(obs)?,
            (GlobalPlannerKind::Exact, None) => {
                let row = &self.closure_m[obs.location];
                let todo: Vec<usize> = (0..n)
                    .filter(|&r| !obs.searched[r] && row[r].is_finite())
                    .collect();
                let table = Table::new(&self.closure_m, &todo);
                table
                    .first_move(&self.closure_m, obs.location, 0)
                    .map(|(j, _)| todo[j])
            }
        };
        Ok(next)
    }

    fn nearest_unsearched(&self, obs: &GlobalObservation) -> Option<usize> {
        let row = &self.closure_m[obs.location];
        (0..row.len())
            .filter(|&r| !obs.searched[r] && row[r].is_finite())
            .min_by(|&a, &b| row[a].total_cmp(&row[b]).then(a.cmp(&b)))
    }
}

/// The order of searching every room of `todo` from `start` that minimises the summed transit,
/// each leg the shortest transit through any rooms ([`metric_closure`] of `dist_m`; an open
/// path, Held-Karp). Returns the length and the order, or `None` if some room of `todo` cannot
/// be reached or there are too many. Ties go to the lower room index, so the answer is
/// deterministic. `start` counts as searched; a room of `todo` equal to `start` or repeated is
/// searched on the spot.
pub fn best_order(dist_m: &[Vec<f64>], start: usize, todo: &[usize]) -> Option<(f64, Vec<usize>)> {
    let n = dist_m.len();
    if start >= n || todo.iter().any(|&r| r >= n) {
        return None;
    }
    let mut rooms: Vec<usize> = todo.iter().copied().filter(|&r| r != start).collect();
    rooms.sort_unstable();
    rooms.dedup();
    let k = rooms.len();
    if k == 0 {
        return Some((0.0, Vec::new()));
    }
    if k > MAX_EXACT_ROOMS {
        return None;
    }
    let closure = metric_closure(dist_m);
    let table = Table::new(&closure, &rooms);
    let (mut j, first) = table.first_move(&closure, start, 0)?;
    if first.unreached > 0 {
        return None;
    }
    let mut order = vec![rooms[j]];
    let mut sub = 1usize << j;
    while let Some((nj, _)) = table.first_move(&closure, rooms[j], sub) {
        sub |= 1 << nj;
        j = nj;
        order.push(rooms[j]);
    }
    Some((first.transit_m, order))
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

    fn obs(location: usize, searched: &[bool]) -> GlobalObservation {
        GlobalObservation {
            location,
            searched: searched.to_vec(),
        }
    }

    /// The solver before the closure (Held-Karp straight from room to unsearched room over the
    /// distances as given), kept here to show where it loses.
    fn direct_best_order(d: &[Vec<f64>], start: usize, todo: &[usize]) -> (f64, Vec<usize>) {
        let mut best = (f64::INFINITY, Vec::new());
        for order in permutations(todo) {
            let mut at = start;
            let mut len = 0.0;
            for &r in &order {
                len += d[at][r];
                at = r;
            }
            if len < best.0 {
                best = (len, order);
            }
        }
        best
    }

    fn permutations(items: &[usize]) -> Vec<Vec<usize>> {
        if items.is_empty() {
            return vec![Vec::new()];
        }
        let mut out = Vec::new();
        for (i, &x) in items.iter().enumerate() {
            let rest: Vec<usize> = items
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != i)
                .map(|(_, &y)| y)
                .collect();
            for mut p in permutations(&rest) {
                p.insert(0, x);
                out.push(p);
            }
        }
        out
    }

    #[test]
    fn searches_the_current_room_first() {
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, line4()).unwrap();
        assert_eq!(p.decide(&obs(1, &[false; 4])).unwrap(), Some(1));
    }

    #[test]
    fn exact_goes_to_the_short_side_first() {
        // From room 1 with 0 and 3 left: 1->0->3 costs 10+30=40, 1->3->0 costs 20+30=50.
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, line4()).unwrap();
        let o = obs(1, &[false, true, true, false]);
        assert_eq!(p.decide(&o).unwrap(), Some(0));
        let (len, order) = best_order(&line4(), 1, &[0, 3]).unwrap();
        assert_eq!((len, order), (40.0, vec![0, 3]));
        let plan = ExactPlan::new(&line4()).unwrap();
        assert_eq!(plan.remaining(1, &o.searched).unwrap().transit_m, 40.0);
        assert_eq!(plan.decide(&o).unwrap(), Some(0));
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
        let o = obs(0, &[true, false, false, false]);
        let greedy = GlobalPlanner::new(GlobalPlannerKind::Greedy, d.clone()).unwrap();
        let exact = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
        assert_eq!(greedy.decide(&o).unwrap(), Some(1));
        assert_eq!(exact.decide(&o).unwrap(), Some(2));
        assert_eq!(best_order(&d, 0, &[1, 2, 3]).unwrap(), (7.0, vec![2, 1, 3]));
    }

    /// Four rooms whose distances break the triangle inequality (as the runner's anchor-based
    /// transits do): 0 -> 2 is 10 m, but 0 -> 1 -> 2 is 1 + 1 m.
    fn broken4() -> Vec<Vec<f64>> {
        vec![
            vec![0.0, 1.0, 10.0, 3.0],
            vec![1.0, 0.0, 1.0, 10.0],
            vec![10.0, 1.0, 0.0, 1.0],
            vec![3.0, 10.0, 1.0, 0.0],
        ]
    }

    #[test]
    fn through_a_searched_room_where_the_triangle_inequality_breaks() {
        let d = broken4();
        // In room 0 with 0 and 1 searched, 2 and 3 left. Straight to unsearched rooms only,
        // the best is 0 -> 3 -> 2, 3 + 1 = 4 m; through the searched room 1, 0 -> (1) -> 2 -> 3
        // is 2 + 1 = 3 m.
        assert_eq!(direct_best_order(&d, 0, &[2, 3]), (4.0, vec![3, 2]));
        let c = metric_closure(&d);
        assert_eq!(c[0][2], 2.0);
        assert_eq!(c[1][3], 2.0);
        assert_eq!(c[0][3], 3.0);
        // The old plan flown with the transits it could have had still costs 4 m: not optimal.
        assert_eq!(c[0][3] + c[3][2], 4.0);
        assert_eq!(best_order(&d, 0, &[2, 3]).unwrap(), (3.0, vec![2, 3]));
        let o = obs(0, &[true, true, false, false]);
        let exact = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
        // The planner names the room it searches next; the map manager's transit to room 2
        // crosses room 1.
        assert_eq!(exact.decide(&o).unwrap(), Some(2));
        let plan = ExactPlan::new(&d).unwrap();
        assert_eq!(
            plan.remaining(0, &o.searched).unwrap(),
            Remaining {
                unreached: 0,
                transit_m: 3.0
            }
        );
        // Through an unsearched room without searching it: from room 1 with only 1 searched,
        // the programme's value is brute force's over every order (legs the shortest walks),
        // and both planners agree with its table.
        let o1 = obs(1, &[false, true, false, false]);
        let v = plan.remaining(1, &o1.searched).unwrap().transit_m;
        let brute = brute_force(&d, 1, &[0, 2, 3]).1;
        assert_eq!(v, brute);
        assert_eq!(exact.decide(&o1).unwrap(), plan.decide(&o1).unwrap());
        // Greedy plans with the same transits: room 2 is the nearest from room 0.
        let greedy = GlobalPlanner::new(GlobalPlannerKind::Greedy, d).unwrap();
        assert_eq!(greedy.decide(&o).unwrap(), Some(2));
    }

    /// Shortest walk between two rooms by trying every simple path (independent of
    /// Floyd-Warshall).
    fn shortest_walk(d: &[Vec<f64>], a: usize, b: usize) -> f64 {
        fn go(d: &[Vec<f64>], at: usize, b: usize, seen: &mut Vec<bool>, len: f64, best: &mut f64) {
            if at == b {
                *best = best.min(len);
                return;
            }
            for next in 0..d.len() {
                if !seen[next] && d[at][next].is_finite() {
                    seen[next] = true;
                    go(d, next, b, seen, len + d[at][next], best);
                    seen[next] = false;
                }
            }
        }
        let mut seen = vec![false; d.len()];
        seen[a] = true;
        let mut best = f64::INFINITY;
        go(d, a, b, &mut seen, 0.0, &mut best);
        best
    }

    /// Over every order of every subset of `todo`: the most rooms searched, then the least
    /// transit (legs the shortest walks).
    fn brute_force(d: &[Vec<f64>], start: usize, todo: &[usize]) -> (usize, f64) {
        let mut best = (0usize, 0.0f64);
        for order in permutations(todo) {
            let (mut at, mut len) = (start, 0.0);
            for (count, &r) in order.iter().enumerate() {
                let leg = shortest_walk(d, at, r);
                if !leg.is_finite() {
                    break;
                }
                len += leg;
                at = r;
                let got = (count + 1, len);
                if got.0 > best.0 || (got.0 == best.0 && got.1 < best.1 - 1e-9) {
                    best = got;
                }
            }
        }
        best
    }

    /// splitmix64: a seeded stream for the random matrices.
    struct Stream(u64);
    impl Stream {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    #[test]
    fn the_programme_equals_brute_force_on_random_matrices() {
        let mut rng = Stream(17);
        let mut non_metric = 0;
        let mut direct_loses = 0;
        for case in 0..300 {
            let n = 2 + rng.below(5) as usize;
            // Asymmetric, integer metres (exact sums), now and then a missing leg.
            let d: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| match (i == j, rng.below(12)) {
                            (true, _) => 0.0,
                            (false, 0) => f64::INFINITY,
                            (false, x) => (x * 3 + rng.below(3)) as f64,
                        })
                        .collect()
                })
                .collect();
            let c = metric_closure(&d);
            non_metric += usize::from(c != d);
            let plan = ExactPlan::new(&d).unwrap();
            let planner = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
            let tabulated = GlobalPlanner::tabulated(GlobalPlannerKind::Exact, d.clone()).unwrap();
            for mask in 0..(1usize << n) - 1 {
                for loc in 0..n {
                    let searched: Vec<bool> = (0..n).map(|r| mask & (1 << r) != 0).collect();
                    let mut s2 = searched.clone();
                    s2[loc] = true;
                    let todo: Vec<usize> = (0..n).filter(|&r| !s2[r]).collect();
                    let want = brute_force(&d, loc, &todo);
                    let got = plan.remaining(loc, &searched).unwrap();
                    assert_eq!(
                        (todo.len() - got.unreached, got.transit_m),
                        want,
                        "case {case}: {d:?} at {loc} searched {searched:?}"
                    );
                    // Both planners decide alike, and the decision is on an optimal route.
                    let o = obs(loc, &searched);
                    let a = planner.decide(&o).unwrap();
                    assert_eq!(a, tabulated.decide(&o).unwrap());
                    assert_eq!(a, plan.decide(&o).unwrap());
                    match a {
                        Some(a) if a == loc => assert!(!searched[loc]),
                        Some(a) => {
                            let mut after = s2.clone();
                            after[a] = true;
                            let next = plan.remaining(a, &after).unwrap();
                            assert_eq!(next.unreached, got.unreached);
                            assert!((c[loc][a] + next.transit_m - got.transit_m).abs() < 1e-9);
                        }
                        None => assert_eq!(got.unreached, todo.len()),
                    }
                    // best_order agrees where every room can be reached.
                    if searched[loc] {
                        match best_order(&d, loc, &todo) {
                            Some((len, order)) => {
                                assert_eq!(got.unreached, 0);
                                assert_eq!(len, got.transit_m);
                                assert_eq!(order.first().copied(), a);
                                let mut at = loc;
                                let flown: f64 = order
                                    .iter()
                                    .map(|&r| std::mem::replace(&mut at, r))
                                    .zip(&order)
                                    .map(|(from, &to)| c[from][to])
                                    .sum();
                                assert!((flown - len).abs() < 1e-9);
                                let direct = direct_best_order(&d, loc, &todo).0;
                                assert!(len <= direct);
                                direct_loses += usize::from(len < direct);
                            }
                            None => assert!(got.unreached > 0),
                        }
                    }
                }
            }
        }
        // The cases test what they should: many matrices break the triangle inequality, and
        // the straight-to-unsearched solver loses on some of their states.
        assert!(non_metric > 100, "{non_metric}");
        assert!(direct_loses > 100, "{direct_loses}");
    }

    #[test]
    fn done_when_all_searched_and_bad_input_refused() {
        let p = GlobalPlanner::new(GlobalPlannerKind::Greedy, line4()).unwrap();
        assert_eq!(p.decide(&obs(2, &[true; 4])).unwrap(), None);
        assert!(p.decide(&obs(9, &[true; 4])).is_err());
        assert!(GlobalPlanner::new(GlobalPlannerKind::Exact, vec![vec![0.0, 1.0]]).is_err());
        assert!(GlobalPlanner::new(GlobalPlannerKind::Exact, vec![vec![f64::NAN]]).is_err());
        assert!(ExactPlan::new(&[vec![-1.0]]).is_err());
        let plan = ExactPlan::new(&line4()).unwrap();
        assert!(plan.remaining(4, &[false; 4]).is_err());
        assert!(plan.decide(&obs(0, &[false; 3])).is_err());
        assert_eq!(
            plan.remaining(3, &[true; 4]).unwrap(),
            Remaining {
                unreached: 0,
                transit_m: 0.0
            }
        );
        let big = vec![vec![1.0; MAX_EXACT_ROOMS + 1]; MAX_EXACT_ROOMS + 1];
        assert_eq!(
            ExactPlan::new(&big).unwrap_err(),
            GlobalPlannerError::TooManyRooms(MAX_EXACT_ROOMS + 1)
        );
    }

    #[test]
    fn unreachable_rooms_are_skipped() {
        let inf = f64::INFINITY;
        let d = vec![vec![0.0, inf], vec![inf, 0.0]];
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
        let o = obs(0, &[true, false]);
        assert_eq!(p.decide(&o).unwrap(), None);
        let g = GlobalPlanner::new(GlobalPlannerKind::Greedy, d.clone()).unwrap();
        assert_eq!(g.decide(&o).unwrap(), None);
        assert_eq!(
            ExactPlan::new(&d)
                .unwrap()
                .remaining(0, &o.searched)
                .unwrap(),
            Remaining {
                unreached: 1,
                transit_m: 0.0
            }
        );
        assert_eq!(best_order(&d, 0, &[1]), None);
        // One room out of reach does not stop the others: 0 - 1 - 2 joined, 3 cut off.
        let mut d = line4();
        d[3] = vec![inf, inf, inf, 0.0];
        for row in d.iter_mut().take(3) {
            row[3] = inf;
        }
        let p = GlobalPlanner::new(GlobalPlannerKind::Exact, d.clone()).unwrap();
        assert_eq!(
            p.decide(&obs(1, &[false, true, false, false])).unwrap(),
            Some(0)
        );
        let r = ExactPlan::new(&d)
            .unwrap()
            .remaining(1, &[false, true, false, false]);
        assert_eq!(
            r.unwrap(),
            Remaining {
                unreached: 1,
                transit_m: 30.0
            }
        );
    }
}
