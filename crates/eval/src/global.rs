//! The learned global policies scored against the exact solver (`scoutflow eval global`).
//!
//! For every state of a world (location x searched set, the terminal "all searched" sets left
//! out) the decider's room is compared with the optimal actions of [`GlobalEnv`]'s exact
//! solution ([`GlobalEnv::solve`]): every action whose Q-value is within [`OPTIMAL_TOLERANCE`]
//! of the best counts as optimal (ties are optimal). The regret of a state is `Q* - Q(action)`.
//! The policy sees exactly what it was trained on: the env's own observation after
//! [`GlobalEnv::set_state`], and the env's action mask where the mission applies one. The mission
//! view rolls the decider out from every start room (nothing searched) in the env itself and
//! compares its cost (rooms searched minus return) and its flown distance with the optimum.
//!
//! Worlds: the six connected four-room graphs (with every labelling, as the policy was trained
//! with relabelling), and the maps whose room count a policy fits. The env is built with the
//! policy's training cost (sidecar `training.environment`). The mission's exact and greedy
//! planners ([`GlobalPlanner`]) are scored beside it.

use std::collections::BTreeSet;
use std::path::PathBuf;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_env::{
    Env, EnvError, FOUR_ROOM_GRAPHS, GlobalConfig, GlobalEnv, MAX_GLOBAL_ROOMS, MoveCost,
    four_room_adjacency,
};
use scoutflow_global_planner::{
    GlobalObservation, GlobalPlanner, GlobalPlannerError, GlobalPlannerKind, best_order,
};
use scoutflow_map::{Map, MapError, load_map};
use scoutflow_policy::{OnnxGlobalPolicy, Policy, PolicyError};
use scoutflow_world::{World, WorldConfig};
use serde::Serialize;

use crate::common::fmt_opt;

