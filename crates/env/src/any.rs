//! One type for every env, for bindings that pick the kind at run time.

use crate::{Env, EnvError, GlobalEnv, SearchEnv, StepOut, TransitEnv};

/// A search, transit or global env.
#[derive(Debug, Clone)]
pub enum AnyEnv {
    /// [`SearchEnv`].
    Search(Box<SearchEnv>),
    /// [`TransitEnv`].
    Transit(Box<TransitEnv>),
    /// [`GlobalEnv`].
    Global(Box<GlobalEnv>),
}

impl AnyEnv {
    fn inner(&self) -> &dyn Env {
        match self {
            AnyEnv::Search(e) => e.as_ref(),
            AnyEnv::Transit(e) => e.as_ref(),
            AnyEnv::Global(e) => e.as_ref(),
        }
    }

    fn inner_mut(&mut self) -> &mut dyn Env {
        match self {
            AnyEnv::Search(e) => e.as_mut(),
            AnyEnv::Transit(e) => e.as_mut(),
            AnyEnv::Global(e) => e.as_mut(),
        }
    }

    /// `search`, `transit` or `global`.
    pub fn kind(&self) -> &'static str {
        match self {
            AnyEnv::Search(_) => "search",
            AnyEnv::Transit(_) => "transit",
            AnyEnv::Global(_) => "global",
        }
    }
}

impl Env for AnyEnv {
    fn obs_len(&self) -> usize {
        self.inner().obs_len()
    }
    fn action_len(&self) -> usize {
        self.inner().action_len()
    }
    fn discrete_actions(&self) -> usize {
        self.inner().discrete_actions()
    }
    fn reset_into(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner_mut().reset_into(seed, obs)
    }
    fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOut, EnvError> {
        self.inner_mut().step_into(action, obs)
    }
    /// Search envs step their vehicle models together ([`SearchEnv`]'s `step_many_into`);
    /// any other mix steps one after another.
    fn step_many_into(
        envs: &mut [&mut Self],
        actions: &[&[f32]],
        obs: &mut [&mut [f32]],
    ) -> Vec<Result<StepOut, EnvError>> {
        let n = envs.len();
        let mut search: Vec<&mut SearchEnv> = envs
            .iter_mut()
            .filter_map(|e| match &mut **e {
                AnyEnv::Search(s) => Some(s.as_mut()),
                _ => None,
            })
            .collect();
        if search.len() == n {
            return SearchEnv::step_many_into(&mut search, actions, obs);
        }
        drop(search);
        crate::step_each(envs, actions, obs)
    }
    fn observation(&self) -> &[f32] {
        self.inner().observation()
    }
    fn action_mask_into(&self, mask: &mut [bool]) {
        self.inner().action_mask_into(mask)
    }
}
