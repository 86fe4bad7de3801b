//! Pose noise for the noisy-pose runs (SPEC.md: Gaussian, sigma 0.10 m per axis, 0.05 rad yaw,
//! fresh each sample).

use rand_distr::{Distribution, Normal};
use scoutflow_msg::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

/// Zero-mean Gaussian noise on a pose, independent per axis and per call.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseNoise {
    /// Standard deviation on x and on y, each, metres (0.10).
    pub sigma_xy_m: f64,
    /// Standard deviation on yaw, radians (0.05).
    pub sigma_yaw_rad: f64,
}

impl Default for PoseNoise {
    fn default() -> Self {
        Self {
            sigma_xy_m: 0.10,
            sigma_yaw_rad: 0.05,
        }
    }
}

impl PoseNoise {
    /// No noise: [`PoseNoise::sample`] returns the true pose.
    pub fn none() -> Self {
        Self {
            sigma_xy_m: 0.0,
            sigma_yaw_rad: 0.0,
        }
    }

    /// The SPEC.md noise of a noisy-pose run ([`PoseNoise::default`]) when `noisy`, else
    /// [`PoseNoise::none`].
    pub fn when(noisy: bool) -> Self {
        if noisy { Self::default() } else { Self::none() }
    }

    /// A noisy reading of `true_pose`: x, y and yaw each plus a fresh Gaussian draw (in that
    /// order), yaw wrapped into [-pi, pi]. An axis whose sigma is zero (or not a positive finite
    /// number) is returned exactly and draws nothing from `rng`.
    pub fn sample<R: rand::Rng + ?Sized>(&self, true_pose: &Pose2, rng: &mut R) -> Pose2 {
        let mut draw = |value: f64, sigma: f64| match Normal::new(0.0, sigma) {
            Ok(normal) if sigma.is_finite() && sigma > 0.0 => value + normal.sample(rng),
            _ => value,
        };
        let x_m = draw(true_pose.x_m, self.sigma_xy_m);
        let y_m = draw(true_pose.y_m, self.sigma_xy_m);
        let yaw = draw(true_pose.yaw_rad, self.sigma_yaw_rad);
        let yaw_rad = if self.sigma_yaw_rad > 0.0 {
            wrap_angle(yaw)
        } else {
            yaw
        };
        Pose2::new(x_m, y_m, yaw_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn stats(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn mean_and_sigma_over_20k_samples() {
        let noise = PoseNoise::default();
        let truth = Pose2::new(2.0, -3.0, 0.5);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let samples: Vec<Pose2> = (0..20_000)
            .map(|_| noise.sample(&truth, &mut rng))
            .collect();
        let (mx, sx) = stats(&samples.iter().map(|p| p.x_m).collect::<Vec<_>>());
        let (my, sy) = stats(&samples.iter().map(|p| p.y_m).collect::<Vec<_>>());
        let (myaw, syaw) = stats(&samples.iter().map(|p| p.yaw_rad).collect::<Vec<_>>());
        // Standard error of the mean: sigma / sqrt(20000) = 0.0007 m; of sigma: about 0.5 %.
        assert!(
            (mx - 2.0).abs() < 0.004 && (my + 3.0).abs() < 0.004,
            "{mx} {my}"
        );
        assert!((myaw - 0.5).abs() < 0.002, "{myaw}");
        assert!(
            (sx - 0.10).abs() < 0.003 && (sy - 0.10).abs() < 0.003,
            "{sx} {sy}"
        );
        assert!((syaw - 0.05).abs() < 0.0015, "{syaw}");
        // Axes are independent: the x-y correlation is near zero.
        let cov = samples
            .iter()
            .map(|p| (p.x_m - mx) * (p.y_m - my))
            .sum::<f64>()
            / 20_000.0;
        assert!((cov / (sx * sy)).abs() < 0.03, "{cov}");
    }

    #[test]
    fn same_seed_same_samples() {
        let noise = PoseNoise::default();
        let truth = Pose2::new(1.0, 1.0, 3.1);
        let mut a = ChaCha8Rng::seed_from_u64(42);
        let mut b = ChaCha8Rng::seed_from_u64(42);
        let mut c = ChaCha8Rng::seed_from_u64(43);
        let sa: Vec<Pose2> = (0..100).map(|_| noise.sample(&truth, &mut a)).collect();
        let sb: Vec<Pose2> = (0..100).map(|_| noise.sample(&truth, &mut b)).collect();
        let sc: Vec<Pose2> = (0..100).map(|_| noise.sample(&truth, &mut c)).collect();
        assert_eq!(sa, sb);
        assert_ne!(sa, sc);
        // Fresh each call: consecutive samples differ.
        assert_ne!(sa[0], sa[1]);
    }

    #[test]
    fn yaw_is_wrapped() {
        let noise = PoseNoise {
            sigma_xy_m: 0.0,
            sigma_yaw_rad: 0.5,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            let p = noise.sample(&Pose2::new(0.0, 0.0, std::f64::consts::PI), &mut rng);
            assert!((-std::f64::consts::PI..=std::f64::consts::PI).contains(&p.yaw_rad));
        }
    }

    #[test]
    fn zero_sigma_returns_the_pose_and_draws_nothing() {
        use rand::Rng;
        let truth = Pose2::new(0.1, 0.2, 0.3);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut fresh = ChaCha8Rng::seed_from_u64(5);
        assert_eq!(PoseNoise::none().sample(&truth, &mut rng), truth);
        assert_eq!(rng.next_u64(), fresh.next_u64());
    }
}