/// Two Q-values this close are a tie: both actions are optimal.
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
    /// A policy's observation length is not the env's.
    #[error(
        "policy {name} takes {want} observation values, the global env of {world} gives {have}"
    )]
    ObservationSize {
        /// Policy name.
        name: String,
        /// World name.
        world: String,
        /// The policy's input size.
        want: usize,
        /// The env's observation length.
        have: usize,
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
    /// The mission's planner refused a world.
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

/// Picks a room for the state the env is in (`None`: no decision).
pub trait GlobalDecider {
    /// The room chosen in `env`'s current state.
    fn decide(&mut self, env: &GlobalEnv) -> Option<usize>;
}

impl<F: FnMut(&GlobalEnv) -> Option<usize>> GlobalDecider for F {
    fn decide(&mut self, env: &GlobalEnv) -> Option<usize> {
        self(env)
    }
}

/// A learned global policy deciding from the env's own observation, with or without the env's
/// action mask (missions apply the mask).
#[derive(Debug, Clone)]
pub struct PolicyDecider {
    policy: OnnxGlobalPolicy,
    masked: bool,
}

impl PolicyDecider {
    /// Wraps `policy`; `masked`: choose among [`Env::action_mask_into`]'s rooms only.
    pub fn new(policy: Policy, masked: bool) -> Result<Self, GlobalEvalError> {
        let name = policy.name().to_string();
        let policy = OnnxGlobalPolicy::new(policy)
            .map_err(|source| GlobalEvalError::Policy { name, source })?;
        Ok(Self { policy, masked })
    }

    /// Rooms the policy chooses among.
    pub fn rooms(&self) -> usize {
        self.policy.n_rooms()
    }

    /// Inference errors so far (each one a state without a decision).
    pub fn error_count(&self) -> u64 {
        self.policy.error_count()
    }
}

impl GlobalDecider for PolicyDecider {
    fn decide(&mut self, env: &GlobalEnv) -> Option<usize> {
        if self.masked {
            let mut mask = vec![false; env.rooms()];
            env.action_mask_into(&mut mask);
            self.policy.decide_masked(env.observation(), &mask)
        } else {
            self.policy.decide(env.observation())
        }
    }
}

/// The mission's planner ([`GlobalPlanner`]) asked with the env's state.
#[derive(Debug, Clone)]
pub struct SolverDecider(GlobalPlanner);

impl SolverDecider {
    /// The planner `kind` over the distances `dist` (the world's [`GlobalWorld::dist`]).
    pub fn new(kind: GlobalPlannerKind, dist: Vec<Vec<f64>>) -> Result<Self, GlobalPlannerError> {
        GlobalPlanner::new(kind, dist).map(Self)
    }
}

impl GlobalDecider for SolverDecider {
    fn decide(&mut self, env: &GlobalEnv) -> Option<usize> {
        let (location, searched) = env.state();
        let obs = GlobalObservation {
            location,
            searched: searched.to_vec(),
        };
        self.0.decide(&obs).ok().flatten()
    }
}

/// One world to score on: its global env and the distances the mission's planner uses.
#[derive(Debug, Clone)]
pub struct GlobalWorld {
    /// Name in the tables.
    pub name: String,
    /// The env (its state is set per scored state).
    pub env: GlobalEnv,
    /// Distances between rooms: hops on a four-room graph, transit metres on a map.
    pub dist: Vec<Vec<f64>>,
}

impl GlobalWorld {
    /// Graph `k` of [`FOUR_ROOM_GRAPHS`] with room `i` relabelled `perm[i]` (identity: the graph
    /// as listed), as [`GlobalEnv::four_room`] builds it at a reset (weight 0.1, 20 steps).
    pub fn four_room(
        k: usize,
        perm: [usize; 4],
        cfg: GlobalConfig,
    ) -> Result<Self, GlobalEvalError> {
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
        let dist = hops(&adj);
        let env = GlobalEnv::from_graph(adj, dist.clone(), cfg, 0.1, 20).map_err(|source| {
            GlobalEvalError::Env {
                world: name.clone(),
                source,
            }
        })?;
        Ok(Self { name, env, dist })
    }

    /// Every distinct labelling of graph `k` (38 labelled graphs over the six).
    pub fn four_room_labellings(k: usize, cfg: GlobalConfig) -> Result<Vec<Self>, GlobalEvalError> {
        let mut out: Vec<Self> = Vec::new();
        for perm in permutations4() {
            let w = Self::four_room(k, perm, cfg)?;
            if !out.iter().any(|o| o.env.adjacency() == w.env.adjacency()) {
                out.push(w);
            }
        }
        Ok(out)
    }

    /// The N-room form of a map ([`GlobalEnv::from_map`]), distances the transit metres.
    pub fn from_map(map: Map, cfg: GlobalConfig) -> Result<Self, GlobalEvalError> {
        let name = map.name.clone();
        let dist =
            scoutflow_runner::room_distances(&World::new(map.clone(), WorldConfig::default()));
        let env = GlobalEnv::from_map(map, cfg).map_err(|source| GlobalEvalError::Env {
            world: name.clone(),
            source,
        })?;
        Ok(Self { name, env, dist })
    }

    fn env_err(&self, source: EnvError) -> GlobalEvalError {
        GlobalEvalError::Env {
            world: self.name.clone(),
            source,
        }
    }
}

/// Which states are scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateOptions {
    /// Score every state when a world has at most this many (n (2^n - 1)).
    pub max_exhaustive: usize,
    /// Otherwise this many distinct states, drawn with `seed`.
    pub samples: usize,
    /// Seed of the sample.
    pub seed: u64,
}

impl Default for StateOptions {
    fn default() -> Self {
        Self {
            max_exhaustive: 100_000,
            samples: 20_000,
            seed: 0,
        }
    }
}

/// The state where a decider lost the most.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstState {
    /// World (a labelling of a four-room graph names its permutation).
    pub world: String,
    /// Room the vehicle is in.
    pub location: usize,
    /// Rooms searched.
    pub searched: Vec<usize>,
    /// The decider's room (`None`: no decision).
    pub action: Option<usize>,
    /// The optimal rooms.
    pub optimal: Vec<usize>,
    /// `Q* - Q(action)`; infinite (null in JSON) for no decision or an unreachable room.
    pub regret: f64,
}

