//! Imitation data sets (DART, Laskey et al. 2017): missions flown by the scripted search expert
//! with noise injected into its actions, every visited observation labelled with the expert's
//! clean action.
//!
//! File format (`PREFIX.bin` + `PREFIX.json`): the binary file is rows of little-endian f32,
//! each the observation (`obs_len` values) then the action (3 values, in [-0.25, 0.25]); the
//! JSON header beside it gives the counts, the seed, the noise and the command.

use std::io::Write;
use std::path::Path;
use std::sync::{Arc, Mutex};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::lanes::{LaneParams, LaneSearch};
use scoutflow_local_planner::recording::{ActionNoise, RecordBuffer, Recorder};
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_map::{Map, MapSpec, ObstacleSpec, RoomKind, ShapeSpec};
use scoutflow_msg::Pose2;
use scoutflow_vehicle::{ModelKind, PoseNoise};
use scoutflow_world::{World, WorldConfig};
use serde::Serialize;

use scoutflow_runner::{Goal, MissionConfig, MissionSummary, RunnerError, run_mission_with};

/// The scripted transit's hazard distance when `policies/transit-dart` was collected (0.5 m; the
/// planner's default is now [`scoutflow_local_planner::scripted::TRANSIT_D_SAFE_M`]). Transit
/// datasets keep the old expert so the shipped policy's command reproduces it (as far as the
/// paths go: issue 18 re-planned the transit paths with the vehicle's real clearance, so a
/// collection now flies other paths than the one the shipped policy learned from).
pub const DART_TRANSIT_EXPERT_D_SAFE_M: f64 = 0.5;

/// How far a drawn start pose keeps from every wall and obstacle, metres.
pub const START_CLEARANCE_M: f64 = 0.6;
/// Free ring between a generated obstacle and the walls, metres.
pub const OBSTACLE_RING_M: f64 = 1.5;

/// A random single room: sides 4..10 m on the 0.5 m grid, with probability one half one box
/// obstacle (sides 1..3 m, random yaw) that keeps a [`OBSTACLE_RING_M`] free ring to the walls.
/// `None` when the map validator refuses the draw.
pub fn random_room(rng: &mut ChaCha8Rng) -> Option<Map> {
    random_room_with(rng, 0.5)
}

/// [`random_room`] with probability `p_obstacle` (clamped to 0..=1) of the box obstacle instead
/// of one half; the draw for 0.5 is exactly [`random_room`]'s.
pub fn random_room_with(rng: &mut ChaCha8Rng, p_obstacle: f64) -> Option<Map> {
    let side = |rng: &mut ChaCha8Rng| 4.0 + 0.5 * f64::from(rng.random_range(0..=12u32));
    let (w, h) = (side(rng), side(rng));
    let mut obstacles = Vec::new();
    let p = if p_obstacle.is_finite() {
        p_obstacle.clamp(0.0, 1.0)
    } else {
        0.5
    };
    if rng.random_bool(p) {
        let size = [rng.random_range(1.0..=3.0), rng.random_range(1.0..=3.0)];
        let half_diag = 0.5 * f64::hypot(size[0], size[1]);
        let (lo_x, hi_x) = (OBSTACLE_RING_M + half_diag, w - OBSTACLE_RING_M - half_diag);
        let (lo_y, hi_y) = (OBSTACLE_RING_M + half_diag, h - OBSTACLE_RING_M - half_diag);
        // Too small a room for this box: the room stays empty.
        if lo_x <= hi_x && lo_y <= hi_y {
            obstacles.push(ObstacleSpec {
                id: "box".into(),
                shape: ShapeSpec::Box {
                    center: [rng.random_range(lo_x..=hi_x), rng.random_range(lo_y..=hi_y)],
                    size,
                    yaw_rad: rng.random_range(0.0..std::f64::consts::PI),
                },
            });
        }
    }
    let kind = if obstacles.is_empty() {
        RoomKind::Empty
    } else {
        RoomKind::OneObstacle
    };
    let spec = MapSpec::single_room(
        format!("dart-{w}x{h}"),
        [w, h],
        kind,
        obstacles,
        [0.75, 0.75],
    );
    Map::from_spec(spec, "generated room").ok()
}

/// A start pose uniform over room 0 of `map`, at least [`START_CLEARANCE_M`] from every hazard,
/// heading uniform; `None` when 10 000 draws find no such point.
pub fn random_start(rng: &mut ChaCha8Rng, map: &Map) -> Option<Pose2> {
    let r = map.rooms.first()?;
    let world = World::new(map.clone(), WorldConfig::default());
    let c = START_CLEARANCE_M;
    if r.max[0] - r.min[0] <= 2.0 * c || r.max[1] - r.min[1] <= 2.0 * c {
        return None;
    }
    for _ in 0..10_000 {
        let p = [
            rng.random_range(r.min[0] + c..r.max[0] - c),
            rng.random_range(r.min[1] + c..r.max[1] - c),
        ];
        if world.clearance_m(p) >= c {
            let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            return Some(Pose2::new(p[0], p[1], yaw));
        }
    }
    None
}

/// One episode to collect.
#[derive(Debug, Clone)]
pub struct Episode {
    /// The room (a one-room map).
    pub map: Map,
    /// Start pose.
    pub start: Pose2,
    /// Whether the pose estimates are noisy ([`PoseNoise::default`]).
    pub noisy_pose: bool,
    /// Seed of the mission and of the action noise.
    pub seed: u64,
}

/// Draws `count` episodes from `seed`: every `shipped_every`-th one (0: never) in one of the
/// `shipped` rooms in turn, the others in [`random_room`]s; pose noise on every second one.
pub fn draw_episodes(
    seed: u64,
    count: usize,
    shipped: &[Map],
    shipped_every: usize,
) -> Vec<Episode> {
    draw_episodes_with(seed, count, shipped, shipped_every, 0.5)
}

/// [`draw_episodes`] whose random rooms hold the box obstacle with probability `p_obstacle`
/// ([`random_room_with`]); 0.5 gives exactly [`draw_episodes`]'s episodes.
pub fn draw_episodes_with(
    seed: u64,
    count: usize,
    shipped: &[Map],
    shipped_every: usize,
    p_obstacle: f64,
) -> Vec<Episode> {
    draw_episodes_in(
        seed,
        count,
        shipped,
        shipped_every,
        p_obstacle,
        RoomSet::Boxes,
    )
}

