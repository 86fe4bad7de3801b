//! The transit env: follow the transit sub-map from a random room to a random other room.

use std::sync::Arc;

use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_map::{Map, parse_map};
use scoutflow_map_manager::{Completed, LocalObservation, Task};
use scoutflow_msg::TRANSIT_OBS_LEN;
use scoutflow_world::{TransitCells, World, transit_observation};

use crate::local::{LocalCore, action3};
use crate::{
    CASE2_TRANSIT_YAML, CELL_REWARD, COLLISION_REWARD, Env, EnvError, StepInfo, StepOut,
    TransitConfig, check_len, sample_start,
};

/// Tries to draw a start and target with a transit path before giving up.
const EPISODE_TRIES: usize = 200;

/// The transit env (observation 48, action 3). See the crate docs for rewards and ends.
#[derive(Debug, Clone)]
pub struct TransitEnv {
    cfg: TransitConfig,
    world: Arc<World>,
    rng: ChaCha8Rng,
    core: Option<LocalCore>,
    /// The transit cells as the map manager holds them, consumed the same way, so that the cells
    /// consumed on the tick of arrival are counted too.
    mirror: Option<TransitCells>,
    path_len: usize,
    start_room: usize,
    target_room: usize,
    obs: Vec<f32>,
    steps: u32,
    done: bool,
}

impl TransitEnv {
    /// A transit env on the configured map (at least two rooms).
    pub fn new(cfg: TransitConfig) -> Result<Self, EnvError> {
        cfg.local.validate()?;
        let map = match &cfg.map_path {
            Some(p) => scoutflow_map::load_map(p).map_err(|e| EnvError::Map(e.to_string()))?,
            None => parse_map(CASE2_TRANSIT_YAML, "maps/case2-transit.yaml")
                .map_err(|e| EnvError::Map(e.to_string()))?,
        };
        Self::with_map(map, cfg)
    }

    /// A transit env on `map` (`cfg.map_path` is ignored).
    pub fn with_map(map: Map, cfg: TransitConfig) -> Result<Self, EnvError> {
        cfg.local.validate()?;
        if map.rooms.len() < 2 {
            return Err(EnvError::Map(format!(
                "map {:?} has {} room(s); transit needs at least 2",
                map.name,
                map.rooms.len()
            )));
        }
        let world = Arc::new(World::new(map, cfg.local.world()));
        Ok(Self {
            cfg,
            world,
            rng: ChaCha8Rng::seed_from_u64(0),
            core: None,
            mirror: None,
            path_len: 0,
            start_room: 0,
            target_room: 0,
            obs: vec![0.0; TRANSIT_OBS_LEN],
            steps: 0,
            done: true,
        })
    }

    /// The world.
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// Start and target room of the current episode.
    pub fn rooms(&self) -> (usize, usize) {
        (self.start_room, self.target_room)
    }

    /// Cells of the transit path of this episode.
    pub fn path_len(&self) -> usize {
        self.path_len
    }

    /// The velocity setpoint now in force (the sum of the clipped actions, clamped).
    pub fn setpoint(&self) -> scoutflow_msg::BodyVelocity {
        self.core.as_ref().map(|c| c.setpoint).unwrap_or_default()
    }

    /// Transit cells not yet consumed.
    pub fn remaining(&self) -> usize {
        self.mirror.as_ref().map_or(0, TransitCells::remaining)
    }

    /// The vehicle's true pose now.
    pub fn true_pose(&self) -> Option<scoutflow_msg::Pose2> {
        self.core
            .as_ref()
            .and_then(|c| c.sim.vehicles().first().map(|v| v.state().pose))
    }

