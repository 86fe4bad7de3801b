//! The global env: the paper's MDP over rooms.
//!
//! Observation: the upper triangle of the adjacency matrix (row by row: (0,1), (0,2), ...,
//! (n-2,n-1)), the location (the room index as one float, the paper's form, or a one-hot of n
//! flags: [`LocationEncoding`]), one searched flag per room. Action: a room
//! index; the current room means "search it", another room "move there" (instantly, as in the
//! paper's training). Rewards: +1 searching an unsearched room, -1 searching a searched room, a
//! move costs 0.1 (paper form) or `distance_weight` times the distance (hops on the four-room
//! graphs, transit path metres on a map). The episode terminates when every room is searched and
//! is truncated after `max_steps` actions.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_map::Map;
use scoutflow_world::{World, WorldConfig};

use crate::graphs::hop_distances;
use crate::{
    Env, EnvError, FOUR_ROOM_GRAPHS, StepInfo, StepOut, check_len, four_room_adjacency,
    upper_triangle_len,
};

/// The largest room count of the global env (its solver's table has n 2^n entries).
pub const MAX_GLOBAL_ROOMS: usize = 16;

/// How a move is charged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MoveCost {
    /// The paper's constant -0.1.
    #[default]
    Paper,
    /// Minus the distance times the weight.
    Distance,
}

impl std::str::FromStr for MoveCost {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(MoveCost::Paper),
            "distance" => Ok(MoveCost::Distance),
            other => Err(EnvError::BadConfig(format!(
                "unknown cost {other:?}; choose paper or distance"
            ))),
        }
    }
}

/// How the observation gives the vehicle's room.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LocationEncoding {
    /// One value, the room index as a float (0, 1, ..., n-1).
    #[default]
    Index,
    /// n flags, 1 at the vehicle's room. A small network reads "the current room is searched"
    /// from it with one layer; from the index it must carve a bump per inner room out of tanh
    /// units, which TRPO with 2 x 8 units did not find (docs/eval/global.md).
    OneHot,
}

impl LocationEncoding {
    /// Values the location takes in the observation of `n` rooms.
    pub fn len(self, n: usize) -> usize {
        match self {
            Self::Index => 1,
            Self::OneHot => n,
        }
    }

    /// The encoding whose observation of `n` rooms has `obs_len` values, if one has.
    pub fn for_obs_len(n: usize, obs_len: usize) -> Option<Self> {
        [Self::Index, Self::OneHot]
            .into_iter()
            .find(|e| upper_triangle_len(n) + e.len(n) + n == obs_len)
    }

    /// Its name in configs and sidecars.
    pub fn name(self) -> &'static str {
        match self {
            Self::Index => "index",
            Self::OneHot => "one-hot",
        }
    }
}

impl std::str::FromStr for LocationEncoding {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "index" => Ok(Self::Index),
            "one-hot" => Ok(Self::OneHot),
            other => Err(EnvError::BadConfig(format!(
                "unknown location encoding {other:?}; choose index or one-hot"
            ))),
        }
    }
}

/// Configuration of [`GlobalEnv`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GlobalConfig {
    /// Move cost form.
    pub cost: MoveCost,
    /// Weight of the distance-aware cost per hop or metre; `None`: 0.1 per hop on the
    /// four-room graphs, 0.01 per metre on a map.
    pub distance_weight: Option<f64>,
    /// Actions before truncation; `None`: 20 on the four-room graphs, `max(20, 3 n)` on a map.
    pub max_steps: Option<u32>,
    /// Four-room graphs: relabel the rooms at random at each reset.
    pub permute: bool,
    /// Exploring starts: each reset draws the searched set too, uniformly from the sets that
    /// leave at least one room unsearched (the start room searched or not), so that training
    /// visits every state of the MDP, not only those a mission from scratch reaches: a swarm
    /// vehicle meets rooms searched or claimed by others. Off: nothing is searched at reset
    /// (the paper's episodes).
    pub exploring_starts: bool,
    /// How the observation gives the vehicle's room.
    pub location: LocationEncoding,
}

#[derive(Debug, Clone)]
enum Source {
    FourRoom,
    Fixed {
        adj: Vec<Vec<bool>>,
        dist: Vec<Vec<f64>>,
    },
}

/// The global env (Discrete(n) actions). See the module docs.
#[derive(Debug, Clone)]
pub struct GlobalEnv {
    cfg: GlobalConfig,
    source: Source,
    weight: f64,
    max_steps: u32,
    rng: ChaCha8Rng,
    adj: Vec<Vec<bool>>,
    dist: Vec<Vec<f64>>,
    graph: Option<usize>,
    location: usize,
    searched: Vec<bool>,
    obs: Vec<f32>,
    steps: u32,
    done: bool,
}

impl GlobalEnv {
    /// The paper's form: one of the six connected four-room graphs per reset.
    pub fn four_room(cfg: GlobalConfig) -> Result<Self, EnvError> {
        let adj = four_room_adjacency(0).unwrap_or_default();
        let dist = hop_distances(&adj);
        Self::build(cfg, Source::FourRoom, adj, dist, 0.1, 20)
    }