/// Where the random rooms of a collection come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RoomSet {
    /// [`random_room_with`]: a rectangle of 4 to 10 m, a box in it with the collection's
    /// obstacle probability (the rooms of every policy trained before issue 20).
    #[default]
    Boxes,
    /// [`generated_room`]: `scoutflow_mapgen`'s single rooms from its training block (3 to 10 m,
    /// 0 to 4 obstacles of five shapes: boxes, rotated boxes, convex polygons, clusters,
    /// furniture along walls); the obstacle probability plays no part.
    Generated,
}

impl RoomSet {
    /// The name on the command line (`--rooms`) and in data set headers.
    pub fn as_str(self) -> &'static str {
        match self {
            RoomSet::Boxes => "boxes",
            RoomSet::Generated => "generated",
        }
    }
}

/// A single room of `scoutflow_mapgen` whose map seed is drawn from its training block
/// ([`scoutflow_mapgen::TRAINING_SEEDS`]; never a held-out room). `None` when the generator
/// refuses the seed.
pub fn generated_room(rng: &mut ChaCha8Rng) -> Option<Map> {
    let seed = rng.random_range(scoutflow_mapgen::TRAINING_SEEDS);
    let cfg = scoutflow_mapgen::GenConfig::new(seed, scoutflow_mapgen::Kind::Room).with_starts(1);
    scoutflow_mapgen::generate_map(&cfg).ok()
}

/// [`draw_episodes_with`] whose random rooms come from `rooms`; [`RoomSet::Boxes`] gives exactly
/// [`draw_episodes_with`]'s episodes.
pub fn draw_episodes_in(
    seed: u64,
    count: usize,
    shipped: &[Map],
    shipped_every: usize,
    p_obstacle: f64,
    rooms: RoomSet,
) -> Vec<Episode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    let mut tries = 0usize;
    while out.len() < count && tries < 100 * count.max(1) {
        tries += 1;
        let i = out.len();
        let use_shipped = !shipped.is_empty() && shipped_every > 0 && i % shipped_every == 0;
        let map = if use_shipped {
            Some(shipped[(i / shipped_every) % shipped.len()].clone())
        } else {
            match rooms {
                RoomSet::Boxes => random_room_with(&mut rng, p_obstacle),
                RoomSet::Generated => generated_room(&mut rng),
            }
        };
        let Some(map) = map else { continue };
        let Some(start) = random_start(&mut rng, &map) else {
            continue;
        };
        out.push(Episode {
            map,
            start,
            noisy_pose: i % 2 == 1,
            seed: tuning_episode_seed(rng.random_range(0..u64::MAX)),
        });
    }
    out
}

/// The mission a data set episode flies: `map` on the iris model from `start` toward `goal`,
/// pose noise on or off, seeded, `time_limit_s` long; a search runs until every cell is seen
/// (threshold 1.0), a transit keeps the default threshold.
pub fn episode_config(
    map: &Map,
    start: Pose2,
    goal: Goal,
    noisy_pose: bool,
    seed: u64,
    time_limit_s: f64,
) -> MissionConfig {
    let mut cfg = MissionConfig::new(map.clone());
    cfg.model = ModelKind::Iris;
    cfg.noise = PoseNoise::when(noisy_pose);
    cfg.seed = seed;
    cfg.time_limit_s = time_limit_s;
    if !matches!(goal, Goal::TransitTo(_)) {
        cfg.map_manager.search_threshold = 1.0;
    }
    cfg.goal = goal;
    cfg.start_pose = Some(start);
    cfg
}

/// Flies one episode with the scripted search expert wrapped in a [`Recorder`]; returns the
/// mission summary and the recorded pairs.
pub fn collect_episode(
    ep: &Episode,
    sigma: [f32; 3],
    time_limit_s: f64,
) -> Result<(MissionSummary, RecordBuffer), RunnerError> {
    let cfg = episode_config(
        &ep.map,
        ep.start,
        Goal::SearchAll,
        ep.noisy_pose,
        ep.seed,
        time_limit_s,
    );
    let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
    let noise = ActionNoise {
        sigma,
        seed: ep.seed ^ 0xDA27_0000_0000_0001,
    };
    let expert = Recorder::new(ScriptedSearch::new(cfg.limits), buffer.clone(), noise);
    let lp = LocalPlanner::new(
        cfg.limits,
        Box::new(expert),
        Box::new(ScriptedTransit::new(cfg.limits)),
    );
    let summary = run_mission_with(&cfg, lp, "dart-scripted-search", None)?;
    let mut guard = match buffer.lock() {
        Ok(b) => b,
        Err(poisoned) => poisoned.into_inner(),
    };
    Ok((summary, std::mem::take(&mut *guard)))
}

/// One transit episode to collect: fly from `start` to room `to` of `map`.
#[derive(Debug, Clone)]
pub struct TransitEpisode {
    /// The map (several rooms joined by doors).
    pub map: Map,
    /// Start pose.
    pub start: Pose2,
    /// Target room index.
    pub to: usize,
    /// Whether the pose estimates are noisy ([`PoseNoise::default`]).
    pub noisy_pose: bool,
    /// Seed of the mission and of the action noise.
    pub seed: u64,
}

/// Kinds of the generated buildings that [`draw_generated_transit_episodes`] draws from.
pub const TRANSIT_BUILDING_KINDS: [scoutflow_mapgen::Kind; 4] = [
    scoutflow_mapgen::Kind::House,
    scoutflow_mapgen::Kind::Office,
    scoutflow_mapgen::Kind::Hall,
    scoutflow_mapgen::Kind::Warehouse,
];

