//! The global planners and the learned global policies against the exact plan
//! (`scoutflow eval global`).
//!
//! **Yardstick.** [`ExactPlan`] (nodes/global-planner): dynamic programming over (location,
//! searched set), a move between two rooms charged the shortest transit through any rooms (the
//! metric closure of the room distances), so the plan may pass through a searched room, or an
//! unsearched one without searching it. Its value in a state is the least transit still to fly
//! to search every room.
//!
//! **Gap.** For every state (location x searched set; the all-searched sets left out) the
//! decider plays from that state until every room is searched: each move it makes is charged
//! the shortest transit to the room it names (the map manager lays one transit path to it over
//! the whole map), a search nothing. Its gap is the transit of that rollout minus the exact
//! plan's value, in seconds at [`GlobalOptions::speed_mps`]. A rollout that never finishes (no
//! decision, a searched room searched again, moves in a cycle) is counted as incomplete, not
//! given a number.
//!
//! **Optimal actions.** The decider's action in each state is also judged on its own: under the
//! distance-aware cost (SPEC.md "Rewards", the default) it is optimal when the action followed by
//! the exact plan flies no more transit than the exact plan ([`q_from_values`]); under the
//! paper's cost (+1 a new search, -1 a repeated one, -0.1 a move, whatever its length) when it
//! searches an unsearched current room, or else moves to an unsearched room it can reach (every
//! such move ties: the paper's cost cannot tell room orders apart).
//!
//! **Worlds.** The six connected four-room graphs of the paper's Figure 4 (a hop charged
//! [`HOP_M`]), optionally every labelling of each, and maps (room distances as the runner gives
//! the mission's planner: `scoutflow_runner::room_distances`). A learned policy is scored on a
//! world only when its observation can represent it (its room count, its input length: see
//! [`PolicyDecider::applies_to`]); elsewhere its row says why not.

use std::path::PathBuf;
use std::sync::Arc;

use scoutflow_env::{
    Env, EnvError, FOUR_ROOM_GRAPHS, GlobalConfig, GlobalEnv, MAX_GLOBAL_ROOMS, MoveCost,
    four_room_adjacency, upper_triangle_len,
};
use scoutflow_global_planner::{
    ExactPlan, GlobalObservation, GlobalPlanner, GlobalPlannerError, GlobalPlannerKind,
    MAX_EXACT_ROOMS, Remaining,
};
use scoutflow_map::{Map, MapError, load_map};
use scoutflow_policy::{OnnxGlobalPolicy, Policy, PolicyError};
use scoutflow_vehicle::Limits;
use scoutflow_world::{World, WorldConfig};
use serde::Serialize;

use crate::common::fmt_opt;

/// Two transits this close (metres) are a tie: both actions are optimal.
pub const OPTIMAL_TOLERANCE: f64 = 1e-6;

/// Names of [`FOUR_ROOM_GRAPHS`], in order.
pub const FOUR_ROOM_GRAPH_NAMES: [&str; 6] = ["path", "star", "cycle", "paw", "diamond", "K4"];

/// The maps scored by default (`<maps_dir>/<name>.yaml`): the larger maps and the Case 3 worlds.
pub const GLOBAL_MAPS: [&str; 5] = [
    "office-8",
    "floor-12",
    "case3-four-rooms",
    "case3-hall",
    "case3-four-rooms-obstacles",
];

/// Metres charged for one hop of a four-room graph: the side of a full room (SPEC.md "Maps":
/// rooms at most 10 m x 10 m), so that neighbouring rooms' centres are 10 m apart.
pub const HOP_M: f64 = 10.0;

