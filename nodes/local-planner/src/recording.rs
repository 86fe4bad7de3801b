//! Recording an expert for imitation learning (DART, Laskey et al. 2017).
//!
//! [`Recorder`] wraps an expert [`LocalPolicy`]. On every step it asks the expert for its action,
//! stores the pair (observation, clean expert action) in a shared [`RecordBuffer`], and returns
//! the expert action plus zero-mean Gaussian noise, so that the vehicle visits the states a
//! slightly imperfect learner would visit while every label stays the expert's clean choice.

use std::sync::{Arc, Mutex};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use scoutflow_msg::{BodyVelocity, LocalAction};

use crate::{LocalPolicy, MAX_ACTION};

/// Recorded pairs, stored row-major: `obs` holds `len() * obs_len` values, `actions` holds
/// `len() * 3` values (dvx, dvy, dyaw rate, each in [-0.25, 0.25]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordBuffer {
    /// Length of one observation row (0 until the first record).
    pub obs_len: usize,
    /// Observations, row after row.
    pub obs: Vec<f32>,
    /// Clean expert actions, row after row.
    pub actions: Vec<f32>,
}

impl RecordBuffer {
    /// Number of recorded pairs.
    pub fn len(&self) -> usize {
        self.actions.len() / 3
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Appends one pair. An observation whose length differs from the earlier rows' is skipped
    /// (returns false), so the rows stay rectangular.
    pub fn push(&mut self, obs: &[f32], action: &LocalAction) -> bool {
        if self.is_empty() {
            self.obs_len = obs.len();
        } else if obs.len() != self.obs_len {
            return false;
        }
        self.obs.extend_from_slice(obs);
        self.actions
            .extend_from_slice(&[action.dvx_mps, action.dvy_mps, action.dyaw_rate_radps]);
        true
    }

    /// Moves every pair of `other` to the end of this buffer (rows of another length are
    /// dropped). Returns the pairs moved.
    pub fn append(&mut self, other: &mut RecordBuffer) -> usize {
        if other.is_empty() {
            return 0;
        }
        if self.is_empty() {
            self.obs_len = other.obs_len;
        } else if other.obs_len != self.obs_len {
            *other = RecordBuffer::default();
            return 0;
        }
        let n = other.len();
        self.obs.append(&mut other.obs);
        self.actions.append(&mut other.actions);
        *other = RecordBuffer::default();
        n
    }
}

/// A buffer shared between the recorder (inside a planner) and the code that drives missions.
pub type SharedBuffer = Arc<Mutex<RecordBuffer>>;

/// The noise the recorder adds to the expert's action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionNoise {
    /// Standard deviation per action component (dvx m/s, dvy m/s, dyaw rad/s); 0 adds nothing.
    pub sigma: [f32; 3],
    /// Seed of the noise stream (ChaCha8).
    pub seed: u64,
}

/// A [`LocalPolicy`] that records its inner expert and acts with noise (DART).
pub struct Recorder<P> {
    inner: P,
    buffer: SharedBuffer,
    normals: [Option<Normal<f32>>; 3],
    rng: ChaCha8Rng,
}

impl<P: LocalPolicy> std::fmt::Debug for Recorder<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("inner", &self.inner.name())
            .finish_non_exhaustive()
    }
}

impl<P: LocalPolicy> Recorder<P> {
    /// Wraps `inner`; pairs go to `buffer`, actions get `noise` (a sigma that is not a positive
    /// finite number means no noise on that component).
    pub fn new(inner: P, buffer: SharedBuffer, noise: ActionNoise) -> Self {
        let normal = |s: f32| {
            if s.is_finite() && s > 0.0 {
                Normal::new(0.0, s).ok()
            } else {
                None
            }
        };
        Self {
            inner,
            buffer,
            normals: noise.sigma.map(normal),
            rng: ChaCha8Rng::seed_from_u64(noise.seed),
        }
    }

