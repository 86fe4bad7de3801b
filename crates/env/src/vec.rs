//! N copies of an env stepped at once into caller-owned buffers.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::{Env, EnvError, StepInfo, StepOut, check_len};

/// A vectorised env. Finished copies reset at once (Stable-Baselines3 convention): the
/// observation written for such a copy is the first of its new episode, and the last one of the
/// finished episode stays available from [`VecEnv::final_obs`] until its next step.
pub struct VecEnv<E> {
    /// Every copy with its action and what its last step gave (shared with the crew's threads).
    shared: Arc<Shared<E>>,
    obs_len: usize,
    act_len: usize,
    discrete: usize,
    final_obs: Vec<f32>,
    has_final: Vec<bool>,
    infos: Vec<StepInfo>,
    /// Threads stepping beside the caller's, `threads - 1` of them (none for one thread).
    crew: Vec<JoinHandle<()>>,
}

/// One copy and its step's inputs and outputs.
#[derive(Clone)]
struct Slot<E> {
    env: E,
    action: Vec<f32>,
    obs: Vec<f32>,
    reward: f32,
    terminated: bool,
    truncated: bool,
    info: StepInfo,
    /// The finished episode's last observation, when `done`.
    final_obs: Vec<f32>,
    done: bool,
    error: Option<EnvError>,
}

/// How many copies step together ([`Env::step_many_into`]). Two iris models stepped together
/// take 0.59 of the time of one after another, four or sixteen no less (`cargo bench -p
/// scoutflow-vehicle --bench iris`, 2-core dev machine), and a pair keeps the threads' shares
/// fine-grained.
const GROUP: usize = 2;

impl<E: Env> Slot<E> {
    /// Steps these copies together, each with its action; a finished copy is reset (the
    /// VecEnv's docs).
    fn step_group(slots: &mut [MutexGuard<'_, Slot<E>>]) {
        let mut envs = Vec::with_capacity(slots.len());
        let mut actions = Vec::with_capacity(slots.len());
        let mut obs = Vec::with_capacity(slots.len());
        for slot in slots.iter_mut() {
            let Slot {
                env,
                action,
                obs: o,
                ..
            } = &mut **slot;
            envs.push(env);
            actions.push(action.as_slice());
            obs.push(o.as_mut_slice());
        }
        let results = E::step_many_into(&mut envs, &actions, &mut obs);
        for (slot, result) in slots.iter_mut().zip(results) {
            slot.after_step(result);
        }
    }

    /// What a step gave, kept for the caller; a finished copy is reset.
    fn after_step(&mut self, result: Result<StepOut, EnvError>) {
        self.error = None;
        let out = match result {
            Ok(out) => out,
            Err(e) => {
                self.error = Some(e);
                return;
            }
        };
        self.reward = out.reward;
        self.terminated = out.terminated;
        self.truncated = out.truncated;
        self.info = out.info;
        self.done = out.terminated || out.truncated;
        if self.done {
            self.final_obs.copy_from_slice(&self.obs);
            if let Err(e) = self.env.reset_into(None, &mut self.obs) {
                self.error = Some(e);
            }
        }
    }
}

/// What the caller's thread and the crew share.
///
/// A batch: the caller writes the actions into the slots, rewinds the cursors and clears
/// `finished`, bumps `batch`; every thread (the caller's is thread 0) then claims the slots of
/// its own share by its cursor, then those left in the others' shares by theirs, until none is
/// left; the caller waits, spinning, until `finished` counts every slot. A copy thus stays on
/// one thread (and in its core's caches) unless that thread falls behind. The crew's threads
/// spin on `batch` between batches for [`SPIN`], then sleep on `wake`.
struct Shared<E> {
    slots: Box<[Mutex<Slot<E>>]>,
    batch: AtomicU64,
    /// Per thread, the next slot of its share to claim, and where its share ends.
    cursors: Box<[AtomicUsize]>,
    ends: Box<[usize]>,
    finished: AtomicUsize,
    /// The first panic of a batch's step, for the caller to resume.
    panic: Mutex<Option<Box<dyn std::any::Any + Send>>>,
    quit: AtomicBool,
    /// Threads of the crew asleep, and where they sleep.
    asleep: AtomicUsize,
    sleep: Mutex<()>,
    wake: Condvar,
}

/// How long a thread of the crew spins for the next batch before it sleeps. A rayon batch (a
/// job injected into a sleeping pool, the caller blocked on a latch) costs 24 us on the 2-core
/// dev machine even when empty, 36-55 us after a pause: a sixth to a quarter of a step of 16
/// iris copies. Spinning hands a batch over in well under a microsecond; a thread that slept
/// anyway only joins its batch late, the caller having started on it.
const SPIN: Duration = Duration::from_micros(500);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic in another thread's step leaves the slot as it was; the panic itself is the error.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl<E> Shared<E> {
    fn new(slots: Box<[Mutex<Slot<E>>]>) -> Self {
        let mut s = Self {
            slots,
            batch: AtomicU64::new(0),
            cursors: Box::new([]),
            ends: Box::new([]),
            finished: AtomicUsize::new(0),
            panic: Mutex::new(None),
            quit: AtomicBool::new(false),
            asleep: AtomicUsize::new(0),
            sleep: Mutex::new(()),
            wake: Condvar::new(),
        };
        s.share_out(1);
        s
    }