/// Draws `count` transit episodes, each in a building of its own from the map generator's
/// training block (a kind of [`TRANSIT_BUILDING_KINDS`], 3 to 6 rooms, doors of 1.0 to 2.0 m):
/// one episode of [`draw_transit_episodes`] in it; pose noise on every second episode.
pub fn draw_generated_transit_episodes(
    seed: u64,
    count: usize,
    clearance_m: f64,
) -> Vec<TransitEpisode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    let mut tries = 0usize;
    while out.len() < count && tries < 100 * count.max(1) {
        tries += 1;
        let map_seed = rng.random_range(scoutflow_mapgen::TRAINING_SEEDS);
        let kind = TRANSIT_BUILDING_KINDS[rng.random_range(0..TRANSIT_BUILDING_KINDS.len())];
        let rooms = rng.random_range(3..=6usize);
        let draw = rng.random_range(0..u64::MAX);
        let cfg = scoutflow_mapgen::GenConfig::new(map_seed, kind)
            .with_rooms(rooms)
            .with_starts(1);
        let Ok(map) = scoutflow_mapgen::generate_map(&cfg) else {
            continue;
        };
        let Some(mut ep) = draw_transit_episodes(&map, draw, 1, clearance_m).pop() else {
            continue;
        };
        ep.noisy_pose = out.len() % 2 == 1;
        out.push(ep);
    }
    out
}

/// Draws `count` transit episodes in `map` from `seed`: start room and a different target room
/// uniform, start pose uniform in the start room at least `clearance_m` from every hazard,
/// heading uniform; pose noise on every second one. Empty when the map has fewer than two rooms
/// or no start can be found.
pub fn draw_transit_episodes(
    map: &Map,
    seed: u64,
    count: usize,
    clearance_m: f64,
) -> Vec<TransitEpisode> {
    let n_rooms = map.rooms.len();
    if n_rooms < 2 {
        return Vec::new();
    }
    let world = World::new(map.clone(), WorldConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    let mut tries = 0usize;
    while out.len() < count && tries < 10_000 * count.max(1) {
        tries += 1;
        let from = rng.random_range(0..n_rooms);
        let to = (from + rng.random_range(1..n_rooms)) % n_rooms;
        let r = &map.rooms[from];
        let p = [
            rng.random_range(r.min[0]..r.max[0]),
            rng.random_range(r.min[1]..r.max[1]),
        ];
        if world.clearance_m(p) < clearance_m {
            continue;
        }
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let i = out.len();
        out.push(TransitEpisode {
            map: map.clone(),
            start: Pose2::new(p[0], p[1], yaw),
            to,
            noisy_pose: i % 2 == 1,
            seed: tuning_episode_seed(rng.random_range(0..u64::MAX)),
        });
    }
    out
}

/// Flies one transit episode with the scripted transit expert wrapped in a [`Recorder`] (the
/// scripted search expert searches, unrecorded); returns the mission summary and the recorded
/// (48-value transit observation, clean action) pairs.
pub fn collect_transit_episode(
    ep: &TransitEpisode,
    sigma: [f32; 3],
    time_limit_s: f64,
) -> Result<(MissionSummary, RecordBuffer), RunnerError> {
    let cfg = episode_config(
        &ep.map,
        ep.start,
        Goal::TransitTo(ep.to),
        ep.noisy_pose,
        ep.seed,
        time_limit_s,
    );
    let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
    let noise = ActionNoise {
        sigma,
        seed: ep.seed ^ 0xDA27_0000_0000_0002,
    };
    let expert = Recorder::new(
        ScriptedTransit::with_d_safe(cfg.limits, DART_TRANSIT_EXPERT_D_SAFE_M),
        buffer.clone(),
        noise,
    );
    let lp = LocalPlanner::new(
        cfg.limits,
        Box::new(ScriptedSearch::new(cfg.limits)),
        Box::new(expert),
    );
    let summary = run_mission_with(&cfg, lp, "dart-scripted-transit", None)?;
    let mut guard = match buffer.lock() {
        Ok(b) => b,
        Err(poisoned) => poisoned.into_inner(),
    };
    Ok((summary, std::mem::take(&mut *guard)))
}

/// What a recorded row's last 3 values are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Label {
    /// The expert's clean action (dvx, dvy, dyaw), as [`Recorder`] records it.
    #[default]
    Action,
    /// The setpoint the expert's clean action leads to ([`apply_action`] of the setpoint in
    /// force): (vx, vy, yaw rate) it wants next, which, unlike the action, does not depend on
    /// the (unobserved) setpoint when the expert's step is not clipped.
    Target,
    /// The setpoint the expert steered toward before the per-step limit cut its step
    /// (`LocalPolicy::goal`; [`Label::Target`] for an expert without one): a function of what
    /// the expert saw and remembers, never of the setpoint in force. Rows are stored as
    /// target rows (format `scoutflow-dart-target/1`).
    Goal,
}

impl Label {
    /// `action` or `target` (the data set header's `label`).
    pub fn as_str(self) -> &'static str {
        match self {
            Label::Action => "action",
            Label::Target => "target",
            Label::Goal => "goal",
        }
    }

    /// The data set header's `format`: `scoutflow-dart/1` for action labels,
    /// `scoutflow-dart-target/1` for target and goal labels (both setpoints).
    pub fn dataset_format(self) -> &'static str {
        match self {
            Label::Action => "scoutflow-dart/1",
            Label::Target | Label::Goal => "scoutflow-dart-target/1",
        }
    }
}

/// The setpoint an expert's step leads to: its own goal where it has one and `goal` asks for
/// it ([`Label::Goal`]), else `setpoint` moved by its action `action` ([`Label::Target`]).
pub fn expert_next_setpoint(
    expert: &dyn scoutflow_local_planner::LocalPolicy,
    goal: bool,
    limits: &scoutflow_vehicle::Limits,
    setpoint: &scoutflow_msg::BodyVelocity,
    action: &scoutflow_msg::LocalAction,
) -> scoutflow_msg::BodyVelocity {
    expert
        .goal()
        .filter(|_| goal)
        .unwrap_or_else(|| scoutflow_local_planner::apply_action(limits, setpoint, action))
}

/// Like [`Recorder`], but records (observation, [`Label::Target`]): the setpoint that the
/// expert's clean action leads to. Flies the clean action plus N(0, sigma) per component
/// (seeded ChaCha8, Box-Muller), clipped to +-0.25.
pub struct TargetRecorder<P> {
    inner: P,
    /// Record the expert's goal where it has one ([`Label::Goal`]).
    goal: bool,
    limits: scoutflow_vehicle::Limits,
    buffer: Arc<Mutex<RecordBuffer>>,
    sigma: [f32; 3],
    rng: ChaCha8Rng,
}