    /// The wrapped expert.
    pub fn inner(&self) -> &P {
        &self.inner
    }

    fn noisy(&mut self, a: f32, k: usize) -> f32 {
        let n = self.normals[k].map_or(0.0, |d| d.sample(&mut self.rng));
        (a + n).clamp(-MAX_ACTION, MAX_ACTION)
    }
}

impl<P: LocalPolicy> LocalPolicy for Recorder<P> {
    fn name(&self) -> String {
        format!("dart({})", self.inner.name())
    }

    fn errors(&self) -> u64 {
        self.inner.errors()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let clean = self.inner.act(obs, setpoint);
        // A poisoned lock means another recorder panicked; its rows are still usable.
        let mut buf = match self.buffer.lock() {
            Ok(b) => b,
            Err(poisoned) => poisoned.into_inner(),
        };
        buf.push(obs, &clean);
        drop(buf);
        LocalAction {
            dvx_mps: self.noisy(clean.dvx_mps, 0),
            dvy_mps: self.noisy(clean.dvy_mps, 1),
            dyaw_rate_radps: self.noisy(clean.dyaw_rate_radps, 2),
        }
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An expert that always answers the same action.
    struct Fixed(LocalAction);

    impl LocalPolicy for Fixed {
        fn name(&self) -> String {
            "fixed".into()
        }
        fn act(&mut self, _obs: &[f32], _sp: &BodyVelocity) -> LocalAction {
            self.0
        }
    }

    fn fixed() -> Fixed {
        Fixed(LocalAction {
            dvx_mps: 0.1,
            dvy_mps: -0.2,
            dyaw_rate_radps: 0.0,
        })
    }

    #[test]
    fn records_clean_labels_and_acts_with_noise() {
        let buf = SharedBuffer::default();
        let noise = ActionNoise {
            sigma: [0.05, 0.05, 0.0],
            seed: 7,
        };
        let mut r = Recorder::new(fixed(), buf.clone(), noise);
        let sp = BodyVelocity::default();
        let mut sum_dx = 0.0f64;
        let n = 4000;
        for i in 0..n {
            let a = r.act(&[i as f32, 1.0], &sp);
            // No noise on yaw; every noisy component stays within the action range.
            assert_eq!(a.dyaw_rate_radps, 0.0);
            assert!(a.dvy_mps >= -0.25 && a.dvy_mps <= 0.25);
            sum_dx += f64::from(a.dvx_mps - 0.1);
        }
        let b = buf.lock().unwrap();
        assert_eq!(b.len(), n);
        assert_eq!(b.obs_len, 2);
        assert_eq!(&b.obs[..4], &[0.0, 1.0, 1.0, 1.0]);
        assert_eq!(&b.actions[3..6], &[0.1, -0.2, 0.0]);
        // Mean of 4000 draws of sigma 0.05: within 4 standard errors (0.0032) of zero.
        assert!((sum_dx / n as f64).abs() < 0.0032, "{}", sum_dx / n as f64);
        assert_eq!(r.name(), "dart(fixed)");
    }

    #[test]
    fn same_seed_same_actions() {
        let noise = ActionNoise {
            sigma: [0.1; 3],
            seed: 3,
        };
        let run = || {
            let mut r = Recorder::new(fixed(), SharedBuffer::default(), noise);
            (0..10)
                .map(|_| r.act(&[0.0], &BodyVelocity::default()).dvx_mps)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn rows_of_another_length_are_skipped() {
        let mut b = RecordBuffer::default();
        let a = fixed().0;
        assert!(b.push(&[1.0, 2.0], &a));
        assert!(!b.push(&[1.0], &a));
        let mut c = RecordBuffer::default();
        c.push(&[3.0, 4.0], &a);
        assert_eq!(b.append(&mut c), 1);
        assert!(c.is_empty());
        assert_eq!(b.obs, vec![1.0, 2.0, 3.0, 4.0]);
    }
}
