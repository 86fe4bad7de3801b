//! What every case shares: contenders, trials, start poses, errors.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::{Map, RoomKind};
use scoutflow_msg::Pose2;
use scoutflow_runner::RunnerError;
use scoutflow_world::{World, WorldConfig};
use serde::Serialize;

/// Makes a fresh local planner for one trial.
pub type PlannerFactory = dyn Fn() -> Result<LocalPlanner, String> + Sync;

/// One planner under evaluation.
pub struct Contender {
    /// Name in the tables (`scripted`, `basic-general`, ...).
    pub name: String,
    /// The room kinds it is evaluated in (case 1): specialised policies only in their own.
    pub room_kinds: Vec<RoomKind>,
    /// Makes its planner.
    pub make: Box<PlannerFactory>,
}

impl Contender {
    /// The same planner with the collision-prevention filter on, named `<name>+guard`
    /// (`scoutflow_local_planner::guard`).
    pub fn guarded(self, cfg: scoutflow_local_planner::guard::GuardConfig) -> Self {
        let make = self.make;
        Self {
            name: format!("{}+guard", self.name),
            room_kinds: self.room_kinds,
            make: Box::new(move || {
                let mut lp = make()?;
                lp.set_guard(Some(cfg));
                Ok(lp)
            }),
        }
    }
}

impl std::fmt::Debug for Contender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Contender")
            .field("name", &self.name)
            .field("room_kinds", &self.room_kinds)
            .finish()
    }
}

/// One trial's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trial {
    /// Contender name.
    pub policy: String,
    /// Environment (room kind or world name).
    pub environment: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// The trial's seed.
    pub seed: u64,
    /// Start pose `[x, y, yaw]`.
    pub start: [f64; 3],
    /// View radius, metres.
    pub view_radius_m: f64,
    /// When the trial ended (goal, collision or limit), simulated seconds.
    pub time_s: f64,
    /// True area searched at the end, percent (case 1).
    pub area_pct: f64,
    /// Whether it collided.
    pub collided: bool,
    /// Whether it reached its goal (all cells in case 1, the target room in case 2).
    pub completed: bool,
    /// When the true area first reached 90 %, seconds (case 1).
    pub time_to_90_s: Option<f64>,
    /// The trial's kinematic lower bound of its goal, seconds (case 1: every cell; case 2:
    /// the target room).
    pub bound_s: f64,
    /// The lower bound of reaching 90 % true area, seconds (case 1).
    pub bound_90_s: Option<f64>,
    /// Whether a policy's inference failed in the trial (it then counts as failed).
    pub failed: bool,
    /// True area over time, `[t_s, pct]`, once a second.
    #[serde(skip)]
    pub timeline: Vec<[f64; 2]>,
    /// True positions, once a tick.
    #[serde(skip)]
    pub path: Vec<[f64; 2]>,
}

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A map the case needs could not be loaded.
    #[error("{0}")]
    Map(#[from] scoutflow_map::MapError),
    /// A contender's planner could not be made.
    #[error("contender {name}: {reason}")]
    Planner {
        /// Contender name.
        name: String,
        /// Why.
        reason: String,
    },
    /// A trial could not run.
    #[error("trial {seed} of {name}: {error}")]
    Trial {
        /// Contender name.
        name: String,
        /// Seed.
        seed: u64,
        /// The runner's error.
        error: RunnerError,
    },
    /// A swarm mission could not run.
    #[error("swarm of {vehicles} in {world} (seed {seed}): {reason}")]
    Swarm {
        /// Map name.
        world: String,
        /// Vehicles.
        vehicles: usize,
        /// Seed.
        seed: u64,
        /// Why.
        reason: String,
    },
    /// The map has no room of the kind the case needs.
    #[error("map {map:?} has no room {room:?}")]
    NoRoom {
        /// Map name.
        map: String,
        /// Room asked for.
        room: String,
    },
    /// No start pose with the clearance could be drawn.
    #[error("no start pose with {clearance_m} m clearance found in room {room:?}")]
    NoStart {
        /// Room id.
        room: String,
        /// Clearance asked, metres.
        clearance_m: f64,
    },
}

/// Draws a start pose for trial `seed` in room `room` of `map`: uniform over the room, at least
/// `clearance_m` from every wall and obstacle, heading uniform in [-pi, pi).
pub fn draw_start(map: &Map, room: usize, seed: u64, clearance_m: f64) -> Result<Pose2, EvalError> {
    let r = map.rooms.get(room).ok_or_else(|| EvalError::NoRoom {
        map: map.name.clone(),
        room: room.to_string(),
    })?;
    let world = World::new(map.clone(), WorldConfig::default());
    // A stream of its own, so start poses do not depend on how the simulator uses its seed.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_57A7_0000_0001);
    for _ in 0..10_000 {
        let x = rng.random_range(r.min[0]..r.max[0]);
        let y = rng.random_range(r.min[1]..r.max[1]);
        if world.clearance_m([x, y]) >= clearance_m {
            let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            return Ok(Pose2::new(x, y, yaw));
        }
    }
    Err(EvalError::NoStart {
        room: r.id.clone(),
        clearance_m,
    })
}

/// `f(0), f(1), ..., f(n - 1)` on up to `threads` worker threads, in index order (the result
/// does not depend on the thread count).
pub(crate) fn par_map<T: Send>(
    n: usize,
    threads: usize,
    f: &(dyn Fn(usize) -> T + Sync),
) -> Vec<T> {
    let threads = threads.clamp(1, 64).min(n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::channel();
        for _ in 0..threads {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= n || tx.send((i, f(i))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (i, v) in rx {
            out[i] = Some(v);
        }
    });
    out.into_iter().flatten().collect()
}

/// Worker threads by default: the machine's cores.
pub(crate) fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Mean of a list (NaN for none).
pub(crate) fn mean(xs: impl IntoIterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in xs {
        s += x;
        n += 1;
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// A number for a markdown table: `-` for NaN or none.
pub(crate) fn fmt_opt(x: Option<f64>, digits: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.digits$}"),
        _ => "-".to_string(),
    }
}
