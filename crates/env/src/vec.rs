//! N copies of an env stepped at once into caller-owned buffers.

use crate::{Env, EnvError, StepInfo, check_len};

/// A vectorised env. Finished copies reset at once (Stable-Baselines3 convention): the
/// observation written for such a copy is the first of its new episode, and the last one of the
/// finished episode stays available from [`VecEnv::final_obs`] until its next step.
#[derive(Debug, Clone)]
pub struct VecEnv<E> {
    envs: Vec<E>,
    obs_len: usize,
    act_len: usize,
    final_obs: Vec<f32>,
    has_final: Vec<bool>,
    infos: Vec<StepInfo>,
    scratch: Vec<f32>,
}

impl<E: Env> VecEnv<E> {
    /// A batch of `envs` (at least one, all of one observation and action length).
    pub fn new(envs: Vec<E>) -> Result<Self, EnvError> {
        let first = envs
            .first()
            .ok_or_else(|| EnvError::BadConfig("a VecEnv needs at least one env".into()))?;
        let (obs_len, act_len) = (first.obs_len(), first.action_len());
        if envs
            .iter()
            .any(|e| e.obs_len() != obs_len || e.action_len() != act_len)
        {
            return Err(EnvError::BadConfig(
                "every env of a VecEnv needs the same observation and action length".into(),
            ));
        }
        let n = envs.len();
        Ok(Self {
            envs,
            obs_len,
            act_len,
            final_obs: vec![0.0; n * obs_len],
            has_final: vec![false; n],
            infos: vec![StepInfo::default(); n],
            scratch: vec![0.0; obs_len],
        })
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false (a VecEnv has at least one copy).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Observation length of one copy.
    pub fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Action length of one copy.
    pub fn action_len(&self) -> usize {
        self.act_len
    }

    /// The copies.
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// Resets every copy: copy i with `seed + i` (wrapping), or each with its own generator.
    /// `obs_out` holds `len() * obs_len()` values, copy after copy.
    pub fn reset_into(&mut self, seed: Option<u64>, obs_out: &mut [f32]) -> Result<(), EnvError> {
        check_len(
            "observation buffer",
            obs_out.len(),
            self.len() * self.obs_len,
        )?;
        for (i, (env, obs)) in self
            .envs
            .iter_mut()
            .zip(obs_out.chunks_exact_mut(self.obs_len))
            .enumerate()
        {
            env.reset_into(seed.map(|s| s.wrapping_add(i as u64)), obs)?;
        }
        self.has_final.fill(false);
        self.infos.fill(StepInfo::default());
        Ok(())
    }

    /// Steps every copy with its action (`len() * action_len()` values) and writes the
    /// observations, rewards and end flags; finished copies are reset (see the type's docs).
    pub fn step_into(
        &mut self,
        actions: &[f32],
        obs_out: &mut [f32],
        rewards: &mut [f32],
        terminated: &mut [bool],
        truncated: &mut [bool],
    ) -> Result<(), EnvError> {
        let n = self.len();
        check_len("action buffer", actions.len(), n * self.act_len)?;
        check_len("observation buffer", obs_out.len(), n * self.obs_len)?;
        check_len("reward buffer", rewards.len(), n)?;
        check_len("terminated buffer", terminated.len(), n)?;
        check_len("truncated buffer", truncated.len(), n)?;
        let (ol, al) = (self.obs_len, self.act_len);
        for i in 0..n {
            let env = &mut self.envs[i];
            let obs = &mut obs_out[i * ol..(i + 1) * ol];
            let out = env.step_into(&actions[i * al..(i + 1) * al], obs)?;
            rewards[i] = out.reward;
            terminated[i] = out.terminated;
            truncated[i] = out.truncated;
            self.infos[i] = out.info;
            let done = out.terminated || out.truncated;
            self.has_final[i] = done;
            if done {
                self.final_obs[i * ol..(i + 1) * ol].copy_from_slice(obs);
                env.reset_into(None, &mut self.scratch)?;
                obs.copy_from_slice(&self.scratch);
            }
        }
        Ok(())
    }

    /// The last observation of the episode copy `i` finished in the latest step, if it did.
    pub fn final_obs(&self, i: usize) -> Option<&[f32]> {
        (*self.has_final.get(i)?).then(|| &self.final_obs[i * self.obs_len..(i + 1) * self.obs_len])
    }

    /// Infos of the latest step, one per copy.
    pub fn infos(&self) -> &[StepInfo] {
        &self.infos
    }

    /// Action masks of every copy, `len() * discrete_actions()` flags (empty for continuous
    /// envs).
    pub fn action_masks_into(&self, out: &mut [bool]) -> Result<(), EnvError> {
        let k = self.envs.first().map_or(0, Env::discrete_actions);
        check_len("mask buffer", out.len(), self.len() * k)?;
        if k > 0 {
            for (env, m) in self.envs.iter().zip(out.chunks_exact_mut(k)) {
                env.action_mask_into(m);
            }
        }
        Ok(())
    }
}