/// What one decider scored over one or more worlds.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct GlobalScore {
    /// States scored.
    pub states: usize,
    /// Whether the states are a seeded sample (else all of them).
    pub sampled: bool,
    /// States where the decider took an optimal action.
    pub optimal: usize,
    /// `optimal / states`, percent.
    pub optimal_pct: f64,
    /// States where the action is optimal in [`GlobalEnv::solve`]'s own Bellman form (each
    /// action visits and searches an unsearched room: the exact planner's tours). Equal to
    /// `optimal` where the distances are a metric (the four-room graphs); on a map whose transit
    /// distances are not (see `docs/eval/global.md`) the env's Q-values can prefer a detour
    /// through a searched room that no tour takes.
    pub tour_optimal: usize,
    /// `tour_optimal / states`, percent.
    pub tour_optimal_pct: f64,
    /// States without a usable decision (none, a room out of range, an unreachable room).
    pub no_action: usize,
    /// Mean regret over the states with a usable decision.
    pub mean_regret: f64,
    /// Largest regret over the states with a usable decision.
    pub max_regret: f64,
    /// The state of the largest regret (no decision counts as the largest); `None` if optimal
    /// everywhere.
    pub worst: Option<WorstState>,
    /// Rollouts: one per start room of each world, nothing searched.
    pub rollouts: usize,
    /// Rollouts that did not search every room (truncated, or no decision).
    pub incomplete: usize,
    /// Decisions taken along the rollouts.
    pub rollout_steps: usize,
    /// Of those, the optimal ones (the env's Q-values, as for the states).
    pub rollout_steps_optimal: usize,
    /// Mean of cost / optimal cost over the complete rollouts (cost: rooms minus return).
    pub mean_cost_ratio: Option<f64>,
    /// Largest cost ratio.
    pub max_cost_ratio: Option<f64>,
    /// Mean of distance flown / shortest tour (hops or metres, the mission's planner's
    /// [`best_order`]) over the complete rollouts.
    pub mean_distance_ratio: Option<f64>,
    /// Largest distance ratio.
    pub max_distance_ratio: Option<f64>,
}