    /// The N-room form of a map: its room graph, distances the transit path lengths in metres.
    pub fn from_map(map: Map, cfg: GlobalConfig) -> Result<Self, EnvError> {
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
        let world = World::new(map, WorldConfig::default());
        let dist = scoutflow_runner::room_distances(&world);
        let steps = (3 * n as u32).max(20);
        Self::from_graph(adj, dist, cfg, 0.01, steps)
    }

    /// A fixed graph: adjacency and distances (n x n), default weight and step limit.
    pub fn from_graph(
        adj: Vec<Vec<bool>>,
        dist: Vec<Vec<f64>>,
        cfg: GlobalConfig,
        default_weight: f64,
        default_max_steps: u32,
    ) -> Result<Self, EnvError> {
        let n = adj.len();
        if !(2..=MAX_GLOBAL_ROOMS).contains(&n) {
            return Err(EnvError::BadConfig(format!(
                "the global env needs 2 to {MAX_GLOBAL_ROOMS} rooms, got {n}"
            )));
        }
        let square = |m: usize| m == n;
        if !adj.iter().all(|r| square(r.len()))
            || dist.len() != n
            || !dist
                .iter()
                .all(|r| square(r.len()) && r.iter().all(|d| !d.is_nan() && *d >= 0.0))
        {
            return Err(EnvError::BadConfig(
                "adjacency and distances must be n x n, distances non-negative".into(),
            ));
        }
        let source = Source::Fixed {
            adj: adj.clone(),
            dist: dist.clone(),
        };
        Self::build(cfg, source, adj, dist, default_weight, default_max_steps)
    }

    fn build(
        cfg: GlobalConfig,
        source: Source,
        adj: Vec<Vec<bool>>,
        dist: Vec<Vec<f64>>,
        default_weight: f64,
        default_max_steps: u32,
    ) -> Result<Self, EnvError> {
        let weight = cfg.distance_weight.unwrap_or(default_weight);
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(EnvError::BadConfig(format!(
                "distance_weight must be finite and non-negative, got {weight}"
            )));
        }
        let max_steps = cfg.max_steps.unwrap_or(default_max_steps);
        if max_steps == 0 {
            return Err(EnvError::BadConfig("max_steps must be at least 1".into()));
        }
        let n = adj.len();
        Ok(Self {
            cfg,
            source,
            weight,
            max_steps,
            rng: ChaCha8Rng::seed_from_u64(0),
            adj,
            dist,
            graph: None,
            location: 0,
            searched: vec![false; n],
            obs: vec![0.0; upper_triangle_len(n) + cfg.location.len(n) + n],
            steps: 0,
            done: true,
        })
    }

    /// Number of rooms (and of actions).
    pub fn rooms(&self) -> usize {
        self.adj.len()
    }

    /// Which of [`FOUR_ROOM_GRAPHS`] this episode uses (four-room form).
    pub fn graph_index(&self) -> Option<usize> {
        self.graph
    }

    /// Adjacency of this episode's graph.
    pub fn adjacency(&self) -> &[Vec<bool>] {
        &self.adj
    }

    /// Where the vehicle is and which rooms are searched.
    pub fn state(&self) -> (usize, &[bool]) {
        (self.location, &self.searched)
    }

    /// Puts the episode in a given state (for solvers and tests): location and searched flags.
    pub fn set_state(&mut self, location: usize, searched: &[bool]) -> Result<(), EnvError> {
        let n = self.rooms();
        if location >= n || searched.len() != n {
            return Err(EnvError::BadConfig(format!(
                "state needs a location below {n} and {n} searched flags"
            )));
        }
        self.location = location;
        self.searched = searched.to_vec();
        self.steps = 0;
        self.done = searched.iter().all(|&s| s);
        self.write_obs();
        Ok(())
    }

    /// What a move from `a` to `b` costs (positive), `None` if `b` cannot be reached.
    pub fn move_cost(&self, a: usize, b: usize) -> Option<f64> {
        let d = *self.dist.get(a)?.get(b)?;
        if !d.is_finite() {
            return None;
        }
        Some(match self.cfg.cost {
            MoveCost::Paper => 0.1,
            MoveCost::Distance => self.weight * d,
        })
    }

    /// The optimal return from every (location, searched set) state: `v[mask * n + loc]`,
    /// ignoring the step limit (exact dynamic programming, Bellman over the searched set).
    pub fn solve(&self) -> Vec<f64> {
        let n = self.rooms();
        let full = (1usize << n) - 1;
        let mut v = vec![f64::NEG_INFINITY; (full + 1) * n];
        for loc in 0..n {
            v[full * n + loc] = 0.0;
        }
        for mask in (0..full).rev() {
            for loc in 0..n {
                let mut best = f64::NEG_INFINITY;
                for j in (0..n).filter(|j| mask & (1 << j) == 0) {
                    let cost = if j == loc {
                        Some(0.0)
                    } else {
                        self.move_cost(loc, j)
                    };
                    if let Some(c) = cost {
                        best = best.max(1.0 - c + v[(mask | 1 << j) * n + j]);
                    }
                }
                v[mask * n + loc] = best;
            }
        }
        v
    }

    /// The return of each action now followed by optimal play ([`GlobalEnv::solve`]).
    pub fn q_values(&self) -> Vec<f64> {
        let n = self.rooms();
        let v = self.solve();
        let mask: usize = (0..n).filter(|&r| self.searched[r]).map(|r| 1 << r).sum();
        (0..n)
            .map(|a| {
                if a == self.location {
                    if self.searched[a] {
                        -1.0 + v[mask * n + a]
                    } else {
                        1.0 + v[(mask | 1 << a) * n + a]
                    }
                } else {
                    self.move_cost(self.location, a)
                        .map_or(f64::NEG_INFINITY, |c| -c + v[mask * n + a])
                }
            })
            .collect()
    }

    fn write_obs(&mut self) {
        let n = self.rooms();
        let mut k = 0;
        for i in 0..n {
            for j in i + 1..n {
                self.obs[k] = f32::from(u8::from(self.adj[i][j]));
                k += 1;
            }
        }
        let flags = match self.cfg.location {
            LocationEncoding::Index => {
                self.obs[k] = self.location as f32;
                k + 1
            }
            LocationEncoding::OneHot => {
                for (r, o) in self.obs[k..k + n].iter_mut().enumerate() {
                    *o = f32::from(u8::from(r == self.location));
                }
                k + n
            }
        };
        for (o, s) in self.obs[flags..].iter_mut().zip(&self.searched) {
            *o = f32::from(u8::from(*s));
        }
    }
}