/// Why the global evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum GlobalEvalError {
    /// A policy is not a usable global policy.
    #[error("policy {name}: {source}")]
    Policy {
        /// Policy name.
        name: String,
        /// What the runtime said.
        source: PolicyError,
    },
    /// A policy's sidecar describes a training env that cannot be rebuilt.
    #[error("policy {name}: sidecar field training.environment: {reason}")]
    TrainingEnv {
        /// Policy name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// A policy was asked to decide on a world its observation cannot represent.
    #[error("policy {name} does not apply to {world}: {reason}")]
    NotApplicable {
        /// Policy name.
        name: String,
        /// World name.
        world: String,
        /// Why not.
        reason: String,
    },
    /// A map could not be loaded.
    #[error("{0}")]
    Map(#[from] MapError),
    /// The global env refused a world or a state.
    #[error("world {world}: {source}")]
    Env {
        /// World name.
        world: String,
        /// The env's error.
        source: EnvError,
    },
    /// The planner refused a world.
    #[error("world {world}: {source}")]
    Planner {
        /// World name.
        world: String,
        /// The planner's error.
        source: GlobalPlannerError,
    },
    /// An option is out of range.
    #[error("bad option: {0}")]
    BadOptions(String),
}

/// One world to score on: its room graph, its room distances and its exact plan.
#[derive(Debug, Clone)]
pub struct GlobalWorld {
    /// Name in the tables.
    pub name: String,
    /// Which rooms adjoin (what a learned policy's observation shows).
    pub adjacency: Vec<Vec<bool>>,
    /// Distances between rooms as given to the planners, metres: hops x [`HOP_M`] on a
    /// four-room graph, the runner's transit distances on a map.
    pub dist: Vec<Vec<f64>>,
    plan: Arc<ExactPlan>,
}

impl GlobalWorld {
    /// A world of `adjacency` and `dist` (n x n; the exact plan is built here: `n 2^n`
    /// entries).
    pub fn new(
        name: &str,
        adjacency: Vec<Vec<bool>>,
        dist: Vec<Vec<f64>>,
    ) -> Result<Self, GlobalEvalError> {
        let n = dist.len();
        if adjacency.len() != n || adjacency.iter().any(|r| r.len() != n) {
            return Err(GlobalEvalError::BadOptions(format!(
                "world {name}: adjacency and distances must both be {n} x {n}"
            )));
        }
        let plan = ExactPlan::new(&dist).map_err(|source| GlobalEvalError::Planner {
            world: name.to_string(),
            source,
        })?;
        Ok(Self {
            name: name.to_string(),
            adjacency,
            dist,
            plan: Arc::new(plan),
        })
    }

    /// Graph `k` of [`FOUR_ROOM_GRAPHS`] with room `i` relabelled `perm[i]` (identity: the graph
    /// as listed), the graph the global env draws at a reset; a hop is [`HOP_M`].
    pub fn four_room(k: usize, perm: [usize; 4]) -> Result<Self, GlobalEvalError> {
        let name = FOUR_ROOM_GRAPH_NAMES.get(k).copied().unwrap_or("?");
        let name = if perm == [0, 1, 2, 3] {
            name.to_string()
        } else {
            format!("{name} {perm:?}")
        };
        let base = four_room_adjacency(k)
            .ok_or_else(|| GlobalEvalError::BadOptions(format!("no four-room graph {k}")))?;
        let mut seen = [false; 4];
        if perm
            .iter()
            .any(|&p| p >= 4 || std::mem::replace(&mut seen[p], true))
        {
            return Err(GlobalEvalError::BadOptions(format!(
                "{perm:?} is not a permutation of 0..4"
            )));
        }
        let mut adj = vec![vec![false; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                adj[perm[i]][perm[j]] = base[i][j];
            }
        }
        let dist = hops(&adj)
            .into_iter()
            .map(|row| row.into_iter().map(|h| h * HOP_M).collect())
            .collect();
        Self::new(&name, adj, dist)
    }

    /// Every distinct labelling of graph `k` (38 labelled graphs over the six).
    pub fn four_room_labellings(k: usize) -> Result<Vec<Self>, GlobalEvalError> {
        let mut out: Vec<Self> = Vec::new();
        for perm in permutations4() {
            let w = Self::four_room(k, perm)?;
            if !out.iter().any(|o| o.adjacency == w.adjacency) {
                out.push(w);
            }
        }
        Ok(out)
    }

    /// A map: its room graph (as [`GlobalEnv::from_map`] reads it) and the transit distances
    /// the runner gives the mission's planner (`scoutflow_runner::room_distances` of the world
    /// with the default configuration, as `MissionSetup` builds it).
    pub fn from_map(map: &Map) -> Result<Self, GlobalEvalError> {
        let n = map.rooms.len();
        let mut adj = vec![vec![false; n]; n];
        for (i, row) in map.adjacency.iter().enumerate() {
            for &j in row {
                if i < n && j < n {
                    adj[i][j] = true;
                    adj[j][i] = true;
                }
            }
        }
        let dist =
            scoutflow_runner::room_distances(&World::new(map.clone(), WorldConfig::default()));
        Self::new(&map.name, adj, dist)
    }

    /// Number of rooms.
    pub fn rooms(&self) -> usize {
        self.dist.len()
    }

    /// The exact plan of this world.
    pub fn plan(&self) -> &ExactPlan {
        &self.plan
    }

    /// The shortest transits through any rooms ([`ExactPlan::closure`]), metres.
    pub fn closure(&self) -> &[Vec<f64>] {
        self.plan.closure()
    }
}

/// Picks a room in a state of a world (`None`: no decision).
pub trait GlobalDecider {
    /// Called once before the states of `world` are asked (builds what the decider needs).
    fn prepare(&mut self, world: &GlobalWorld) -> Result<(), GlobalEvalError> {
        let _ = world;
        Ok(())
    }

    /// The room chosen at `location` with `searched` in `world`.
    fn decide(&mut self, world: &GlobalWorld, location: usize, searched: &[bool]) -> Option<usize>;
}

impl<F: FnMut(&GlobalWorld, usize, &[bool]) -> Option<usize>> GlobalDecider for F {
    fn decide(&mut self, world: &GlobalWorld, location: usize, searched: &[bool]) -> Option<usize> {
        self(world, location, searched)
    }
}

/// A learned global policy deciding from the global env's observation of the state (as the
/// launched graph's global planner node does), with or without the env's action mask.
#[derive(Debug, Clone)]
pub struct PolicyDecider {
    policy: OnnxGlobalPolicy,
    name: String,
    cfg: GlobalConfig,
    masked: bool,
    env: Option<GlobalEnv>,
    mask: Vec<bool>,
}

impl PolicyDecider {
    /// Wraps `policy`; `masked`: choose among [`Env::action_mask_into`]'s rooms only (the
    /// unsearched reachable rooms), as missions do.
    pub fn new(policy: Policy, masked: bool) -> Result<Self, GlobalEvalError> {
        let cfg = training_config(&policy)?;
        let name = policy.name().to_string();
        let policy = OnnxGlobalPolicy::new(policy).map_err(|source| GlobalEvalError::Policy {
            name: name.clone(),
            source,
        })?;
        Ok(Self {
            policy,
            name,
            cfg,
            masked,
            env: None,
            mask: Vec::new(),
        })
    }

    /// Rooms the policy chooses among (its logits).
    pub fn rooms(&self) -> usize {
        self.policy.n_rooms()
    }

    /// Inference errors so far (each one a state without a decision).
    pub fn error_count(&self) -> u64 {
        self.policy.error_count()
    }

    /// Whether the policy's observation can represent `world`; the reason when it cannot.
    pub fn applies_to(&self, world: &GlobalWorld) -> Result<(), String> {
        let (k, n) = (self.rooms(), world.rooms());
        if k != n {
            return Err(format!(
                "not applicable: its observation and logits are for {k} rooms, the world has {n}"
            ));
        }
        if !(2..=MAX_GLOBAL_ROOMS).contains(&n) {
            return Err(format!(
                "not applicable: the global observation is defined for 2 to {MAX_GLOBAL_ROOMS} rooms, the world has {n}"
            ));
        }
        let have = upper_triangle_len(n) + self.cfg.location.len(n) + n;
        let want = self.policy.policy().input_size();
        if have != want {
            return Err(format!(
                "not applicable: it takes {want} observation values, the global observation of {n} rooms ({} location) has {have}",
                self.cfg.location.name()
            ));
        }
        Ok(())
    }
}

impl GlobalDecider for PolicyDecider {
    fn prepare(&mut self, world: &GlobalWorld) -> Result<(), GlobalEvalError> {
        self.applies_to(world)
            .map_err(|reason| GlobalEvalError::NotApplicable {
                name: self.name.clone(),
                world: world.name.clone(),
                reason,
            })?;
        let env = GlobalEnv::from_graph(
            world.adjacency.clone(),
            world.dist.clone(),
            self.cfg,
            0.1,
            20,
        )
        .map_err(|source| GlobalEvalError::Env {
            world: world.name.clone(),
            source,
        })?;
        self.mask = vec![false; world.rooms()];
        self.env = Some(env);
        Ok(())
    }

    fn decide(&mut self, _: &GlobalWorld, location: usize, searched: &[bool]) -> Option<usize> {
        let env = self.env.as_mut()?;
        env.set_state(location, searched).ok()?;
        if self.masked {
            env.action_mask_into(&mut self.mask);
            self.policy.decide_masked(env.observation(), &self.mask)
        } else {
            self.policy.decide(env.observation())
        }
    }
}

/// The mission's planner ([`GlobalPlanner`], built with [`GlobalPlanner::tabulated`] so that
/// every state is a look-up; it decides as the mission's does) over the world's distances.
#[derive(Debug, Clone)]
pub struct SolverDecider {
    kind: GlobalPlannerKind,
    planner: Option<GlobalPlanner>,
}

impl SolverDecider {
    /// The planner `kind` (built for each world in [`GlobalDecider::prepare`]).
    pub fn new(kind: GlobalPlannerKind) -> Self {
        Self {
            kind,
            planner: None,
        }
    }
}

impl GlobalDecider for SolverDecider {
    fn prepare(&mut self, world: &GlobalWorld) -> Result<(), GlobalEvalError> {
        let p = GlobalPlanner::tabulated(self.kind, world.dist.clone()).map_err(|source| {
            GlobalEvalError::Planner {
                world: world.name.clone(),
                source,
            }
        })?;
        self.planner = Some(p);
        Ok(())
    }

    fn decide(&mut self, _: &GlobalWorld, location: usize, searched: &[bool]) -> Option<usize> {
        let obs = GlobalObservation {
            location,
            searched: searched.to_vec(),
        };
        self.planner.as_ref()?.decide(&obs).ok().flatten()
    }
}

/// Which worlds are scored whole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateOptions {
    /// Score a world only if it has at most this many states (`n (2^n - 1)`); a larger one
    /// gets a row saying so. The default takes floor-12 (18 rooms: 4,718,574 states).
    pub max_states: usize,
}