/// Every (searched mask, location) scored on an n-room world, and whether it is a sample.
pub fn scored_states(n: usize, opts: &StateOptions) -> (Vec<(usize, usize)>, bool) {
    let full = (1usize << n) - 1;
    let total = n.saturating_mul(full);
    if total <= opts.max_exhaustive {
        let all = (0..full)
            .flat_map(|m| (0..n).map(move |l| (m, l)))
            .collect();
        return (all, false);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut set = BTreeSet::new();
    while set.len() < opts.samples.min(total) {
        set.insert((rng.random_range(0..full), rng.random_range(0..n)));
    }
    (set.into_iter().collect(), true)
}

/// The Q-value of each action in (`location`, `searched`) from the values `v` of
/// [`GlobalEnv::solve`]: the same sums as [`GlobalEnv::q_values`] (which solves anew per call).
pub fn q_from_values(env: &GlobalEnv, v: &[f64], location: usize, searched: &[bool]) -> Vec<f64> {
    let n = env.rooms();
    let mask: usize = (0..n).filter(|&r| searched[r]).map(|r| 1 << r).sum();
    (0..n)
        .map(|a| {
            if a == location {
                if searched[a] {
                    -1.0 + v[mask * n + a]
                } else {
                    1.0 + v[(mask | 1 << a) * n + a]
                }
            } else {
                env.move_cost(location, a)
                    .map_or(f64::NEG_INFINITY, |c| -c + v[mask * n + a])
            }
        })
        .collect()
}

#[derive(Default)]
struct Tally {
    score: GlobalScore,
    regret_sum: f64,
    cost_ratios: Vec<f64>,
    distance_ratios: Vec<f64>,
}

/// Scores `decider` on one world: every state (or a sample, [`StateOptions`]), then a rollout
/// from every start room.
pub fn score_decider(
    world: &GlobalWorld,
    decider: &mut dyn GlobalDecider,
    opts: &StateOptions,
) -> Result<GlobalScore, GlobalEvalError> {
    score_worlds(std::slice::from_ref(world), decider, opts)
}

/// Scores one decider on several worlds, their counts added up (the means over all of them,
/// the worst state the worst of all).
pub fn score_worlds(
    worlds: &[GlobalWorld],
    decider: &mut dyn GlobalDecider,
    opts: &StateOptions,
) -> Result<GlobalScore, GlobalEvalError> {
    let mut t = Tally::default();
    for w in worlds {
        t.add(w, decider, opts)?;
    }
    Ok(t.finish())
}

/// Scores the mission's planner `kind` on `worlds` (one planner per world, over its
/// distances), their counts added up as in [`score_worlds`].
pub fn score_solver(
    worlds: &[GlobalWorld],
    kind: GlobalPlannerKind,
    opts: &StateOptions,
) -> Result<GlobalScore, GlobalEvalError> {
    let mut t = Tally::default();
    for w in worlds {
        let mut d = SolverDecider::new(kind, w.dist.clone()).map_err(|source| {
            GlobalEvalError::Planner {
                world: w.name.clone(),
                source,
            }
        })?;
        t.add(w, &mut d, opts)?;
    }
    Ok(t.finish())
}

impl Tally {
    fn add(
        &mut self,
        w: &GlobalWorld,
        decider: &mut dyn GlobalDecider,
        opts: &StateOptions,
    ) -> Result<(), GlobalEvalError> {
        score_states(w, decider, opts, self)?;
        rollouts(w, decider, self)
    }

    fn finish(self) -> GlobalScore {
        let mut s = self.score;
        let decided = s.states - s.no_action;
        s.optimal_pct = pct(s.optimal, s.states);
        s.tour_optimal_pct = pct(s.tour_optimal, s.states);
        s.mean_regret = if decided == 0 {
            f64::NAN
        } else {
            self.regret_sum / decided as f64
        };
        let stats = |xs: &[f64]| {
            (!xs.is_empty()).then(|| {
                (
                    xs.iter().sum::<f64>() / xs.len() as f64,
                    xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                )
            })
        };
        (s.mean_cost_ratio, s.max_cost_ratio) = stats(&self.cost_ratios).unzip();
        (s.mean_distance_ratio, s.max_distance_ratio) = stats(&self.distance_ratios).unzip();
        s
    }
}

fn pct(part: usize, whole: usize) -> f64 {
    if whole == 0 {
        f64::NAN
    } else {
        100.0 * part as f64 / whole as f64
    }
}

/// How one decision compares with the exact solution.
struct Judgement {
    optimal: Vec<usize>,
    is_optimal: bool,
    tour_optimal: bool,
    regret: f64,
}

fn judge(env: &GlobalEnv, v: &[f64], action: Option<usize>) -> Judgement {
    let n = env.rooms();
    let (loc, searched) = env.state();
    let q = q_from_values(env, v, loc, searched);
    let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let optimal: Vec<usize> = (0..n)
        .filter(|&a| q[a] >= best - OPTIMAL_TOLERANCE)
        .collect();
    let tour = tour_values(env, v, loc, searched);
    let tour_best = tour.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Judgement {
        is_optimal: action.is_some_and(|a| optimal.contains(&a)),
        tour_optimal: action
            .and_then(|a| tour.get(a))
            .is_some_and(|&t| t >= tour_best - OPTIMAL_TOLERANCE),
        regret: action
            .and_then(|a| q.get(a))
            .map_or(f64::INFINITY, |qa| (best - qa).max(0.0)),
        optimal,
    }
}

/// The terms of [`GlobalEnv::solve`]'s Bellman step in (`location`, `searched`): for each
/// unsearched room, go there, search it, then play optimally (`-inf` for searched or
/// unreachable rooms). Their maximum is the state's value `v[mask * n + location]`.
pub fn tour_values(env: &GlobalEnv, v: &[f64], location: usize, searched: &[bool]) -> Vec<f64> {
    let n = env.rooms();
    let mask: usize = (0..n).filter(|&r| searched[r]).map(|r| 1 << r).sum();
    (0..n)
        .map(|j| {
            let cost = if searched[j] {
                None
            } else if j == location {
                Some(0.0)
            } else {
                env.move_cost(location, j)
            };
            cost.map_or(f64::NEG_INFINITY, |c| 1.0 - c + v[(mask | 1 << j) * n + j])
        })
        .collect()
}

fn score_states(
    w: &GlobalWorld,
    decider: &mut dyn GlobalDecider,
    opts: &StateOptions,
    t: &mut Tally,
) -> Result<(), GlobalEvalError> {
    let mut env = w.env.clone();
    let n = env.rooms();
    let v = env.solve();
    let (states, sampled) = scored_states(n, opts);
    t.score.sampled |= sampled;
    for (mask, loc) in states {
        let searched: Vec<bool> = (0..n).map(|r| mask & (1 << r) != 0).collect();
        env.set_state(loc, &searched).map_err(|e| w.env_err(e))?;
        let action = decider.decide(&env);
        let j = judge(&env, &v, action);
        t.score.states += 1;
        t.score.tour_optimal += usize::from(j.tour_optimal);
        if j.regret.is_finite() {
            t.regret_sum += j.regret;
            t.score.max_regret = t.score.max_regret.max(j.regret);
        } else {
            t.score.no_action += 1;
        }
        if j.is_optimal {
            t.score.optimal += 1;
        } else if t.score.worst.as_ref().is_none_or(|s| j.regret > s.regret) {
            t.score.worst = Some(WorstState {
                world: w.name.clone(),
                location: loc,
                searched: (0..n).filter(|&r| searched[r]).collect(),
                action,
                optimal: j.optimal,
                regret: j.regret,
            });
        }
    }
    Ok(())
}

fn rollouts(
    w: &GlobalWorld,
    decider: &mut dyn GlobalDecider,
    t: &mut Tally,
) -> Result<(), GlobalEvalError> {
    let mut env = w.env.clone();
    let n = env.rooms();
    let v = env.solve();
    let all: Vec<usize> = (0..n).collect();
    for start in 0..n {
        t.score.rollouts += 1;
        env.set_state(start, &vec![false; n])
            .map_err(|e| w.env_err(e))?;
        let (mut ret, mut flown) = (0.0f64, 0.0f64);
        let complete = loop {
            let loc = env.state().0;
            let action = decider.decide(&env);
            t.score.rollout_steps += 1;
            t.score.rollout_steps_optimal += usize::from(judge(&env, &v, action).is_optimal);
            let Some(a) = action.filter(|&a| a < n) else {
                break false;
            };
            if a != loc {
                flown += w.dist[loc][a];
            }
            let out = env.step(&[a as f32]).map_err(|e| w.env_err(e))?;
            ret += f64::from(out.reward);
            if out.terminated {
                break true;
            }
            if out.truncated {
                break false;
            }
        };
        if !complete {
            t.score.incomplete += 1;
            continue;
        }
        let ratio = |got: f64, best: f64| {
            if best > 1e-12 {
                got / best
            } else if got <= 1e-9 {
                1.0
            } else {
                f64::INFINITY
            }
        };
        t.cost_ratios
            .push(ratio(n as f64 - ret, n as f64 - v[start]));
        let shortest = best_order(&w.dist, start, &all).map_or(f64::NAN, |(d, _)| d);
        t.distance_ratios.push(ratio(flown, shortest));
    }
    Ok(())
}

/// One row of the global table: a decider on a world (or a group of labellings).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GlobalRow {
    /// Decider: a policy name, `exact` or `greedy` (the mission's planners).
    pub policy: String,
    /// World: a four-room graph (`path`, ..., `K4`; `+ labellings` for every labelling) or a
    /// map name.
    pub world: String,
    /// Rooms of the world.
    pub rooms: usize,
    /// Move cost of the env the states are scored in (the policy's training cost).
    pub cost: MoveCost,
    /// Whether the decider chose among the env's action mask (`false`: raw argmax).
    pub masked: bool,
    /// Why the row has no figures (no policy fits the map), else `None`.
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
    /// Score four-room policies on the six graphs.
    pub four_room: bool,
    /// Also on every labelling of the six graphs (the policy was trained with relabelling).
    pub labellings: bool,
    /// Score the mission's exact and greedy planners beside the policies.
    pub baselines: bool,
    /// Which states.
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
            states: StateOptions::default(),
        }
    }
}