impl Env for GlobalEnv {
    fn obs_len(&self) -> usize {
        self.obs.len()
    }

    fn action_len(&self) -> usize {
        1
    }

    fn discrete_actions(&self) -> usize {
        self.rooms()
    }

    fn reset_into(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        check_len("observation buffer", obs.len(), self.obs.len())?;
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        if let Source::FourRoom = self.source {
            let k = self.rng.random_range(0..FOUR_ROOM_GRAPHS.len());
            let base = four_room_adjacency(k).unwrap_or_default();
            let mut perm = [0usize, 1, 2, 3];
            if self.cfg.permute {
                for i in (1..4).rev() {
                    perm.swap(i, self.rng.random_range(0..=i));
                }
            }
            let mut adj = vec![vec![false; 4]; 4];
            for i in 0..4 {
                for j in 0..4 {
                    adj[perm[i]][perm[j]] = base[i][j];
                }
            }
            self.dist = hop_distances(&adj);
            self.adj = adj;
            self.graph = Some(k);
        } else if let Source::Fixed { adj, dist } = &self.source {
            self.adj = adj.clone();
            self.dist = dist.clone();
        }
        let n = self.rooms();
        self.location = self.rng.random_range(0..n);
        self.searched = vec![false; n];
        if self.cfg.exploring_starts {
            // A uniform set among the 2^n - 1 that are not "all searched" (n <= 16).
            let all = (1u32 << n) - 1;
            let set = self.rng.random_range(0..all);
            for (i, s) in self.searched.iter_mut().enumerate() {
                *s = set & (1 << i) != 0;
            }
        }
        self.steps = 0;
        self.done = false;
        self.write_obs();
        obs.copy_from_slice(&self.obs);
        Ok(())
    }

    fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOut, EnvError> {
        check_len("observation buffer", obs.len(), self.obs.len())?;
        let n = self.rooms();
        let a = match action {
            [a] if a.is_finite() && a.fract() == 0.0 && *a >= 0.0 && (*a as usize) < n => {
                *a as usize
            }
            _ => {
                return Err(EnvError::BadAction(format!(
                    "a global action is one room index in 0..{n}, got {action:?}"
                )));
            }
        };
        if self.done {
            return Err(EnvError::NeedsReset);
        }
        let mut new_cells = 0;
        let reward = if a == self.location {
            if self.searched[a] {
                -1.0
            } else {
                self.searched[a] = true;
                new_cells = 1;
                1.0
            }
        } else {
            match self.move_cost(self.location, a) {
                Some(c) => {
                    self.location = a;
                    -c
                }
                None => -1.0,
            }
        };
        self.steps += 1;
        let all = self.searched.iter().all(|&s| s);
        let terminated = all;
        let truncated = !terminated && self.steps >= self.max_steps;
        self.done = terminated || truncated;
        self.write_obs();
        obs.copy_from_slice(&self.obs);
        let searched = self.searched.iter().filter(|&&s| s).count();
        Ok(StepOut {
            reward: reward as f32,
            terminated,
            truncated,
            info: StepInfo {
                steps: self.steps,
                time_s: 0.0,
                new_cells,
                collision: false,
                success: all,
                progress: searched as f64 / n as f64,
            },
        })
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    /// Useful actions: the unsearched rooms that can be reached (all true once none is left).
    fn action_mask_into(&self, mask: &mut [bool]) {
        let mut any = false;
        for (r, m) in mask.iter_mut().enumerate() {
            *m = r < self.rooms()
                && !self.searched[r]
                && (r == self.location || self.move_cost(self.location, r).is_some());
            any |= *m;
        }
        if !any {
            mask.fill(true);
        }
    }
}