    /// Contiguous shares of the slots for `threads` threads, as even as can be.
    fn share_out(&mut self, threads: usize) {
        let n = self.slots.len();
        let t = threads.max(1);
        let start = |k: usize| k * n / t;
        self.cursors = (0..t).map(|k| AtomicUsize::new(start(k))).collect();
        self.ends = (0..t).map(|k| start(k + 1)).collect();
    }
}

impl<E: Env> Shared<E> {
    /// Thread `me`'s part of a batch: the slots of its share, then any left in the others'.
    fn work(&self, me: usize) {
        let t = self.cursors.len();
        for k in (0..t).map(|j| (me + j) % t) {
            loop {
                let i = self.cursors[k].fetch_add(GROUP, Ordering::SeqCst);
                if i >= self.ends[k] {
                    break;
                }
                let group = i..(i + GROUP).min(self.ends[k]);
                let n = group.len();
                // A panicking step still counts as finished (the caller resumes the panic).
                let step = std::panic::AssertUnwindSafe(|| {
                    let mut slots: Vec<_> = self.slots[group].iter().map(lock).collect();
                    Slot::step_group(&mut slots);
                });
                if let Err(p) = std::panic::catch_unwind(step) {
                    lock(&self.panic).get_or_insert(p);
                }
                self.finished.fetch_add(n, Ordering::SeqCst);
            }
        }
    }

    /// Thread `me` (1, 2, ...) of the crew: every batch after `seen`, until `quit`.
    fn crew_loop(&self, me: usize) {
        let mut seen = self.batch.load(Ordering::SeqCst);
        loop {
            let since = Instant::now();
            let mut spins = 0u32;
            loop {
                if self.quit.load(Ordering::SeqCst) {
                    return;
                }
                let b = self.batch.load(Ordering::SeqCst);
                if b != seen {
                    seen = b;
                    break;
                }
                spins = spins.wrapping_add(1);
                if !spins.is_multiple_of(64) || since.elapsed() < SPIN {
                    std::hint::spin_loop();
                    continue;
                }
                let guard = lock(&self.sleep);
                self.asleep.fetch_add(1, Ordering::SeqCst);
                // Checked under the lock the caller takes to notify: no wake-up is lost.
                let guard = self
                    .wake
                    .wait_while(guard, |_| {
                        self.batch.load(Ordering::SeqCst) == seen
                            && !self.quit.load(Ordering::SeqCst)
                    })
                    .unwrap_or_else(PoisonError::into_inner);
                self.asleep.fetch_sub(1, Ordering::SeqCst);
                drop(guard);
            }
            self.work(me);
        }
    }