/// The global evaluation's rows; serialises as `{"case": "global", "rows": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GlobalReport {
    /// Always `global`.
    pub case: &'static str,
    /// The rows, in the order they were scored.
    pub rows: Vec<GlobalRow>,
}

/// The env configuration a policy was trained with (sidecar `training.environment`: `cost`,
/// `distance_weight`, `max_steps`, `location`; absent fields take the env's defaults).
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

/// Scores every global policy of `policies` against the exact solution: each policy on the six
/// four-room graphs (four-room policies) and on every map of `opts.maps` whose room count it
/// fits, masked as missions decide and also raw where it was trained without masks; the
/// mission's exact and greedy planners beside it. `progress` sees each row as it is done.
pub fn eval_global(
    policies: &[Policy],
    opts: &GlobalOptions,
    progress: &mut dyn FnMut(&GlobalRow),
) -> Result<GlobalReport, GlobalEvalError> {
    let mut rows = Vec::new();
    let mut push = |row: GlobalRow, rows: &mut Vec<GlobalRow>| {
        progress(&row);
        rows.push(row);
    };
    let mut maps = Vec::new();
    for name in &opts.maps {
        maps.push(load_map(&opts.maps_dir.join(format!("{name}.yaml")))?);
    }
    let mut fitted = vec![false; maps.len()];
    let mut baselined: Vec<(String, GlobalConfig)> = Vec::new();
    for policy in policies {
        let cfg = training_config(policy)?;
        let n = PolicyDecider::new(policy.clone(), true)?.rooms();
        let mut groups: Vec<(String, Vec<GlobalWorld>)> = Vec::new();
        if n == 4 && opts.four_room {
            for k in 0..FOUR_ROOM_GRAPHS.len() {
                let w = GlobalWorld::four_room(k, [0, 1, 2, 3], cfg)?;
                groups.push((w.name.clone(), vec![w]));
            }
            if opts.labellings {
                for (k, graph) in FOUR_ROOM_GRAPH_NAMES.iter().enumerate() {
                    let ws = GlobalWorld::four_room_labellings(k, cfg)?;
                    let name = format!("{graph} + labellings ({})", ws.len());
                    groups.push((name, ws));
                }
            }
        }
        for (i, map) in maps.iter().enumerate() {
            if map.rooms.len() == n {
                fitted[i] = true;
                groups.push((
                    map.name.clone(),
                    vec![GlobalWorld::from_map(map.clone(), cfg)?],
                ));
            }
        }
        for (world, ws) in &groups {
            for w in ws {
                let have = w.env.obs_len();
                if have != policy.input_size() {
                    return Err(GlobalEvalError::ObservationSize {
                        name: policy.name().to_string(),
                        world: w.name.clone(),
                        want: policy.input_size(),
                        have,
                    });
                }
            }
            let modes: &[bool] = if trained_masked(policy) {
                &[true]
            } else {
                &[false, true]
            };
            for &masked in modes {
                let mut d = PolicyDecider::new(policy.clone(), masked)?;
                let score = score_worlds(ws, &mut d, &opts.states)?;
                push(row(policy.name(), world, ws, cfg, masked, score), &mut rows);
            }
            if opts.baselines && !baselined.iter().any(|(w, c)| w == world && *c == cfg) {
                baselined.push((world.clone(), cfg));
                for (name, kind) in [
                    ("exact", GlobalPlannerKind::Exact),
                    ("greedy", GlobalPlannerKind::Greedy),
                ] {
                    let score = score_solver(ws, kind, &opts.states)?;
                    push(row(name, world, ws, cfg, false, score), &mut rows);
                }
            }
        }
    }
    for (map, _) in maps.iter().zip(&fitted).filter(|(_, f)| !**f) {
        let n = map.rooms.len();
        push(
            GlobalRow {
                policy: "-".to_string(),
                world: map.name.clone(),
                rooms: n,
                cost: MoveCost::default(),
                masked: false,
                note: Some(if n > MAX_GLOBAL_ROOMS {
                    format!(
                        "no global policy here chooses among {n} rooms (the global env takes at most {MAX_GLOBAL_ROOMS})"
                    )
                } else {
                    format!("no global policy here chooses among {n} rooms")
                }),
                score: None,
            },
            &mut rows,
        );
    }
    Ok(GlobalReport {
        case: "global",
        rows,
    })
}

