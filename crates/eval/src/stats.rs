//! 95 % confidence intervals for the figures every report gives (SPEC.md: "Every mean comes
//! with a 95 % confidence interval; every collision rate with its count of trials").
//!
//! - A mean: Student's t interval, `mean +- t(0.975, n - 1) s / sqrt(n)`.
//! - A rate (k of n trials): the Wilson score interval, which stays inside [0, 1] and is not
//!   empty at k = 0 (0 of 50 is "at most 7.1 %", not "0 %").

use serde::Serialize;

/// A mean with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanCi {
    /// The mean (NaN with no values).
    pub mean: f64,
    /// Lower end of the 95 % interval (NaN, `null` in JSON, for fewer than two values: one
    /// value has no interval).
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Values.
    pub n: usize,
}

impl MeanCi {
    /// The mean and interval of `xs`.
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = xs.into_iter().collect();
        let n = v.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                lo: f64::NAN,
                hi: f64::NAN,
                n,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Self {
                mean,
                lo: f64::NAN,
                hi: f64::NAN,
                n,
            };
        }
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        let half = t975(n - 1) * (var / n as f64).sqrt();
        Self {
            mean,
            lo: mean - half,
            hi: mean + half,
            n,
        }
    }

    /// Half the interval's width (NaN for fewer than two values).
    pub fn half_width(&self) -> f64 {
        0.5 * (self.hi - self.lo)
    }

    /// `mean +- half` with `digits` decimals (`-` with no values, `mean (1 run)` with one: a
    /// single value has no interval).
    pub fn show(&self, digits: usize) -> String {
        if !self.mean.is_finite() {
            return "-".to_string();
        }
        if self.n == 1 {
            return format!("{:.digits$} (1 run)", self.mean);
        }
        format!("{:.digits$} ± {:.digits$}", self.mean, self.half_width())
    }
}

/// A rate, k of n, with its 95 % Wilson interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateCi {
    /// Trials with the event.
    pub k: usize,
    /// Trials.
    pub n: usize,
    /// Lower end of the 95 % interval, as a fraction.
    pub lo: f64,
    /// Upper end, as a fraction.
    pub hi: f64,
}

impl RateCi {
    /// `k` of `n`.
    pub fn of(k: usize, n: usize) -> Self {
        if n == 0 {
            return Self {
                k,
                n,
                lo: f64::NAN,
                hi: f64::NAN,
            };
        }
        let z = 1.959_963_984_540_054_f64;
        let nf = n as f64;
        let p = k as f64 / nf;
        let denom = 1.0 + z * z / nf;
        let centre = (p + z * z / (2.0 * nf)) / denom;
        let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
        // At k = 0 (k = n) the lower (upper) end is exactly 0 (1); rounding would leave 1e-17.
        let lo = if k == 0 {
            0.0
        } else {
            (centre - half).max(0.0)
        };
        let hi = if k >= n {
            1.0
        } else {
            (centre + half).min(1.0)
        };
        Self { k, n, lo, hi }
    }

    /// `k/n (lo-hi %)`.
    pub fn show(&self) -> String {
        if self.n == 0 {
            return "-".to_string();
        }
        format!(
            "{}/{} ({:.1}-{:.1} %)",
            self.k,
            self.n,
            100.0 * self.lo,
            100.0 * self.hi
        )
    }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => TABLE[df - 1],
        _ => {
            // Cornish-Fisher expansion around the normal quantile (error below 1e-4 past 30).
            let z = 1.959_963_984_540_054_f64;
            let d = df as f64;
            let g1 = (z.powi(3) + z) / 4.0;
            let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
            let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
            z + g1 / d + g2 / (d * d) + g3 / (d * d * d)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_tables() {
        assert!((t975(1) - 12.706).abs() < 1e-9);
        assert!((t975(49) - 2.0096).abs() < 2e-4, "{}", t975(49));
        assert!((t975(99) - 1.9842).abs() < 2e-4, "{}", t975(99));
        assert!((t975(1_000_000) - 1.96).abs() < 1e-3);
    }

    #[test]
    fn a_mean_and_a_rate() {
        let m = MeanCi::of([1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.mean, 2.5);
        // s = 1.2910, t(3) = 3.182: half 2.054.
        assert!((m.half_width() - 3.182 * 1.290_994_448_7 / 2.0).abs() < 1e-6);
        let r = RateCi::of(0, 50);
        assert!(r.lo.abs() < 1e-12, "{}", r.lo);
        assert!((r.hi - 0.0713).abs() < 1e-3, "{}", r.hi);
        let r = RateCi::of(5, 10);
        assert!(r.lo > 0.2 && r.hi < 0.8 && (r.lo + r.hi - 1.0).abs() < 1e-9);
        assert!(MeanCi::of([]).mean.is_nan());
        let one = MeanCi::of([179.1]);
        assert_eq!(one.mean, 179.1);
        assert!(one.lo.is_nan() && one.hi.is_nan());
        assert_eq!(one.show(1), "179.1 (1 run)");
    }
}
