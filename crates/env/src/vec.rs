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
    threads: usize,
    /// Worker threads when `threads > 1`: kept for the VecEnv's life, because an OS thread
    /// spawned per step costs about 80 us on the 2-core dev machine, as much as the step itself.
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

impl<E: Env + Send> VecEnv<E> {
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
            threads: 1,
            pool: None,
        })
    }

    /// Steps the copies on `threads` OS threads (at least 1, at most one per copy), each taking
    /// a contiguous share of them; 1 (the default) steps them all on the caller's thread. The
    /// result does not depend on the thread count: every copy steps with its own generator and
    /// writes only its own slots.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.set_threads(threads);
        self
    }

    /// See [`VecEnv::with_threads`]. Falls back to one thread if the pool cannot be built.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.clamp(1, self.envs.len().max(1));
        self.pool = if self.threads > 1 {
            rayon::ThreadPoolBuilder::new()
                .num_threads(self.threads)
                .thread_name(|i| format!("scoutflow-env-{i}"))
                .build()
                .ok()
                .map(std::sync::Arc::new)
        } else {
            None
        };
        if self.pool.is_none() {
            self.threads = 1;
        }
    }

    /// Threads [`VecEnv::step_into`] uses.
    pub fn threads(&self) -> usize {
        self.threads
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
        let parts = Parts {
            envs: &mut self.envs,
            actions,
            obs: obs_out,
            rewards,
            terminated,
            truncated,
            final_obs: &mut self.final_obs,
            has_final: &mut self.has_final,
            infos: &mut self.infos,
        };
        let Some(pool) = self.pool.as_ref() else {
            return parts.step(ol, al);
        };
        let chunk = n.div_ceil(self.threads);
        let shares = parts.split(chunk, ol, al);
        let mut results = Vec::with_capacity(shares.len());
        pool.install(|| {
            use rayon::prelude::*;
            shares
                .into_par_iter()
                .map(|share| share.step(ol, al))
                .collect_into_vec(&mut results);
        });
        results.into_iter().collect()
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

/// One share of a VecEnv's copies and of the step buffers, copy after copy.
struct Parts<'a, E> {
    envs: &'a mut [E],
    actions: &'a [f32],
    obs: &'a mut [f32],
    rewards: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    final_obs: &'a mut [f32],
    has_final: &'a mut [bool],
    infos: &'a mut [StepInfo],
}

impl<'a, E: Env> Parts<'a, E> {
    /// Shares of `chunk` copies (the last may be shorter).
    fn split(self, chunk: usize, ol: usize, al: usize) -> Vec<Self> {
        let mut out = Vec::new();
        let mut rest = self;
        while rest.envs.len() > chunk {
            let (head, tail) = rest.split_at(chunk, ol, al);
            out.push(head);
            rest = tail;
        }
        out.push(rest);
        out
    }

    fn split_at(self, k: usize, ol: usize, al: usize) -> (Self, Self) {
        let (e0, e1) = self.envs.split_at_mut(k);
        let (a0, a1) = self.actions.split_at(k * al);
        let (o0, o1) = self.obs.split_at_mut(k * ol);
        let (r0, r1) = self.rewards.split_at_mut(k);
        let (t0, t1) = self.terminated.split_at_mut(k);
        let (u0, u1) = self.truncated.split_at_mut(k);
        let (f0, f1) = self.final_obs.split_at_mut(k * ol);
        let (h0, h1) = self.has_final.split_at_mut(k);
        let (i0, i1) = self.infos.split_at_mut(k);
        (
            Parts {
                envs: e0,
                actions: a0,
                obs: o0,
                rewards: r0,
                terminated: t0,
                truncated: u0,
                final_obs: f0,
                has_final: h0,
                infos: i0,
            },
            Parts {
                envs: e1,
                actions: a1,
                obs: o1,
                rewards: r1,
                terminated: t1,
                truncated: u1,
                final_obs: f1,
                has_final: h1,
                infos: i1,
            },
        )
    }

    /// Steps this share's copies in order; a finished copy is reset (the VecEnv's docs).
    fn step(self, ol: usize, al: usize) -> Result<(), EnvError> {
        for (i, env) in self.envs.iter_mut().enumerate() {
            let obs = &mut self.obs[i * ol..(i + 1) * ol];
            let out = env.step_into(&self.actions[i * al..(i + 1) * al], obs)?;
            self.rewards[i] = out.reward;
            self.terminated[i] = out.terminated;
            self.truncated[i] = out.truncated;
            self.infos[i] = out.info;
            let done = out.terminated || out.truncated;
            self.has_final[i] = done;
            if done {
                self.final_obs[i * ol..(i + 1) * ol].copy_from_slice(obs);
                env.reset_into(None, obs)?;
            }
        }
        Ok(())
    }
}
