//! Collision prevention: a safety filter between a local policy and low-level control.
//!
//! The idea is PX4's Collision Prevention (`CP_DIST`): from the range readings around the
//! vehicle, cap the commanded velocity towards each obstacle so that the vehicle slows down and
//! stops short of it, whatever the planner asks. Here the readings are the 36 hazard rays of the
//! observation itself (SPEC.md: body angles 0, 10, ..., 350 degrees, distance from the vehicle
//! centre to the first wall or obstacle), so the filter needs no sensor the policy does not have.
//!
//! For each ray at body angle `a` with distance `d` within `range_m`, the commanded velocity's
//! component along `(cos a, sin a)` is capped at `gain_per_s * (d - stop_m)` (zero at `stop_m`;
//! the velocity away from the obstacle and across it is left alone, so the vehicle slides along
//! walls). Two passes over the rays, as one cut can change the component along the opposite
//! ray. Yaw rate is not touched: the body is a disc.
//!
//! It is off unless asked for ([`crate::LocalPlanner::set_guard`]); `scoutflow eval case1
//! --guard` reports a policy with it as `<policy>+guard`, beside the policy alone.
//! Deterministic and stateless.

use scoutflow_msg::BodyVelocity;

/// Tuning of the collision-prevention filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardConfig {
    /// Centre distance to an obstacle at which no speed towards it is allowed, metres (the body
    /// disc has a radius of 0.30).
    pub stop_m: f64,
    /// Speed allowed towards an obstacle per metre beyond `stop_m`, 1/s.
    pub gain_per_s: f64,
    /// Rays longer than this are ignored, metres.
    pub range_m: f64,
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            stop_m: 0.55,
            gain_per_s: 1.0,
            range_m: 2.0,
        }
    }
}

impl GuardConfig {
    /// Checks the tuning: finite, `stop_m` and `range_m` positive with `stop_m < range_m`,
    /// `gain_per_s` positive.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(self.stop_m) && ok(self.gain_per_s) && ok(self.range_m)) {
            return Err(format!(
                "guard tuning must be finite and positive, got {self:?}"
            ));
        }
        if self.stop_m >= self.range_m {
            return Err(format!(
                "guard stop_m ({}) must be below range_m ({})",
                self.stop_m, self.range_m
            ));
        }
        Ok(())
    }
}

/// Filters `cmd` (body frame) against the hazard `rays` (body angles evenly spaced from 0,
/// counter-clockwise). A ray that is not finite counts as an obstacle at distance 0 (stop
/// towards it): a sensor fault must not open the way.
pub fn guard(cfg: &GuardConfig, cmd: BodyVelocity, rays: &[f32]) -> BodyVelocity {
    let n = rays.len();
    if n == 0 {
        return cmd;
    }
    let mut v = [cmd.vx_mps, cmd.vy_mps];
    for _pass in 0..2 {
        for (k, &ray) in rays.iter().enumerate() {
            let d = if ray.is_finite() { f64::from(ray) } else { 0.0 };
            if d > cfg.range_m {
                continue;
            }
            let a = k as f64 * std::f64::consts::TAU / n as f64;
            let allowed = (cfg.gain_per_s * (d - cfg.stop_m)).max(0.0);
            crate::cap_along(&mut v, [a.cos(), a.sin()], allowed);
        }
    }
    BodyVelocity::new(v[0], v[1], cmd.yaw_rate_radps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rays_with(k: usize, d: f32) -> Vec<f32> {
        let mut r = vec![6.0; 36];
        r[k] = d;
        r
    }

    #[test]
    fn open_space_changes_nothing() {
        let cmd = BodyVelocity::new(0.4, -0.3, 0.2);
        assert_eq!(guard(&GuardConfig::default(), cmd, &[6.0; 36]), cmd);
    }

    #[test]
    fn speed_towards_a_close_wall_is_capped_and_along_it_kept() {
        let cfg = GuardConfig::default();
        // A wall 0.8 m ahead (ray 0): forward speed capped at 1.0 * (0.8 - 0.55) = 0.25.
        let out = guard(&cfg, BodyVelocity::new(0.5, 0.4, 0.1), &rays_with(0, 0.8));
        assert!((out.vx_mps - 0.25).abs() < 1e-6, "{out:?}");
        assert!((out.vy_mps - 0.4).abs() < 1e-9, "{out:?}");
        assert_eq!(out.yaw_rate_radps, 0.1);
        // Within stop_m: nothing forward, backing away still allowed.
        let out = guard(&cfg, BodyVelocity::new(0.5, 0.0, 0.0), &rays_with(0, 0.4));
        assert!(out.vx_mps.abs() < 1e-9, "{out:?}");
        let back = BodyVelocity::new(-0.3, 0.0, 0.0);
        assert_eq!(guard(&cfg, back, &rays_with(0, 0.4)), back);
        // A wall on the left (ray 9, 90 degrees) caps vy only.
        let out = guard(&cfg, BodyVelocity::new(0.2, 0.5, 0.0), &rays_with(9, 0.65));
        assert!((out.vy_mps - 0.1).abs() < 1e-6 && (out.vx_mps - 0.2).abs() < 1e-9);
    }

    #[test]
    fn a_corner_stops_both_ways_and_a_bad_ray_reads_as_contact() {
        let cfg = GuardConfig::default();
        let mut rays = vec![6.0; 36];
        rays[0] = 0.45;
        rays[9] = 0.45;
        let out = guard(&cfg, BodyVelocity::new(0.5, 0.5, 0.0), &rays);
        assert!(out.vx_mps <= 1e-9 && out.vy_mps <= 1e-9, "{out:?}");
        let out = guard(
            &cfg,
            BodyVelocity::new(0.5, 0.0, 0.0),
            &rays_with(0, f32::NAN),
        );
        assert!(out.vx_mps <= 1e-9, "{out:?}");
    }

    #[test]
    fn the_tuning_is_checked() {
        assert!(GuardConfig::default().validate().is_ok());
        let bad = GuardConfig {
            stop_m: 2.5,
            ..GuardConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("below range_m"));
        let bad = GuardConfig {
            gain_per_s: f64::NAN,
            ..GuardConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