impl Default for StateOptions {
    fn default() -> Self {
        Self {
            max_states: 5_000_000,
        }
    }
}

/// The state of a decider's largest gap (an incomplete rollout counts as the largest).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstState {
    /// World (a labelling of a four-room graph names its permutation).
    pub world: String,
    /// Room the vehicle is in.
    pub location: usize,
    /// Rooms searched.
    pub searched: Vec<usize>,
    /// The decider's room in this state (`None`: no decision).
    pub action: Option<usize>,
    /// The decider's rollout from here ([`describe_route`]).
    pub route: String,
    /// The exact plan's.
    pub exact_route: String,
    /// The gap, seconds; `None` where the rollout from here never finishes.
    pub gap_s: Option<f64>,
}

/// What one decider scored over one or more worlds.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct GlobalScore {
    /// States scored (location x searched set, the finished ones left out).
    pub states: usize,
    /// States where the decider's action is optimal under the row's cost.
    pub optimal: usize,
    /// `optimal / states`, percent.
    pub optimal_pct: f64,
    /// States whose rollout never finishes (no decision, a searched room searched again,
    /// moves in a cycle, or fewer rooms searched than the exact plan reaches).
    pub incomplete: usize,
    /// States whose rollout flies more transit than the exact plan (beyond the tolerance).
    pub with_gap: usize,
    /// Mean gap over the states whose rollout finishes, seconds.
    pub mean_gap_s: Option<f64>,
    /// Largest such gap, seconds.
    pub max_gap_s: Option<f64>,
    /// Start states scored: every room with nothing searched (a mission from scratch).
    pub start_states: usize,
    /// Mean gap over the start states whose rollout finishes, seconds.
    pub start_mean_gap_s: Option<f64>,
    /// Largest gap over the start states, seconds.
    pub start_max_gap_s: Option<f64>,
    /// Mean of the exact plan's transit over the states, seconds (the scale of the gaps).
    pub mean_least_s: Option<f64>,
    /// The state of the largest gap; `None` where the gap is nowhere above the tolerance.
    pub worst: Option<WorstState>,
}

/// Every non-terminal state of an n-room world, as `(searched mask, location)`, mask by mask.
pub fn scored_states(n: usize) -> impl Iterator<Item = (usize, usize)> {
    let full = (1usize << n) - 1;
    (0..full).flat_map(move |m| (0..n).map(move |l| (m, l)))
}