impl<P: scoutflow_local_planner::LocalPolicy> TargetRecorder<P> {
    /// Wraps `inner` (the expert).
    pub fn new(
        inner: P,
        limits: scoutflow_vehicle::Limits,
        buffer: Arc<Mutex<RecordBuffer>>,
        noise: ActionNoise,
    ) -> Self {
        Self {
            inner,
            goal: false,
            limits,
            buffer,
            sigma: noise.sigma,
            rng: ChaCha8Rng::seed_from_u64(noise.seed),
        }
    }

    /// Records the expert's goal ([`Label::Goal`]) instead of the setpoint its step leads to.
    pub fn with_goal(mut self) -> Self {
        self.goal = true;
        self
    }

    fn gauss(&mut self) -> f32 {
        let u1: f64 = self.rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = self.rng.random_range(0.0..1.0);
        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
    }
}

impl<P: scoutflow_local_planner::LocalPolicy> scoutflow_local_planner::LocalPolicy
    for TargetRecorder<P>
{
    fn name(&self) -> String {
        format!("target-recorder({})", self.inner.name())
    }

    fn act(
        &mut self,
        obs: &[f32],
        setpoint: &scoutflow_msg::BodyVelocity,
    ) -> scoutflow_msg::LocalAction {
        let clean = self.inner.act(obs, setpoint);
        let next = expert_next_setpoint(&self.inner, self.goal, &self.limits, setpoint, &clean);
        let label = scoutflow_msg::LocalAction {
            dvx_mps: next.vx_mps as f32,
            dvy_mps: next.vy_mps as f32,
            dyaw_rate_radps: next.yaw_rate_radps as f32,
        };
        match self.buffer.lock() {
            Ok(mut b) => {
                b.push(obs, &label);
            }
            Err(poisoned) => {
                poisoned.into_inner().push(obs, &label);
            }
        }
        let m = scoutflow_local_planner::MAX_ACTION;
        let noisy = |a: f32, n: f32| (a + n).clamp(-m, m);
        let n = [
            self.gauss() * self.sigma[0],
            self.gauss() * self.sigma[1],
            self.gauss() * self.sigma[2],
        ];
        scoutflow_msg::LocalAction {
            dvx_mps: noisy(clean.dvx_mps, n[0]),
            dvy_mps: noisy(clean.dvy_mps, n[1]),
            dyaw_rate_radps: noisy(clean.dyaw_rate_radps, n[2]),
        }
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// A DAgger round's local policy (Ross et al. 2011): the *learner* flies; the *expert* sees
/// every observation and its label is recorded ([`Label::Target`], or with
/// [`DaggerRecorder::with_goal`] the expert's goal where it has one, [`Label::Goal`]); with
/// probability `beta` per step (seeded ChaCha8) the expert's clean action flies instead. The
/// learner acts on every step, so that a learner with memory keeps its state; its action is
/// clipped to +-0.25.
pub struct DaggerRecorder {
    learner: Box<dyn scoutflow_local_planner::LocalPolicy>,
    expert: Box<dyn scoutflow_local_planner::LocalPolicy>,
    goal: bool,
    limits: scoutflow_vehicle::Limits,
    buffer: Arc<Mutex<RecordBuffer>>,
    beta: f64,
    rng: ChaCha8Rng,
}

impl DaggerRecorder {
    /// The learner flies, the expert labels; `seed` drives the beta draws.
    pub fn new(
        learner: Box<dyn scoutflow_local_planner::LocalPolicy>,
        expert: Box<dyn scoutflow_local_planner::LocalPolicy>,
        limits: scoutflow_vehicle::Limits,
        buffer: Arc<Mutex<RecordBuffer>>,
        beta: f64,
        seed: u64,
    ) -> Self {
        Self {
            learner,
            expert,
            goal: false,
            limits,
            buffer,
            beta,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Records the expert's goal where it has one ([`Label::Goal`]).
    pub fn with_goal(mut self) -> Self {
        self.goal = true;
        self
    }
}

impl scoutflow_local_planner::LocalPolicy for DaggerRecorder {
    fn name(&self) -> String {
        "dagger".into()
    }

    fn act(
        &mut self,
        obs: &[f32],
        setpoint: &scoutflow_msg::BodyVelocity,
    ) -> scoutflow_msg::LocalAction {
        let clean = self.expert.act(obs, setpoint);
        let next = expert_next_setpoint(&*self.expert, self.goal, &self.limits, setpoint, &clean);
        let label = scoutflow_msg::LocalAction {
            dvx_mps: next.vx_mps as f32,
            dvy_mps: next.vy_mps as f32,
            dyaw_rate_radps: next.yaw_rate_radps as f32,
        };
        match self.buffer.lock() {
            Ok(mut b) => b.push(obs, &label),
            Err(poisoned) => poisoned.into_inner().push(obs, &label),
        };
        let a = self.learner.act(obs, setpoint);
        if self.beta > 0.0 && self.rng.random_bool(self.beta.min(1.0)) {
            return clean;
        }
        let m = scoutflow_local_planner::MAX_ACTION;
        scoutflow_msg::LocalAction {
            dvx_mps: a.dvx_mps.clamp(-m, m),
            dvy_mps: a.dvy_mps.clamp(-m, m),
            dyaw_rate_radps: a.dyaw_rate_radps.clamp(-m, m),
        }
    }

    fn reset(&mut self) {
        self.expert.reset();
        self.learner.reset();
    }
}

/// Which planner flies and labels a search data set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SearchExpert {
    /// The nearest-sector search (`scoutflow_local_planner::scripted::ScriptedSearch`) at the
    /// default view radius.
    Scripted,
    /// The lane search (`scoutflow_local_planner::lanes::LaneSearch`), its lanes and the
    /// camera both at this view radius, metres.
    Lanes {
        /// View radius, metres.
        view_radius_m: f64,
        /// [`LaneParams::fixed_axis`](scoutflow_local_planner::lanes::LaneParams): lanes
        /// along the body's 135 / 315 degree diagonal.
        fixed_axis: bool,
    },
}

impl SearchExpert {
    /// The name a data set header gives the expert.
    pub fn name(&self) -> String {
        match self {
            SearchExpert::Scripted => "scripted-search".to_string(),
            SearchExpert::Lanes {
                view_radius_m,
                fixed_axis: false,
            } => format!("lane-search(r={view_radius_m})"),
            SearchExpert::Lanes {
                view_radius_m,
                fixed_axis: true,
            } => format!("lane-search(r={view_radius_m}, fixed axis)"),
        }
    }
}

/// [`collect_episode`] (`transit: false`, a [`Episode`]'s fields) or
/// [`collect_transit_episode`] (`transit: true`) with the rows' label chosen.
#[allow(clippy::too_many_arguments)]
pub fn collect_labelled(
    map: &Map,
    start: Pose2,
    goal: Goal,
    noisy_pose: bool,
    seed: u64,
    sigma: [f32; 3],
    time_limit_s: f64,
    label: Label,
) -> Result<(MissionSummary, RecordBuffer), RunnerError> {
    collect_labelled_with(
        map,
        start,
        goal,
        noisy_pose,
        seed,
        sigma,
        time_limit_s,
        label,
        SearchExpert::Scripted,
    )
}

/// [`collect_labelled`] with the search expert chosen (its view radius is also the camera's).
#[allow(clippy::too_many_arguments)]
pub fn collect_labelled_with(
    map: &Map,
    start: Pose2,
    goal: Goal,
    noisy_pose: bool,
    seed: u64,
    sigma: [f32; 3],
    time_limit_s: f64,
    label: Label,
    expert: SearchExpert,
) -> Result<(MissionSummary, RecordBuffer), RunnerError> {
    labelled(
        map,
        start,
        goal,
        noisy_pose,
        seed,
        sigma,
        time_limit_s,
        label,
        expert,
        DART_TRANSIT_EXPERT_D_SAFE_M,
    )
}

/// A transit episode of [`collect_labelled`] whose scripted transit expert keeps
/// `d_safe_m` from hazards (the planner's default,
/// [`scoutflow_local_planner::scripted::TRANSIT_D_SAFE_M`], flies the 1 m doors of generated
/// buildings; [`DART_TRANSIT_EXPERT_D_SAFE_M`] is the expert of `policies/transit-dart`).
#[allow(clippy::too_many_arguments)]
pub fn collect_transit_labelled(
    map: &Map,
    start: Pose2,
    to: usize,
    noisy_pose: bool,
    seed: u64,
    sigma: [f32; 3],
    time_limit_s: f64,
    label: Label,
    d_safe_m: f64,
) -> Result<(MissionSummary, RecordBuffer), RunnerError> {
    labelled(
        map,
        start,
        Goal::TransitTo(to),
        noisy_pose,
        seed,
        sigma,
        time_limit_s,
        label,
        SearchExpert::Scripted,
        d_safe_m,
    )
}

#[allow(clippy::too_many_arguments)]
fn labelled(
    map: &Map,
    start: Pose2,
    goal: Goal,
    noisy_pose: bool,
    seed: u64,
    sigma: [f32; 3],
    time_limit_s: f64,
    label: Label,
    expert: SearchExpert,
    transit_d_safe_m: f64,
) -> Result<(MissionSummary, RecordBuffer), RunnerError> {
    let transit = matches!(goal, Goal::TransitTo(_));
    let mut cfg = episode_config(map, start, goal, noisy_pose, seed, time_limit_s);
    if let SearchExpert::Lanes { view_radius_m, .. } = expert {
        cfg.world.view_radius_m = view_radius_m;
    }
    let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
    let noise = ActionNoise {
        sigma,
        seed: seed
            ^ if transit {
                0xDA27_0000_0000_0002
            } else {
                0xDA27_0000_0000_0001
            },
    };
    let limits = cfg.limits;
    fn wrap<P: scoutflow_local_planner::LocalPolicy + 'static>(
        p: P,
        label: Label,
        limits: scoutflow_vehicle::Limits,
        buffer: &Arc<Mutex<RecordBuffer>>,
        noise: ActionNoise,
    ) -> Box<dyn scoutflow_local_planner::LocalPolicy> {
        match label {
            Label::Action => Box::new(Recorder::new(p, buffer.clone(), noise)),
            Label::Target => Box::new(TargetRecorder::new(p, limits, buffer.clone(), noise)),
            Label::Goal => {
                Box::new(TargetRecorder::new(p, limits, buffer.clone(), noise).with_goal())
            }
        }
    }
    let lp = if transit {
        LocalPlanner::new(
            limits,
            Box::new(ScriptedSearch::new(limits)),
            wrap(
                ScriptedTransit::with_d_safe(limits, transit_d_safe_m),
                label,
                limits,
                &buffer,
                noise,
            ),
        )
    } else {
        let search = match expert {
            SearchExpert::Scripted => {
                wrap(ScriptedSearch::new(limits), label, limits, &buffer, noise)
            }
            SearchExpert::Lanes {
                view_radius_m,
                fixed_axis,
            } => wrap(
                LaneSearch::with_params(
                    limits,
                    LaneParams {
                        fixed_axis,
                        ..LaneParams::for_view_radius(view_radius_m)
                    },
                ),
                label,
                limits,
                &buffer,
                noise,
            ),
        };
        LocalPlanner::new(limits, search, Box::new(ScriptedTransit::new(limits)))
    };
    let summary = run_mission_with(&cfg, lp, "dart-scripted", None)?;
    let mut guard = match buffer.lock() {
        Ok(b) => b,
        Err(poisoned) => poisoned.into_inner(),
    };
    Ok((summary, std::mem::take(&mut *guard)))
}

/// One flown episode's share of a data set: its figure (true area %, or 100 / 0 for a transit
/// that arrived or not), its collisions and its rows.
pub type EpisodeRows = (f64, u32, RecordBuffer);

/// What [`collect_parallel`] gathered.
#[derive(Debug, Default)]
pub struct Collected {
    /// Every episode's rows, in episode order.
    pub rows: RecordBuffer,
    /// Sum of the episodes' figures (divide by the count for the mean).
    pub figure_sum: f64,
    /// Collisions over all episodes.
    pub collisions: u32,
    /// Wall time of the whole collection, seconds.
    pub wall_time_s: f64,
    /// Rows of each episode, in episode order (they sum to the rows' length): where one
    /// episode ends and the next begins, for learners with memory.
    pub episode_rows: Vec<usize>,
    /// Each episode's figure (true area, or 100 for a transit that arrived), in episode order.
    pub episode_figures: Vec<f64>,
    /// Each episode's collisions, in episode order.
    pub episode_collisions: Vec<u32>,
}

impl Collected {
    /// The header of the data set these rows make: `format` (see [`Label::dataset_format`]),
    /// the episode draw's `seed`, the action noise, the expert's name and the command that
    /// made it; counts, figures, timing and episode boundaries come from the collection
    /// (`mean_area_pct` is the mean of the episodes' figures).
    pub fn header(
        &self,
        format: &str,
        seed: u64,
        sigma: [f32; 3],
        expert: String,
        command: String,
    ) -> DatasetHeader {
        let episodes = self.episode_rows.len();
        DatasetHeader {
            format: format.to_string(),
            rows: self.rows.len(),
            obs_len: self.rows.obs_len,
            action_len: 3,
            dtype: "<f4".into(),
            episodes,
            seed,
            sigma,
            expert,
            vehicle_model: "iris".into(),
            mean_area_pct: self.figure_sum / episodes.max(1) as f64,
            collisions: self.collisions,
            wall_time_s: self.wall_time_s,
            command,
            episode_rows: self.episode_rows.clone(),
            episode_figures: self
                .episode_figures
                .iter()
                .map(|f| (f * 100.0).round() / 100.0)
                .collect(),
            episode_collisions: self.episode_collisions.clone(),
        }
    }
}

/// Seconds between two progress lines of [`collect_parallel`] (the last one is always printed).
const PROGRESS_EVERY_S: f64 = 2.0;

/// `m:ss` (or `h:mm:ss`) of `s` seconds.
pub fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

/// The progress line: episodes done of `count`, elapsed, and the time left at the rate so far.
pub fn progress_line(done: usize, count: usize, elapsed_s: f64) -> String {
    let eta = if done == 0 {
        "?".to_string()
    } else {
        clock(elapsed_s * (count - done.min(count)) as f64 / done as f64)
    };
    format!(
        "collect: {done}/{count} episodes, elapsed {}, eta {eta}",
        clock(elapsed_s)
    )
}

/// Prints [`progress_line`] to stderr: on a terminal over the last one, else as a new line.
fn print_progress(done: usize, count: usize, elapsed_s: f64) {
    use std::io::IsTerminal;
    let line = progress_line(done, count, elapsed_s);
    if std::io::stderr().is_terminal() {
        let end = if done == count { "\n" } else { "" };
        eprint!("\r{line}\x1b[K{end}");
    } else {
        eprintln!("{line}");
    }
}

/// Flies episodes `0..count` on `threads` worker threads (`fly(i)` flies episode `i`) and
/// joins their rows in episode order, so one seed gives one file whatever the thread count.
/// With `progress`, prints [`progress_line`] to stderr every 2 s and at the end.
/// `scoutflow collect` ([`crate::collect`]) runs every kind through it.
pub fn collect_parallel<F>(
    count: usize,
    threads: usize,
    progress: bool,
    fly: F,
) -> Result<Collected, String>
where
    F: Fn(usize) -> Result<EpisodeRows, String> + Sync,
{
    let t0 = std::time::Instant::now();
    let last_line = Mutex::new(t0);
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<EpisodeRows>>> = Mutex::new(vec![None; count]);
    let work = || -> Result<(), String> {
        loop {
            let i = {
                let mut n = next.lock().map_err(|e| e.to_string())?;
                *n += 1;
                *n - 1
            };
            if i >= count {
                return Ok(());
            }
            let episode = fly(i)?;
            let mut res = results.lock().map_err(|e| e.to_string())?;
            res[i] = Some(episode);
            let done = res.iter().filter(|r| r.is_some()).count();
            if progress {
                let mut last = last_line.lock().map_err(|e| e.to_string())?;
                if done == count || last.elapsed().as_secs_f64() >= PROGRESS_EVERY_S {
                    *last = std::time::Instant::now();
                    print_progress(done, count, t0.elapsed().as_secs_f64());
                }
            }
        }
    };
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads.max(1)).map(|_| s.spawn(work)).collect();
        handles
            .into_iter()
            .try_for_each(|h| h.join().map_err(|_| "a worker panicked".to_string())?)
    })?;
    let mut out = Collected::default();
    for (figure, collisions, mut rows) in results
        .into_inner()
        .map_err(|e| e.to_string())?
        .into_iter()
        .flatten()
    {
        out.figure_sum += figure;
        out.collisions += collisions;
        out.episode_figures.push(figure);
        out.episode_collisions.push(collisions);
        out.episode_rows.push(rows.len());
        out.rows.append(&mut rows);
    }
    out.wall_time_s = t0.elapsed().as_secs_f64();
    Ok(out)
}