fn row(
    policy: &str,
    world: &str,
    ws: &[GlobalWorld],
    cost: GlobalConfig,
    masked: bool,
    score: GlobalScore,
) -> GlobalRow {
    GlobalRow {
        policy: policy.to_string(),
        world: world.to_string(),
        rooms: ws.first().map_or(0, |w| w.env.rooms()),
        cost: cost.cost,
        masked,
        note: None,
        score: Some(score),
    }
}

impl GlobalReport {
    /// Whether every policy row (not the baselines) took an optimal action in every state.
    pub fn policies_optimal(&self) -> bool {
        self.rows
            .iter()
            .filter(|r| r.policy != "exact" && r.policy != "greedy")
            .filter_map(|r| r.score.as_ref())
            .all(|s| s.optimal == s.states)
    }

    /// The markdown table: one line per row.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| decider | world | rooms | cost | actions | states | optimal | tour-optimal | mean regret | max regret | worst state | rollouts: optimal steps, incomplete | cost / optimal: mean, max | distance / shortest: mean, max |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            let cost = match r.cost {
                MoveCost::Paper => "paper",
                MoveCost::Distance => "distance",
            };
            let Some(x) = &r.score else {
                s.push_str(&format!(
                    "| {} | {} | {} | - | - | - | - | - | - | - | {} | - | - | - |\n",
                    r.policy,
                    r.world,
                    r.rooms,
                    r.note.as_deref().unwrap_or("-")
                ));
                continue;
            };
            let worst = x.worst.as_ref().map_or("-".to_string(), |w| {
                let world = if w.world == r.world {
                    String::new()
                } else {
                    format!("{}: ", w.world)
                };
                format!(
                    "{world}at {}, searched {:?}: took {}, optimal {:?}",
                    w.location,
                    w.searched,
                    w.action.map_or("none".to_string(), |a| a.to_string()),
                    w.optimal,
                )
            });
            let pair =
                |a: Option<f64>, b: Option<f64>| format!("{}, {}", fmt_opt(a, 3), fmt_opt(b, 3));
            s.push_str(&format!(
                "| {} | {} | {} | {cost} | {} | {}{} | {} ({} %) | {} ({} %) | {} | {} | {worst} | {} of {}, {} of {} | {} | {} |\n",
                r.policy,
                r.world,
                r.rooms,
                if r.masked { "masked" } else { "raw" },
                x.states,
                if x.sampled { " (sample)" } else { "" },
                x.optimal,
                fmt_opt(Some(x.optimal_pct), 1),
                x.tour_optimal,
                fmt_opt(Some(x.tour_optimal_pct), 1),
                fmt_opt(Some(x.mean_regret), 4),
                fmt_opt(Some(x.max_regret), 3),
                x.rollout_steps_optimal,
                x.rollout_steps,
                x.incomplete,
                x.rollouts,
                pair(x.mean_cost_ratio, x.max_cost_ratio),
                pair(x.mean_distance_ratio, x.max_distance_ratio),
            ));
        }
        s
    }
}

/// Hop counts between rooms (breadth-first; `INFINITY` where unreachable): the distances of
/// the four-room graphs, as [`GlobalEnv::four_room`] computes them.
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