/// What is left to fly, in metres, after each action in (`location`, `searched`) followed by
/// the exact plan: searching the current room (if unsearched), or moving to room `a` (charged
/// the shortest transit, whatever room it is). `INFINITY` where the action makes no progress (a
/// searched room searched again, a room out of reach) or gives up a room the plan reaches. The
/// least of them is the exact plan's value.
pub fn q_from_values(world: &GlobalWorld, location: usize, searched: &[bool]) -> Vec<f64> {
    let Ok(best) = world.plan().remaining(location, searched) else {
        return vec![f64::INFINITY; world.rooms()];
    };
    (0..world.rooms())
        .map(|a| q_of(world, location, searched, best, a))
        .collect()
}

/// One entry of [`q_from_values`]: `best` is the state's value.
fn q_of(world: &GlobalWorld, location: usize, searched: &[bool], best: Remaining, a: usize) -> f64 {
    let c = world.closure();
    if a == location {
        return if searched[a] {
            f64::INFINITY
        } else {
            best.transit_m
        };
    }
    if !c[location][a].is_finite() {
        return f64::INFINITY;
    }
    match world.plan().remaining(a, searched) {
        Ok(r) if r.unreached == best.unreached => c[location][a] + r.transit_m,
        _ => f64::INFINITY,
    }
}

/// The least transit, metres, of a route from (`location`, `searched`) that searches room `j`
/// next, for each room (`INFINITY` for searched rooms and rooms out of reach). Their least is
/// the exact plan's value, and the current room, if unsearched, is always among the best.
pub fn tour_values(world: &GlobalWorld, location: usize, searched: &[bool]) -> Vec<f64> {
    let plan = world.plan();
    let c = world.closure();
    (0..world.rooms())
        .map(|j| {
            if searched.get(j).is_none_or(|&s| s) || !c[location][j].is_finite() {
                return f64::INFINITY;
            }
            let mut after = searched.to_vec();
            after[j] = true;
            plan.remaining(j, &after)
                .map_or(f64::INFINITY, |r| c[location][j] + r.transit_m)
        })
        .collect()
}

/// Scores `decider` on one world (every state).
pub fn score_decider(
    world: &GlobalWorld,
    decider: &mut dyn GlobalDecider,
    opts: &GlobalOptions,
) -> Result<GlobalScore, GlobalEvalError> {
    score_worlds(std::slice::from_ref(world), decider, opts)
}

/// Scores one decider on several worlds, their counts added up (the means over all of them,
/// the worst state the worst of all).
pub fn score_worlds(
    worlds: &[GlobalWorld],
    decider: &mut dyn GlobalDecider,
    opts: &GlobalOptions,
) -> Result<GlobalScore, GlobalEvalError> {
    if !(opts.speed_mps.is_finite() && opts.speed_mps > 0.0) {
        return Err(GlobalEvalError::BadOptions(format!(
            "speed_mps must be positive, got {}",
            opts.speed_mps
        )));
    }
    let mut t = Tally::default();
    for w in worlds {
        decider.prepare(w)?;
        t.add(w, decider, opts);
    }
    Ok(t.finish())
}

/// Scores the mission's planner `kind` on `worlds`.
pub fn score_solver(
    worlds: &[GlobalWorld],
    kind: GlobalPlannerKind,
    opts: &GlobalOptions,
) -> Result<GlobalScore, GlobalEvalError> {
    score_worlds(worlds, &mut SolverDecider::new(kind), opts)
}

#[derive(Default)]
struct Tally {
    score: GlobalScore,
    gap_sum_s: f64,
    complete: usize,
    start_gap_sum_s: f64,
    start_complete: usize,
    least_sum_s: f64,
}

/// A decision that none was taken, in the action table.
const NO_ACTION: u8 = u8::MAX;

/// One scored state: the searched set as a bit mask and as flags, and the room.
struct State<'a> {
    mask: usize,
    loc: usize,
    searched: &'a [bool],
}

/// A rollout from (`loc`, `mask`) under `next(mask, loc)`, for a person: the rooms in the
/// order they are searched, a room the vehicle stops in without searching it in parentheses,
/// and how it ends when it does not finish (`-> 3 searched again`, `-> no decision`, `-> moves
/// in a cycle`).
pub fn describe_route(
    w: &GlobalWorld,
    mut loc: usize,
    mut mask: usize,
    next: &mut dyn FnMut(usize, usize) -> Option<usize>,
) -> String {
    let n = w.rooms();
    let c = w.closure();
    let mut parts: Vec<String> = Vec::new();
    let mut stopped: Option<usize> = None;
    let mut moves = 0;
    let end = loop {
        let open = (0..n).any(|r| mask & (1 << r) == 0 && (r == loc || c[loc][r].is_finite()));
        if !open {
            break None;
        }
        match next(mask, loc) {
            None => break Some("no decision".to_string()),
            Some(a) if a >= n => break Some(format!("room {a}, not on the map")),
            Some(a) if a == loc && mask & (1 << a) != 0 => {
                break Some(format!("{a} searched again"));
            }
            Some(a) if a == loc => {
                stopped = None;
                mask |= 1 << a;
                parts.push(a.to_string());
            }
            Some(a) => {
                if !c[loc][a].is_finite() {
                    break Some(format!("{a} out of reach"));
                }
                if let Some(p) = stopped.replace(a) {
                    parts.push(format!("({p})"));
                }
                loc = a;
                moves += 1;
                if moves > 2 * n * n {
                    break Some("moves in a cycle".to_string());
                }
            }
        }
    };
    if let Some(p) = stopped {
        parts.push(format!("({p})"));
    }
    let mut out = parts.join(" ");
    if let Some(e) = end {
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str("-> ");
        out.push_str(&e);
    }
    out
}