/// The JSON header written beside a data set.
#[derive(Debug, Clone, Serialize)]
pub struct DatasetHeader {
    /// `scoutflow-dart/1`.
    pub format: String,
    /// Rows (observation, action pairs).
    pub rows: usize,
    /// Observation values per row.
    pub obs_len: usize,
    /// Action values per row (3).
    pub action_len: usize,
    /// Byte order and type of the values.
    pub dtype: String,
    /// Episodes flown.
    pub episodes: usize,
    /// Seed of the episode draw.
    pub seed: u64,
    /// Action noise sigma per component.
    pub sigma: [f32; 3],
    /// The expert that labelled the rows.
    pub expert: String,
    /// Vehicle model.
    pub vehicle_model: String,
    /// Mean true area of the noisy-action episodes, percent.
    pub mean_area_pct: f64,
    /// Episodes that ended in a collision.
    pub collisions: u32,
    /// Wall time of the collection, seconds.
    pub wall_time_s: f64,
    /// The command that made it.
    pub command: String,
    /// Rows of each episode, in order (empty where not recorded): a learner with memory
    /// needs to know where each episode starts.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub episode_rows: Vec<usize>,
    /// Each episode's figure, rounded to 0.01 (true area in percent; a transit: 100 if it
    /// arrived, else 0): which episodes the expert did badly, for a look at them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub episode_figures: Vec<f64>,
    /// Each episode's collisions.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub episode_collisions: Vec<u32>,
}