    /// Starts a batch and works on it with the crew; returns when every slot has stepped.
    fn run_batch(&self) {
        self.finished.store(0, Ordering::SeqCst);
        for (k, c) in self.cursors.iter().enumerate() {
            c.store(if k == 0 { 0 } else { self.ends[k - 1] }, Ordering::SeqCst);
        }
        self.batch.fetch_add(1, Ordering::SeqCst);
        if self.asleep.load(Ordering::SeqCst) > 0 {
            let _guard = lock(&self.sleep);
            self.wake.notify_all();
        }
        self.work(0);
        // The last copies are in the crew's hands: spin, yielding the core after a while (a
        // thread of the crew descheduled mid-step needs it back).
        let mut spins = 0u32;
        while self.finished.load(Ordering::SeqCst) < self.slots.len() {
            spins = spins.saturating_add(1);
            if spins < 1 << 14 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        if let Some(p) = lock(&self.panic).take() {
            std::panic::resume_unwind(p);
        }
    }
}

impl<E: Env + Send + 'static> VecEnv<E> {
    /// A batch of `envs` (at least one, all of one observation and action length).
    pub fn new(envs: Vec<E>) -> Result<Self, EnvError> {
        let first = envs
            .first()
            .ok_or_else(|| EnvError::BadConfig("a VecEnv needs at least one env".into()))?;
        let (obs_len, act_len) = (first.obs_len(), first.action_len());
        let discrete = first.discrete_actions();
        if envs
            .iter()
            .any(|e| e.obs_len() != obs_len || e.action_len() != act_len)
        {
            return Err(EnvError::BadConfig(
                "every env of a VecEnv needs the same observation and action length".into(),
            ));
        }
        let n = envs.len();
        let slots = envs
            .into_iter()
            .map(|env| {
                Mutex::new(Slot {
                    env,
                    action: vec![0.0; act_len],
                    obs: vec![0.0; obs_len],
                    reward: 0.0,
                    terminated: false,
                    truncated: false,
                    info: StepInfo::default(),
                    final_obs: vec![0.0; obs_len],
                    done: false,
                    error: None,
                })
            })
            .collect();
        Ok(Self {
            shared: Arc::new(Shared::new(slots)),
            obs_len,
            act_len,
            discrete,
            final_obs: vec![0.0; n * obs_len],
            has_final: vec![false; n],
            infos: vec![StepInfo::default(); n],
            crew: Vec::new(),
        })
    }

    /// Steps the copies on `threads` OS threads (at least 1, at most one per copy): the
    /// caller's and `threads - 1` kept for the VecEnv's life, each taking the next copy not yet
    /// stepped until none is left; 1 (the default) steps them all on the caller's thread. The
    /// result does not depend on the thread count: every copy steps with its own generator and
    /// writes only its own slots.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.set_threads(threads);
        self
    }

    /// See [`VecEnv::with_threads`]. Falls back to fewer threads if the system cannot start
    /// them.
    pub fn set_threads(&mut self, threads: usize) {
        let want = threads.clamp(1, self.len().max(1)) - 1;
        if want == self.crew.len() {
            return;
        }
        self.stop_crew();
        // No thread of the crew holds the shared part now.
        if let Some(shared) = Arc::get_mut(&mut self.shared) {
            shared.share_out(want + 1);
        }
        for i in 1..=want {
            let shared = Arc::clone(&self.shared);
            match std::thread::Builder::new()
                .name(format!("scoutflow-env-{i}"))
                .spawn(move || shared.crew_loop(i))
            {
                Ok(h) => self.crew.push(h),
                // The others take the share of a thread that did not start.
                Err(_) => break,
            }
        }
    }

    /// Threads [`VecEnv::step_into`] uses.
    pub fn threads(&self) -> usize {
        self.crew.len() + 1
    }
}

impl<E> VecEnv<E> {
    fn stop_crew(&mut self) {
        if self.crew.is_empty() {
            return;
        }
        self.shared.quit.store(true, Ordering::SeqCst);
        {
            let _guard = self
                .shared
                .sleep
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            self.shared.wake.notify_all();
        }
        for h in self.crew.drain(..) {
            // A thread of the crew that panicked has nothing more to say here.
            h.join().ok();
        }
        self.shared.quit.store(false, Ordering::SeqCst);
    }
}

impl<E> Drop for VecEnv<E> {
    fn drop(&mut self) {
        self.stop_crew();
    }
}

impl<E: Env> VecEnv<E> {
    /// Number of copies.
    pub fn len(&self) -> usize {
        self.shared.slots.len()
    }

    /// Always false (a VecEnv has at least one copy).
    pub fn is_empty(&self) -> bool {
        self.shared.slots.is_empty()
    }

    /// Observation length of one copy.
    pub fn obs_len(&self) -> usize {
        self.obs_len
    }

    /// Action length of one copy.
    pub fn action_len(&self) -> usize {
        self.act_len
    }

    /// Number of discrete actions of one copy ([`Env::discrete_actions`]; 0 for continuous
    /// envs).
    pub fn discrete_actions(&self) -> usize {
        self.discrete
    }