/// Rollout outcome of a state, in the resolution table.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Outcome {
    Unknown,
    /// Being followed (a move chain of this searched set).
    Open,
    /// Finishes: transit flown, metres, and rooms left unsearched at the end.
    Done(f64, usize),
    /// Never finishes.
    Stuck,
}

impl Tally {
    fn add(&mut self, w: &GlobalWorld, decider: &mut dyn GlobalDecider, opts: &GlobalOptions) {
        let n = w.rooms();
        let full = (1usize << n) - 1;
        let c = w.closure();
        let searched_of =
            |mask: usize| -> Vec<bool> { (0..n).map(|r| mask & (1 << r) != 0).collect() };
        // Nothing left the vehicle can reach from its (searched) room: the mission is over.
        let finished = |mask: usize, loc: usize| {
            mask & (1 << loc) != 0 && (0..n).all(|r| mask & (1 << r) != 0 || !c[loc][r].is_finite())
        };
        let mut actions = vec![NO_ACTION; (full + 1) * n];
        for mask in 0..full {
            let searched = searched_of(mask);
            for loc in 0..n {
                if !finished(mask, loc) {
                    actions[mask * n + loc] = decider
                        .decide(w, loc, &searched)
                        .and_then(|a| u8::try_from(a).ok())
                        .unwrap_or(NO_ACTION);
                }
            }
        }
        let outcome = rollouts(n, c, &actions, finished);
        for mask in 0..full {
            let searched = searched_of(mask);
            for loc in (0..n).filter(|&l| !finished(mask, l)) {
                let state = State {
                    mask,
                    loc,
                    searched: &searched,
                };
                self.judge(w, opts, &state, &actions, outcome[mask * n + loc]);
            }
        }
    }

    fn judge(
        &mut self,
        w: &GlobalWorld,
        opts: &GlobalOptions,
        state: &State<'_>,
        actions: &[u8],
        outcome: Outcome,
    ) {
        let n = w.rooms();
        let (mask, loc, searched) = (state.mask, state.loc, state.searched);
        let action = match actions[mask * n + loc] {
            NO_ACTION => None,
            a => Some(usize::from(a)),
        };
        let Ok(best) = w.plan().remaining(loc, searched) else {
            return;
        };
        let s = &mut self.score;
        s.states += 1;
        self.least_sum_s += best.transit_m / opts.speed_mps;
        let start = mask == 0;
        s.start_states += usize::from(start);
        if is_optimal(w, opts.cost, loc, searched, action, best) {
            s.optimal += 1;
        }
        let gap_s = match outcome {
            Outcome::Done(flown, left) if left == best.unreached => {
                Some(((flown - best.transit_m) / opts.speed_mps).max(0.0))
            }
            _ => None,
        };
        match gap_s {
            Some(g) => {
                self.complete += 1;
                self.gap_sum_s += g;
                s.max_gap_s = Some(s.max_gap_s.map_or(g, |m| m.max(g)));
                if start {
                    self.start_complete += 1;
                    self.start_gap_sum_s += g;
                    s.start_max_gap_s = Some(s.start_max_gap_s.map_or(g, |m| m.max(g)));
                }
                s.with_gap += usize::from(g * opts.speed_mps > OPTIMAL_TOLERANCE);
            }
            None => s.incomplete += 1,
        }
        let worse = match (&s.worst, gap_s) {
            (_, Some(g)) if g * opts.speed_mps <= OPTIMAL_TOLERANCE => false,
            (None, _) => true,
            (Some(old), Some(g)) => old.gap_s.is_some_and(|o| g > o),
            (Some(old), None) => old.gap_s.is_some(),
        };
        if worse {
            let plan = w.plan();
            s.worst = Some(WorstState {
                world: w.name.clone(),
                location: loc,
                searched: (0..n).filter(|&r| searched[r]).collect(),
                action,
                route: describe_route(w, loc, mask, &mut |m, l| match actions[m * n + l] {
                    NO_ACTION => None,
                    a => Some(usize::from(a)),
                }),
                exact_route: describe_route(w, loc, mask, &mut |m, l| {
                    let searched: Vec<bool> = (0..n).map(|r| m & (1 << r) != 0).collect();
                    plan.decide(&GlobalObservation {
                        location: l,
                        searched,
                    })
                    .ok()
                    .flatten()
                }),
                gap_s,
            });
        }
    }

    fn finish(self) -> GlobalScore {
        let mut s = self.score;
        let mean = |sum: f64, k: usize| (k > 0).then(|| sum / k as f64);
        s.optimal_pct = if s.states == 0 {
            f64::NAN
        } else {
            100.0 * s.optimal as f64 / s.states as f64
        };
        s.mean_gap_s = mean(self.gap_sum_s, self.complete);
        s.start_mean_gap_s = mean(self.start_gap_sum_s, self.start_complete);
        s.mean_least_s = mean(self.least_sum_s, s.states);
        s
    }
}

/// Whether `action` is optimal in (`loc`, `searched`) under `cost` (see the module docs).
fn is_optimal(
    w: &GlobalWorld,
    cost: MoveCost,
    loc: usize,
    searched: &[bool],
    action: Option<usize>,
    best: Remaining,
) -> bool {
    let Some(a) = action.filter(|&a| a < w.rooms()) else {
        return false;
    };
    match cost {
        MoveCost::Distance => q_of(w, loc, searched, best, a) <= best.transit_m + OPTIMAL_TOLERANCE,
        MoveCost::Paper => {
            if !searched[loc] {
                return a == loc;
            }
            let mut after = searched.to_vec();
            after[a] = true;
            !searched[a]
                && w.closure()[loc][a].is_finite()
                && w.plan()
                    .remaining(a, &after)
                    .is_ok_and(|r| r.unreached == best.unreached)
        }
    }
}