/// Writes a collector's data set ([`write_dataset`]) and reports it on stderr: rows, episodes,
/// the episodes' mean `figure` ("mean area", "reached"), collisions and wall time.
pub fn write_and_report(
    prefix: &Path,
    collected: &Collected,
    header: &DatasetHeader,
    figure: &str,
) -> Result<(), String> {
    write_dataset(prefix, &collected.rows, header).map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {} rows from {} episodes ({:.1} % {figure}, {} collisions) in {:.1} s",
        header.rows, header.episodes, header.mean_area_pct, header.collisions, header.wall_time_s
    );
    Ok(())
}

/// `PREFIX.EXT`: the prefix with `.EXT` appended (a dot in the prefix's name, as in
/// `runs/noise-0.06`, stays; `Path::with_extension` would cut it).
pub fn prefixed(prefix: &Path, ext: &str) -> std::path::PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    s.into()
}

/// Writes `buf` to `PREFIX.bin` and `header` to `PREFIX.json`.
pub fn write_dataset(
    prefix: &Path,
    buf: &RecordBuffer,
    header: &DatasetHeader,
) -> std::io::Result<()> {
    let bin = prefixed(prefix, "bin");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&bin)?);
    for (obs, act) in buf
        .obs
        .chunks_exact(buf.obs_len.max(1))
        .zip(buf.actions.chunks_exact(3))
    {
        for v in obs.iter().chain(act) {
            w.write_all(&v.to_le_bytes())?;
        }
    }
    w.flush()?;
    let json = serde_json::to_string_pretty(header).map_err(std::io::Error::other)?;
    std::fs::write(prefixed(prefix, "json"), json + "\n")
}

