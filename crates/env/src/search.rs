//! The search env: one generated room, searched from a random clear start.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_map::Map;
use scoutflow_map_manager::LocalObservation;
use scoutflow_msg::SEARCH_OBS_LEN;
use scoutflow_vehicle::ModelKind;
use scoutflow_world::{World, search_observation};

use crate::local::{LocalCore, TICK_S, TICKS_PER_STEP, TickReport, action3};
use crate::{
    CELL_REWARD, COLLISION_REWARD, Env, EnvError, SearchConfig, StepInfo, StepOut, check_len,
    generate_room, sample_start,
};

/// The search env (observation 47, action 3). See the crate docs for rewards and ends.
#[derive(Debug, Clone)]
pub struct SearchEnv {
    cfg: SearchConfig,
    rng: ChaCha8Rng,
    core: Option<LocalCore>,
    obs: Vec<f32>,
    steps: u32,
    done: bool,
}

impl SearchEnv {
    /// A search env; call [`Env::reset_into`] before stepping.
    pub fn new(cfg: SearchConfig) -> Result<Self, EnvError> {
        cfg.local.validate()?;
        Ok(Self {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(0),
            core: None,
            obs: vec![0.0; SEARCH_OBS_LEN],
            steps: 0,
            done: true,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SearchConfig {
        &self.cfg
    }

    /// The map of the current episode (its start pose is a placeholder; see
    /// [`SearchEnv::true_pose`]).
    pub fn map(&self) -> Option<&Map> {
        self.core.as_ref().map(|c| c.world.map())
    }

    /// The world of the current episode.
    pub fn world(&self) -> Option<&Arc<World>> {
        self.core.as_ref().map(|c| &c.world)
    }

    /// The vehicle's true pose now.
    pub fn true_pose(&self) -> Option<scoutflow_msg::Pose2> {
        self.core
            .as_ref()
            .and_then(|c| c.sim.vehicles().first().map(|v| v.state().pose))
    }

    /// The velocity setpoint now in force (the sum of the clipped actions, clamped).
    pub fn setpoint(&self) -> scoutflow_msg::BodyVelocity {
        self.core.as_ref().map(|c| c.setpoint).unwrap_or_default()
    }

    /// True area fraction of the room explored.
    pub fn true_area_fraction(&self) -> f64 {
        self.core
            .as_ref()
            .map_or(0.0, |c| c.sim.truth().area_fraction(0))
    }

    /// The checks before a step: buffer length, action, an episode under way.
    fn ready(&self, action: &[f32], obs: &[f32]) -> Result<[f32; 3], EnvError> {
        check_len("observation buffer", obs.len(), SEARCH_OBS_LEN)?;
        let a = action3(action)?;
        match (&self.core, self.done) {
            (Some(_), false) => Ok(a),
            _ => Err(EnvError::NeedsReset),
        }
    }

    /// A step's end, once its ticks ran: observation, reward, termination.
    fn finish(
        &mut self,
        before: usize,
        report: &TickReport,
        obs: &mut [f32],
    ) -> Result<StepOut, EnvError> {
        let Some(core) = self.core.as_ref() else {
            return Err(EnvError::NeedsReset);
        };
        let new_cells = Self::explored(core).saturating_sub(before);
        write_obs(core, &report.out.local, &mut self.obs);
        obs.copy_from_slice(&self.obs);
        self.steps += 1;
        let all = core.sim.truth().unexplored_count(0) == 0;
        let mut reward = CELL_REWARD * new_cells as f32;
        if report.collided {
            reward += COLLISION_REWARD;
        }
        let terminated = report.collided || all;
        let truncated = !terminated && self.steps >= self.cfg.local.max_steps;
        self.done = terminated || truncated;
        Ok(StepOut {
            reward,
            terminated,
            truncated,
            info: StepInfo {
                steps: self.steps,
                time_s: core.sim.time_s(),
                new_cells: new_cells as u32,
                collision: report.collided,
                success: all && !report.collided,
                progress: core.sim.truth().area_fraction(0),
            },
        })
    }

    fn explored(core: &LocalCore) -> usize {
        core.sim.truth().explored_count(0)
    }
}

impl Env for SearchEnv {
    fn obs_len(&self) -> usize {
        SEARCH_OBS_LEN
    }

    fn action_len(&self) -> usize {
        3
    }

    fn reset_into(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        check_len("observation buffer", obs.len(), SEARCH_OBS_LEN)?;
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let map = generate_room(&mut self.rng, &self.cfg)?;
        let world = Arc::new(World::new(map, self.cfg.local.world()));
        let start = sample_start(&mut self.rng, &world, 0)?;
        let sim_seed = self.rng.next_u64();
        let mut core = LocalCore::new(world, self.cfg.local, start, 0, sim_seed)?;
        let pose = core.last.pose_estimate;
        core.mm
            .on_global_action(0, &pose)
            .map_err(|e| EnvError::NoEpisode(e.to_string()))?;
        let out = core.observe();
        write_obs(&core, &out.local, &mut self.obs);
        obs.copy_from_slice(&self.obs);
        self.core = Some(core);
        self.steps = 0;
        self.done = false;
        Ok(())
    }

    fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOut, EnvError> {
        let a = self.ready(action, obs)?;
        let Some(core) = self.core.as_mut() else {
            return Err(EnvError::NeedsReset);
        };
        let before = Self::explored(core);
        let report = core.step(&a, |_| {});
        self.finish(before, &report, obs)
    }

    /// The copies' vehicle models step together ([`LocalCore::step_many`]): the same results
    /// as one after another, in three quarters of the time with the iris model.
    fn step_many_into(
        envs: &mut [&mut Self],
        actions: &[&[f32]],
        obs: &mut [&mut [f32]],
    ) -> Vec<Result<StepOut, EnvError>> {
        // Only the iris model gains (its substeps interleave); the others lose a tenth to the
        // bookkeeping (basic: 367 k -> 332 k steps/s for 16 copies), so they step in turn.
        if envs.iter().any(|e| e.cfg.local.model != ModelKind::Iris) {
            return crate::step_each(envs, actions, obs);
        }
        let mut results: Vec<Option<Result<StepOut, EnvError>>> =
            (0..envs.len()).map(|_| None).collect();
        let mut ready = Vec::with_capacity(envs.len());
        for (i, ((env, action), o)) in envs.iter_mut().zip(actions).zip(obs.iter()).enumerate() {
            match env.ready(action, o) {
                Ok(a) => ready.push((i, a)),
                Err(e) => results[i] = Some(Err(e)),
            }
        }
        let mut befores = Vec::with_capacity(ready.len());
        let mut cores = Vec::with_capacity(ready.len());
        let mut acts = Vec::with_capacity(ready.len());
        let mut next = ready.iter().peekable();
        for (i, env) in envs.iter_mut().enumerate() {
            if let Some((_, a)) = next.next_if(|(j, _)| *j == i)
                && let Some(core) = env.core.as_mut()
            {
                befores.push(Self::explored(core));
                cores.push(core);
                acts.push(*a);
            }
        }
        let reports = LocalCore::step_many(&mut cores, &acts);
        drop(cores);
        for (((i, _), before), report) in ready.iter().zip(befores).zip(&reports) {
            results[*i] = Some(envs[*i].finish(before, report, obs[*i]));
        }
        results
            .into_iter()
            .map(|r| r.unwrap_or(Err(EnvError::NeedsReset)))
            .collect()
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }
}

/// The search observation of this tick (made afresh should the map manager have none).
fn write_obs(core: &LocalCore, local: &LocalObservation, out: &mut [f32]) {
    match local {
        LocalObservation::Search { obs, .. } => out.copy_from_slice(obs),
        _ => {
            let obs = search_observation(
                &core.world,
                core.mm.belief(),
                0,
                &core.last.pose_estimate,
                &core.last.vel,
                &[],
            );
            out.copy_from_slice(&obs);
        }
    }
}

/// Simulated seconds per env step.
pub const STEP_S: f64 = TICK_S * TICKS_PER_STEP as f64;