/// The rollout of every state under the decisions `actions` (`mask * n + loc`), resolved from
/// the fullest searched sets down: a search leads to a larger set, a move to the same set, so
/// each set's moves form chains that end in a search, a finished state, or a cycle.
fn rollouts(
    n: usize,
    c: &[Vec<f64>],
    actions: &[u8],
    finished: impl Fn(usize, usize) -> bool,
) -> Vec<Outcome> {
    let full = (1usize << n) - 1;
    let mut out = vec![Outcome::Unknown; (full + 1) * n];
    let mut chain = Vec::with_capacity(n);
    for mask in (0..=full).rev() {
        for start in 0..n {
            chain.clear();
            let mut cur = start;
            let end = loop {
                let i = mask * n + cur;
                match out[i] {
                    Outcome::Unknown => {}
                    Outcome::Open => break Outcome::Stuck,
                    done => break done,
                }
                if finished(mask, cur) {
                    let left = (0..n).filter(|&r| mask & (1 << r) == 0).count();
                    out[i] = Outcome::Done(0.0, left);
                    break out[i];
                }
                let a = usize::from(actions[i]);
                if a >= n || (a == cur && mask & (1 << cur) != 0) {
                    out[i] = Outcome::Stuck;
                    break Outcome::Stuck;
                }
                if a == cur {
                    out[i] = out[(mask | 1 << cur) * n + cur];
                    break out[i];
                }
                if !c[cur][a].is_finite() {
                    out[i] = Outcome::Stuck;
                    break Outcome::Stuck;
                }
                out[i] = Outcome::Open;
                chain.push(cur);
                cur = a;
            };
            let mut next = end;
            for &p in chain.iter().rev() {
                let a = usize::from(actions[mask * n + p]);
                next = match next {
                    Outcome::Done(flown, left) => Outcome::Done(c[p][a] + flown, left),
                    _ => Outcome::Stuck,
                };
                out[mask * n + p] = next;
            }
        }
    }
    out
}

/// One row of the global table: a decider on a world (or a group of labellings).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GlobalRow {
    /// Decider: `exact` or `greedy` (the mission's planners) or a policy name.
    pub policy: String,
    /// World: a four-room graph (`path`, ..., `K4`; `+ labellings` for every labelling) or a
    /// map name.
    pub world: String,
    /// Rooms of the world.
    pub rooms: usize,
    /// The cost that judged the actions optimal.
    pub cost: MoveCost,
    /// Whether a policy chose among the env's action mask (`false`: raw argmax, and the
    /// planners).
    pub masked: bool,
    /// Why the row has no figures (the policy cannot represent the world, too many states),
    /// else `None`.
    pub note: Option<String>,
    /// The figures (absent when `note` says why).
    #[serde(flatten)]
    pub score: Option<GlobalScore>,
}

/// How to run the global evaluation.
#[derive(Debug, Clone)]
pub struct GlobalOptions {
    /// Folder of the map files.
    pub maps_dir: PathBuf,
    /// Maps to score on, by name.
    pub maps: Vec<String>,
    /// Score on the six four-room graphs.
    pub four_room: bool,
    /// Also on every labelling of each of them (grouped per graph).
    pub labellings: bool,
    /// Score the mission's exact and greedy planners beside the policies.
    pub baselines: bool,
    /// The cost that judges an action optimal (the gaps are transit seconds either way):
    /// `Distance` (default) or `Paper`.
    pub cost: MoveCost,
    /// Transit speed the gaps are timed at, m/s: the per-axis velocity limit
    /// (`Limits::default().max_vel_xy_mps`, 0.5 m/s), the speed of case 2's path time.
    pub speed_mps: f64,
    /// Which worlds are scored whole.
    pub states: StateOptions,
}

impl Default for GlobalOptions {
    fn default() -> Self {
        Self {
            maps_dir: "maps".into(),
            maps: GLOBAL_MAPS.iter().map(|m| m.to_string()).collect(),
            four_room: true,
            labellings: true,
            baselines: true,
            cost: MoveCost::Distance,
            speed_mps: Limits::default().max_vel_xy_mps,
            states: StateOptions::default(),
        }
    }
}

/// The global evaluation's rows; serialises as `{"case": "global", "cost": ..., "rows": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GlobalReport {
    /// Always `global`.
    pub case: &'static str,
    /// The cost that judged the actions optimal.
    pub cost: MoveCost,
    /// Transit speed of the gaps, m/s.
    pub speed_mps: f64,
    /// Metres of a hop on the four-room graphs.
    pub hop_m: f64,
    /// The rows: per world, the planners, then each policy.
    pub rows: Vec<GlobalRow>,
}