/// An episode seed drawn at random, kept out of the evaluation block (SPEC.md "Seeds and
/// held-out sets"): a draw that lands in it (about one in 2^44) is moved out by its top bit,
/// so data sets drawn before the blocks existed come out the same.
fn tuning_episode_seed(drawn: u64) -> u64 {
    if scoutflow_runner::seeds::is_evaluation_seed(drawn) {
        drawn ^ (1 << 63)
    } else {
        drawn
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dot_in_the_prefix_stays() {
        let p = std::path::Path::new("runs/noise-0.06");
        assert_eq!(
            prefixed(p, "bin"),
            std::path::Path::new("runs/noise-0.06.bin")
        );
        assert_eq!(
            prefixed(p, "json"),
            std::path::Path::new("runs/noise-0.06.json")
        );
    }

    #[test]
    fn progress_line_gives_done_elapsed_and_time_left() {
        assert_eq!(
            progress_line(100, 400, 30.0),
            "collect: 100/400 episodes, elapsed 0:30, eta 1:30"
        );
        assert_eq!(
            progress_line(0, 400, 0.2),
            "collect: 0/400 episodes, elapsed 0:00, eta ?"
        );
        assert_eq!(
            progress_line(1, 2, 3700.0),
            "collect: 1/2 episodes, elapsed 1:01:40, eta 1:01:40"
        );
    }

    #[test]
    fn rooms_and_starts_are_valid_and_deterministic() {
        let a = draw_episodes(5, 12, &[], 0);
        let b = draw_episodes(5, 12, &[], 0);
        assert_eq!(a.len(), 12);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.seed, y.seed);
            assert_eq!(x.start, y.start);
            let r = &x.map.rooms[0];
            let (w, h) = (r.max[0] - r.min[0], r.max[1] - r.min[1]);
            assert!((4.0..=10.0).contains(&w) && (4.0..=10.0).contains(&h));
            assert_eq!((w * 2.0).fract(), 0.0);
        }
        assert!(a.iter().any(|e| e.map.obstacles.is_empty()));
        assert!(a.iter().any(|e| !e.map.obstacles.is_empty()));
        assert_eq!(a.iter().filter(|e| e.noisy_pose).count(), 6);
    }

    #[test]
    fn obstacle_weight_changes_the_mix_and_half_is_the_default() {
        let a = draw_episodes(5, 12, &[], 0);
        let b = draw_episodes_with(5, 12, &[], 0, 0.5);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((x.seed, x.start), (y.seed, y.start));
        }
        let all = draw_episodes_with(7, 40, &[], 0, 1.0);
        let none = draw_episodes_with(7, 40, &[], 0, 0.0);
        assert!(none.iter().all(|e| e.map.obstacles.is_empty()));
        // Small rooms cannot hold every box (the room stays empty), so about half hold one at
        // p = 1; still clearly more than at p = 0.5.
        let count = |eps: &[Episode]| eps.iter().filter(|e| !e.map.obstacles.is_empty()).count();
        let half = draw_episodes_with(7, 40, &[], 0, 0.5);
        assert!(
            count(&all) > count(&half),
            "{} vs {}",
            count(&all),
            count(&half)
        );
        assert!(count(&half) > 0);
    }

    #[test]
    fn target_labels_are_setpoints_within_the_limits() {
        let eps = draw_episodes(1, 1, &[], 0);
        let ep = &eps[0];
        let (summary, buf) = collect_labelled(
            &ep.map,
            ep.start,
            Goal::SearchAll,
            ep.noisy_pose,
            ep.seed,
            [0.05; 3],
            5.0,
            Label::Target,
        )
        .unwrap();
        assert_eq!(summary.collisions, 0);
        assert!((49..=50).contains(&buf.len()), "{}", buf.len());
        let limits = scoutflow_vehicle::Limits::default();
        for t in buf.actions.chunks_exact(3) {
            assert!(
                f64::from(t[0].abs()) <= limits.max_vel_xy_mps + 1e-6,
                "{t:?}"
            );
            assert!(
                f64::from(t[1].abs()) <= limits.max_vel_xy_mps + 1e-6,
                "{t:?}"
            );
        }
        // The expert moves: some targets are far from zero, unlike steps near hover.
        assert!(buf.actions.iter().any(|v| v.abs() > 0.3));
    }

    #[test]
    fn parallel_collection_keeps_episode_order_whatever_the_threads() {
        let fly = |i: usize| -> Result<EpisodeRows, String> {
            let mut rows = RecordBuffer::default();
            let action = scoutflow_msg::LocalAction {
                dvx_mps: i as f32,
                dvy_mps: 0.0,
                dyaw_rate_radps: 0.0,
            };
            rows.push(&[i as f32; 2], &action);
            Ok((i as f64, (i % 2) as u32, rows))
        };
        let one = collect_parallel(7, 1, false, fly).unwrap();
        let three = collect_parallel(7, 3, false, fly).unwrap();
        assert_eq!(one.rows, three.rows);
        let expected: Vec<f32> = (0..7).flat_map(|i| [i as f32; 2]).collect();
        assert_eq!(three.rows.obs, expected);
        assert_eq!(three.episode_rows, vec![1; 7]);
        assert_eq!(one.episode_rows, three.episode_rows);
        assert_eq!((three.figure_sum, three.collisions), (21.0, 3));
        let failing = collect_parallel(3, 2, false, |i| {
            if i == 1 {
                Err("boom".to_string())
            } else {
                fly(i)
            }
        });
        assert_eq!(failing.unwrap_err(), "boom");
    }

    #[test]
    fn goal_labels_are_the_experts_goal_not_where_its_clipped_step_leads() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps");
        let map = scoutflow_map::load_map(&root.join("case1-empty.yaml")).unwrap();
        let start = Pose2::new(3.0, 4.0, 2.0);
        let expert = SearchExpert::Lanes {
            view_radius_m: 0.5,
            fixed_axis: false,
        };
        let run = |label| {
            collect_labelled_with(
                &map,
                start,
                Goal::SearchAll,
                false,
                7,
                [0.05; 3],
                20.0,
                label,
                expert,
            )
            .unwrap()
            .1
        };
        let (goal, target) = (run(Label::Goal), run(Label::Target));
        // The labels do not change the flight: the same observations, row for row.
        assert_eq!(goal.obs, target.obs);
        assert!((199..=200).contains(&goal.len()), "{}", goal.len());
        let limits = scoutflow_vehicle::Limits::default();
        for g in goal.actions.chunks_exact(3) {
            assert!(
                f64::from(g[0].abs()) <= limits.max_vel_xy_mps + 1e-6,
                "{g:?}"
            );
            assert!(
                f64::from(g[2].abs()) <= limits.max_yaw_rate_radps + 1e-6,
                "{g:?}"
            );
        }
        // Where the expert turns round (lane ends, the first turn of the body) its goal lies
        // beyond the 0.25 step the target label is cut to.
        let far = goal
            .actions
            .iter()
            .zip(&target.actions)
            .filter(|(g, t)| (*g - *t).abs() > 0.2)
            .count();
        assert!(far > 0, "no row where the goal outran the step");
        let same = goal
            .actions
            .iter()
            .zip(&target.actions)
            .filter(|(g, t)| (*g - *t).abs() < 1e-6)
            .count();
        assert!(
            same > goal.actions.len() / 2,
            "{same} of {}",
            goal.actions.len()
        );
    }

    #[test]
    fn transit_episodes_go_to_another_room_and_record_transit_rows() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps");
        let map = scoutflow_map::load_map(&root.join("case2-transit.yaml")).unwrap();
        let eps = draw_transit_episodes(&map, 3, 6, START_CLEARANCE_M);
        assert_eq!(eps.len(), 6);
        let world = World::new(map.clone(), WorldConfig::default());
        for e in &eps {
            assert!(e.to < map.rooms.len());
            assert_ne!(map.room_at([e.start.x_m, e.start.y_m]), Some(e.to));
            assert!(world.clearance_m([e.start.x_m, e.start.y_m]) >= START_CLEARANCE_M);
        }
        let (_, buf) = collect_transit_episode(&eps[0], [0.05; 3], 3.0).unwrap();
        assert_eq!(buf.obs_len, scoutflow_msg::TRANSIT_OBS_LEN);
        assert!(!buf.is_empty());
        assert!(
            draw_transit_episodes(
                &Map::from_spec(
                    MapSpec::single_room(
                        "one".into(),
                        [5.0, 5.0],
                        RoomKind::Empty,
                        Vec::new(),
                        [1.0, 1.0]
                    ),
                    "t"
                )
                .unwrap(),
                3,
                2,
                0.6
            )
            .is_empty()
        );
    }

    #[test]
    fn a_short_episode_records_one_row_per_planner_step() {
        let eps = draw_episodes(1, 1, &[], 0);
        let (summary, buf) = collect_episode(&eps[0], [0.05; 3], 5.0).unwrap();
        assert_eq!(buf.obs_len, scoutflow_msg::SEARCH_OBS_LEN);
        // 5 s at 10 Hz: 50 planner steps (one fewer if the mission ends on the last tick).
        assert!((49..=50).contains(&buf.len()), "{}", buf.len());
        assert_eq!(summary.collisions, 0);
        let dir = std::env::temp_dir().join(format!("sf-dart-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let header = DatasetHeader {
            format: "scoutflow-dart/1".into(),
            rows: buf.len(),
            obs_len: buf.obs_len,
            action_len: 3,
            dtype: "<f4".into(),
            episodes: 1,
            seed: 1,
            sigma: [0.05; 3],
            expert: "scripted-search".into(),
            vehicle_model: "iris".into(),
            mean_area_pct: 0.0,
            collisions: 0,
            wall_time_s: 0.0,
            command: "test".into(),
            episode_rows: vec![buf.len()],
            episode_figures: vec![0.0],
            episode_collisions: vec![0],
        };
        write_dataset(&dir.join("d"), &buf, &header).unwrap();
        let bytes = std::fs::read(dir.join("d.bin")).unwrap();
        assert_eq!(bytes.len(), buf.len() * 50 * 4);
        let first = f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
        assert_eq!(first, buf.obs[0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