    fn try_episode(&mut self) -> Result<Option<LocalCore>, EnvError> {
        let n = self.world.map().rooms.len();
        let start_room = self.rng.random_range(0..n);
        let target = (start_room + self.rng.random_range(1..n)) % n;
        let start = sample_start(&mut self.rng, &self.world, start_room)?;
        let seed = self.rng.next_u64();
        let mut core = LocalCore::new(self.world.clone(), self.cfg.local, start, start_room, seed)?;
        let pose = core.last.pose_estimate;
        if core.mm.on_global_action(target, &pose).is_err() {
            return Ok(None);
        }
        let Task::Transit { cells } = core.mm.task() else {
            return Ok(None);
        };
        self.mirror = Some(cells.clone());
        self.path_len = cells.remaining();
        self.start_room = start_room;
        self.target_room = target;
        Ok(Some(core))
    }
}

impl Env for TransitEnv {
    fn obs_len(&self) -> usize {
        TRANSIT_OBS_LEN
    }

    fn action_len(&self) -> usize {
        3
    }

    fn reset_into(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        check_len("observation buffer", obs.len(), TRANSIT_OBS_LEN)?;
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let mut core = None;
        for _ in 0..EPISODE_TRIES {
            if let Some(c) = self.try_episode()? {
                core = Some(c);
                break;
            }
        }
        let mut core = core.ok_or_else(|| {
            EnvError::NoEpisode(format!(
                "no transit path found in {EPISODE_TRIES} draws on map {:?}",
                self.world.map().name
            ))
        })?;
        if let Some(m) = self.mirror.as_mut() {
            m.consume_visible(&self.world, core.last.pose_estimate.position());
        }
        let out = core.observe();
        self.write_obs(&core, &out.local);
        obs.copy_from_slice(&self.obs);
        self.core = Some(core);
        self.steps = 0;
        self.done = false;
        Ok(())
    }

    fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOut, EnvError> {
        check_len("observation buffer", obs.len(), TRANSIT_OBS_LEN)?;
        let a = action3(action)?;
        let (mut core, mut mirror) = match (self.core.take(), self.mirror.take(), self.done) {
            (Some(c), Some(m), false) => (c, m),
            (c, m, _) => {
                self.core = c;
                self.mirror = m;
                return Err(EnvError::NeedsReset);
            }
        };
        let world = self.world.clone();
        let mut consumed = 0;
        let report = core.step(&a, |pose| {
            consumed += mirror.consume_visible(&world, pose.position());
        });
        let arrived = matches!(report.out.completed, Some(Completed::Arrived(_)));
        self.mirror = Some(mirror);
        self.write_obs(&core, &report.out.local);
        obs.copy_from_slice(&self.obs);
        self.steps += 1;
        let mut reward = CELL_REWARD * consumed as f32;
        if report.collided {
            reward += COLLISION_REWARD;
        }
        let terminated = report.collided || arrived;
        let truncated = !terminated && self.steps >= self.cfg.local.max_steps;
        self.done = terminated || truncated;
        let progress = if self.path_len == 0 {
            1.0
        } else {
            1.0 - self.remaining() as f64 / self.path_len as f64
        };
        let info = StepInfo {
            steps: self.steps,
            time_s: core.sim.time_s(),
            new_cells: consumed as u32,
            collision: report.collided,
            success: arrived && !report.collided,
            progress,
        };
        self.core = Some(core);
        Ok(StepOut {
            reward,
            terminated,
            truncated,
            info,
        })
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }
}

impl TransitEnv {
    /// The transit observation of this tick; after arrival (the map manager holds no transit
    /// any more) it is made from the remaining cells.
    fn write_obs(&mut self, core: &LocalCore, local: &LocalObservation) {
        match (local, &self.mirror) {
            (LocalObservation::Transit { obs }, _) => self.obs.copy_from_slice(obs),
            (_, Some(cells)) => {
                let obs = transit_observation(
                    &self.world,
                    cells,
                    &core.last.pose_estimate,
                    &core.last.vel,
                    &[],
                );
                self.obs.copy_from_slice(&obs);
            }
            _ => self.obs.fill(0.0),
        }
    }
}