/// The env configuration a policy was trained with (sidecar `training.environment`: `cost`,
/// `distance_weight`, `max_steps`, `location`; absent fields take the env's defaults). The
/// evaluation needs its `location` encoding (the observation); the cost it was trained with is
/// reported in the docs, not used.
pub fn training_config(policy: &Policy) -> Result<GlobalConfig, GlobalEvalError> {
    let bad = |reason: String| GlobalEvalError::TrainingEnv {
        name: policy.name().to_string(),
        reason,
    };
    let env = &policy.sidecar().training["environment"];
    let mut cfg = GlobalConfig::default();
    if let Some(c) = named(&env["cost"], "cost", "\"paper\" or \"distance\"").map_err(bad)? {
        cfg.cost = c;
    }
    match &env["distance_weight"] {
        serde_json::Value::Null => {}
        w => {
            cfg.distance_weight = Some(
                w.as_f64()
                    .ok_or_else(|| bad(format!("distance_weight is {w}, expected a number")))?,
            )
        }
    }
    match &env["max_steps"] {
        serde_json::Value::Null => {}
        s => {
            let steps = s
                .as_u64()
                .and_then(|s| u32::try_from(s).ok())
                .filter(|&s| s > 0);
            cfg.max_steps = Some(
                steps
                    .ok_or_else(|| bad(format!("max_steps is {s}, expected a positive integer")))?,
            )
        }
    }
    if let Some(l) = named(&env["location"], "location", "\"index\" or \"one-hot\"").map_err(bad)? {
        cfg.location = l;
    }
    Ok(cfg)
}

/// A sidecar field holding one of an env enum's names: absent is `None`, a known name its value,
/// anything else the reason it is refused.
fn named<T: std::str::FromStr<Err = EnvError>>(
    value: &serde_json::Value,
    key: &str,
    choices: &str,
) -> Result<Option<T>, String> {
    match value {
        serde_json::Value::Null => Ok(None),
        serde_json::Value::String(v) => v.parse().map(Some).map_err(|e: EnvError| e.to_string()),
        other => Err(format!("{key} is {other}, expected {choices}")),
    }
}

/// Whether the policy was trained with action masks (sidecar `training.algorithm`
/// `maskable_ppo`): then only its masked decisions mean anything.
fn trained_masked(policy: &Policy) -> bool {
    policy.sidecar().training["algorithm"].as_str() == Some("maskable_ppo")
}

/// A world of the table, or why it has none.
enum Entry {
    Worlds(String, Vec<GlobalWorld>),
    Skipped(String, usize, String),
}

/// Scores the exact and greedy planners and every global policy of `policies` on the six
/// four-room graphs (and their labellings) and every map of `opts.maps`: per world, the
/// planners, then each policy (masked as missions decide, and also raw where it was trained
/// without masks), or a row saying why the policy cannot represent the world. `progress` sees
/// each row as it is done.
pub fn eval_global(
    policies: &[Policy],
    opts: &GlobalOptions,
    progress: &mut dyn FnMut(&GlobalRow),
) -> Result<GlobalReport, GlobalEvalError> {
    let mut entries = Vec::new();
    if opts.four_room {
        for k in 0..FOUR_ROOM_GRAPHS.len() {
            let w = GlobalWorld::four_room(k, [0, 1, 2, 3])?;
            entries.push(Entry::Worlds(w.name.clone(), vec![w]));
        }
        if opts.labellings {
            for (k, graph) in FOUR_ROOM_GRAPH_NAMES.iter().enumerate() {
                let ws = GlobalWorld::four_room_labellings(k)?;
                entries.push(Entry::Worlds(
                    format!("{graph} + labellings ({})", ws.len()),
                    ws,
                ));
            }
        }
    }
    for name in &opts.maps {
        let map = load_map(&opts.maps_dir.join(format!("{name}.yaml")))?;
        let n = map.rooms.len();
        let states = n.checked_shl(n as u32).map(|p| p - n);
        if n > MAX_EXACT_ROOMS || states.is_none_or(|s| s > opts.states.max_states) {
            entries.push(Entry::Skipped(
                map.name.clone(),
                n,
                format!(
                    "{n} rooms: more states than the exact plan takes here (at most {MAX_EXACT_ROOMS} rooms and {} states)",
                    opts.states.max_states
                ),
            ));
            continue;
        }
        entries.push(Entry::Worlds(
            map.name.clone(),
            vec![GlobalWorld::from_map(&map)?],
        ));
    }
    let mut deciders = Vec::new();
    for policy in policies {
        let modes: &[bool] = if trained_masked(policy) {
            &[true]
        } else {
            &[false, true]
        };
        for &masked in modes {
            deciders.push((
                policy.name().to_string(),
                masked,
                PolicyDecider::new(policy.clone(), masked)?,
            ));
        }
    }
    let mut rows = Vec::new();
    for entry in &entries {
        let (world, ws) = match entry {
            Entry::Worlds(world, ws) => (world, ws),
            Entry::Skipped(world, n, why) => {
                let row = GlobalRow {
                    policy: "-".to_string(),
                    world: world.clone(),
                    rooms: *n,
                    cost: opts.cost,
                    masked: false,
                    note: Some(why.clone()),
                    score: None,
                };
                progress(&row);
                rows.push(row);
                continue;
            }
        };
        let rooms = ws.first().map_or(0, GlobalWorld::rooms);
        let mut push =
            |policy: &str, masked: bool, note: Option<String>, score: Option<GlobalScore>| {
                let row = GlobalRow {
                    policy: policy.to_string(),
                    world: world.clone(),
                    rooms,
                    cost: opts.cost,
                    masked,
                    note,
                    score,
                };
                progress(&row);
                rows.push(row);
            };
        if opts.baselines {
            for (name, kind) in [
                ("exact", GlobalPlannerKind::Exact),
                ("greedy", GlobalPlannerKind::Greedy),
            ] {
                push(name, false, None, Some(score_solver(ws, kind, opts)?));
            }
        }
        let mut said_why = Vec::new();
        for (name, masked, d) in &mut deciders {
            let why = ws.iter().find_map(|w| d.applies_to(w).err());
            match why {
                None => push(name, *masked, None, Some(score_worlds(ws, d, opts)?)),
                Some(why) if !said_why.contains(name) => {
                    said_why.push(name.clone());
                    push(name, false, Some(why), None);
                }
                Some(_) => {}
            }
        }
    }
    Ok(GlobalReport {
        case: "global",
        cost: opts.cost,
        speed_mps: opts.speed_mps,
        hop_m: HOP_M,
        rows,
    })
}