    /// Calls `f` with copy `i` (`None` past the last).
    pub fn with_env<R>(&self, i: usize, f: impl FnOnce(&E) -> R) -> Option<R> {
        self.shared.slots.get(i).map(|s| f(&lock(s).env))
    }

    /// Resets every copy: copy i with `seed + i` (wrapping), or each with its own generator.
    /// `obs_out` holds `len() * obs_len()` values, copy after copy.
    pub fn reset_into(&mut self, seed: Option<u64>, obs_out: &mut [f32]) -> Result<(), EnvError> {
        check_len(
            "observation buffer",
            obs_out.len(),
            self.len() * self.obs_len,
        )?;
        for (i, (slot, obs)) in self
            .shared
            .slots
            .iter()
            .zip(obs_out.chunks_exact_mut(self.obs_len))
            .enumerate()
        {
            let mut s = lock(slot);
            s.env
                .reset_into(seed.map(|s| s.wrapping_add(i as u64)), obs)?;
            s.obs.copy_from_slice(obs);
            s.done = false;
        }
        self.has_final.fill(false);
        self.infos.fill(StepInfo::default());
        Ok(())
    }

    /// Steps every copy with its action (`len() * action_len()` values) and writes the
    /// observations, rewards and end flags; finished copies are reset (see the type's docs).
    /// On an error the buffers may hold this step's values for some copies; the first copy's
    /// error (by index) is returned.
    pub fn step_into(
        &mut self,
        actions: &[f32],
        obs_out: &mut [f32],
        rewards: &mut [f32],
        terminated: &mut [bool],
        truncated: &mut [bool],
    ) -> Result<(), EnvError> {
        let n = self.len();
        let (ol, al) = (self.obs_len, self.act_len);
        check_len("action buffer", actions.len(), n * al)?;
        check_len("observation buffer", obs_out.len(), n * ol)?;
        check_len("reward buffer", rewards.len(), n)?;
        check_len("terminated buffer", terminated.len(), n)?;
        check_len("truncated buffer", truncated.len(), n)?;
        for (slot, a) in self.shared.slots.iter().zip(actions.chunks_exact(al)) {
            lock(slot).action.copy_from_slice(a);
        }
        if self.crew.is_empty() {
            for group in self.shared.slots.chunks(GROUP) {
                let mut slots: Vec<_> = group.iter().map(lock).collect();
                Slot::step_group(&mut slots);
            }
        } else {
            self.shared.run_batch();
        }
        let mut first_error = None;
        for (i, slot) in self.shared.slots.iter().enumerate() {
            let mut s = lock(slot);
            if let Some(e) = s.error.take() {
                first_error.get_or_insert(e);
                continue;
            }
            obs_out[i * ol..(i + 1) * ol].copy_from_slice(&s.obs);
            rewards[i] = s.reward;
            terminated[i] = s.terminated;
            truncated[i] = s.truncated;
            self.infos[i] = s.info;
            self.has_final[i] = s.done;
            if s.done {
                self.final_obs[i * ol..(i + 1) * ol].copy_from_slice(&s.final_obs);
            }
        }
        first_error.map_or(Ok(()), Err)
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
        let k = self.discrete;
        check_len("mask buffer", out.len(), self.len() * k)?;
        if k > 0 {
            for (slot, m) in self.shared.slots.iter().zip(out.chunks_exact_mut(k)) {
                lock(slot).env.action_mask_into(m);
            }
        }
        Ok(())
    }
}

impl<E: Env + Clone + Send + 'static> Clone for VecEnv<E> {
    /// Copies of every env in its state now, on as many threads.
    fn clone(&self) -> Self {
        let mut v = Self {
            shared: Arc::new(Shared::new(
                self.shared
                    .slots
                    .iter()
                    .map(|s| Mutex::new(lock(s).clone()))
                    .collect(),
            )),
            obs_len: self.obs_len,
            act_len: self.act_len,
            discrete: self.discrete,
            final_obs: self.final_obs.clone(),
            has_final: self.has_final.clone(),
            infos: self.infos.clone(),
            crew: Vec::new(),
        };
        v.set_threads(self.threads());
        v
    }
}

impl<E> std::fmt::Debug for VecEnv<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecEnv")
            .field("len", &self.shared.slots.len())
            .field("obs_len", &self.obs_len)
            .field("act_len", &self.act_len)
            .field("threads", &(self.crew.len() + 1))
            .finish_non_exhaustive()
    }
}