impl GlobalReport {
    /// The report: a heading, how to read it, the table, and the rows without figures.
    pub fn markdown(&self) -> String {
        let cost = cost_name(self.cost);
        let mut s = format!(
            "# Global planners and policies against the exact plan\n\n\
             Made by `scoutflow eval global{}` (`--json` for the rows, `--out DIR` for DIR/global.md and DIR/global.json). \
             Every state (location x searched set, the all-searched sets left out) of each world. \
             **Exact plan**: dynamic programming over (location, searched set), a move charged the shortest transit \
             through any rooms (the metric closure of the room distances; `scoutflow_global_planner::ExactPlan`). \
             **Gap**: the transit of the decider's own rollout from the state until every room is searched (each move \
             charged the shortest transit to the room it names), minus the exact plan's, in seconds at {} m/s (the \
             per-axis velocity limit, case 2's path time); a hop of a four-room graph is {} m, a map's distances are \
             the runner's (`room_distances`). **Incomplete**: rollouts that never finish (no decision, a searched room \
             searched again, moves in a cycle); they have no gap. **Optimal action**: judged by the {cost} cost{}. \
             `exact` and `greedy` are the mission's planners; `masked` policies choose among the unsearched reachable \
             rooms, as missions do, `raw` ones take the argmax of all logits.\n\n",
            if self.cost == MoveCost::Paper {
                " --paper-cost"
            } else {
                ""
            },
            self.speed_mps,
            self.hop_m,
            match self.cost {
                MoveCost::Distance => {
                    " (the action, followed by the exact plan, flies no more transit than the exact plan)"
                }
                MoveCost::Paper => {
                    " (+1 a new search, -1 a repeated one, -0.1 a move of any length: every move to an unsearched room ties)"
                }
            },
        );
        s.push_str(
            "| decider | world | rooms | actions | states | optimal action | gap mean s | gap worst s | states with a gap | incomplete | fresh start: gap mean, worst s | least transit mean s | worst state |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        let mut skipped = Vec::new();
        for r in &self.rows {
            let Some(x) = &r.score else {
                skipped.push(r);
                continue;
            };
            let actions = if r.policy == "exact" || r.policy == "greedy" {
                "planner"
            } else if r.masked {
                "masked"
            } else {
                "raw"
            };
            let worst = x.worst.as_ref().map_or("-".to_string(), |w| {
                let world = if w.world == r.world {
                    String::new()
                } else {
                    format!("{}: ", w.world)
                };
                format!(
                    "{world}at {}, searched {:?}: {} (exact: {}), {}",
                    w.location,
                    w.searched,
                    w.route,
                    w.exact_route,
                    w.gap_s
                        .map_or("never finishes".to_string(), |g| format!("{g:.1} s more")),
                )
            });
            s.push_str(&format!(
                "| {} | {} | {} | {actions} | {} | {} ({} %) | {} | {} | {} | {} | {}, {} | {} | {worst} |\n",
                r.policy,
                r.world,
                r.rooms,
                x.states,
                x.optimal,
                fmt_opt(Some(x.optimal_pct), 1),
                fmt_opt(x.mean_gap_s, 2),
                fmt_opt(x.max_gap_s, 1),
                x.with_gap,
                x.incomplete,
                fmt_opt(x.start_mean_gap_s, 2),
                fmt_opt(x.start_max_gap_s, 1),
                fmt_opt(x.mean_least_s, 1),
            ));
        }
        if !skipped.is_empty() {
            // One line per decider and reason, its worlds together.
            let mut lines: Vec<(&str, &str, Vec<String>)> = Vec::new();
            for r in skipped {
                let why = r.note.as_deref().unwrap_or("-");
                let world = format!("{} ({})", r.world, r.rooms);
                match lines
                    .iter_mut()
                    .find(|(d, w, _)| *d == r.policy.as_str() && *w == why)
                {
                    Some((_, _, worlds)) => worlds.push(world),
                    None => lines.push((r.policy.as_str(), why, vec![world])),
                }
            }
            s.push_str("\nWithout figures:\n\n| decider | worlds (rooms) | why |\n|---|---|---|\n");
            for (decider, why, worlds) in lines {
                s.push_str(&format!("| {decider} | {} | {why} |\n", worlds.join(", ")));
            }
        }
        s
    }
}

fn cost_name(cost: MoveCost) -> &'static str {
    match cost {
        MoveCost::Paper => "paper",
        MoveCost::Distance => "distance",
    }
}

/// Hop counts between rooms (breadth-first; `INFINITY` where unreachable), as the global env
/// computes them for the four-room graphs.
fn hops(adj: &[Vec<bool>]) -> Vec<Vec<f64>> {
    let n = adj.len();
    (0..n)
        .map(|s| {
            let mut d = vec![f64::INFINITY; n];
            d[s] = 0.0;
            let mut queue = std::collections::VecDeque::from([s]);
            while let Some(u) = queue.pop_front() {
                for v in 0..n {
                    if adj[u][v] && d[v].is_infinite() {
                        d[v] = d[u] + 1.0;
                        queue.push_back(v);
                    }
                }
            }
            d
        })
        .collect()
}

/// The 24 permutations of 0..4.
fn permutations4() -> Vec<[usize; 4]> {
    let mut out = Vec::with_capacity(24);
    for a in 0..4 {
        for b in (0..4).filter(|&b| b != a) {
            for c in (0..4).filter(|&c| c != a && c != b) {
                out.push([a, b, c, 6 - a - b - c]);
            }
        }
    }
    out
}
