//! Vehicle-vehicle separation: a safety filter on the velocity command of a swarm vehicle.
//!
//! The policies and the scripted planner were made for one vehicle; another vehicle shows up in
//! their hazard rays as an obstacle, but one that moves. This filter sits between the local
//! planner and low-level control and keeps the body discs apart whatever the policy asks:
//!
//! - **braking barrier**: towards each neighbour within `range_m`, the commanded closing speed is
//!   capped at `gain_per_s * (d - safe_m)` (zero at `safe_m`, so two vehicles that both apply it
//!   close in exponentially and stop `safe_m` apart); speed across the line between them is left
//!   alone, so vehicles slide past each other;
//! - **yielding**: a vehicle that a neighbour outranks (a vehicle with a room in hand outranks a
//!   helper, a helper an idle one, then the lower id) steps aside from it, away and to its right,
//!   at `yield_mps`, so the one with the task gets through a door first. A step that a wall
//!   would stop (static hazard ray shorter than `wall_stop_m` that way) is turned to the other
//!   side, or dropped;
//! - **walls**: what the filter changed never flies the vehicle at a wall (static hazard ray)
//!   faster than the original command did, nor faster than `gain_per_s * (ray - wall_safe_m)`.
//!
//! Deterministic and stateless: the same inputs give the same command.

use scoutflow_msg::BodyVelocity;

/// Tuning of the separation filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeparationConfig {
    /// Centre distance the filter keeps between two vehicles, metres (discs touch at 0.6).
    pub safe_m: f64,
    /// Neighbours farther than this are ignored, metres.
    pub range_m: f64,
    /// Closing speed allowed per metre beyond `safe_m`, 1/s.
    pub gain_per_s: f64,
    /// Speed at which an outranked vehicle steps aside, m/s.
    pub yield_mps: f64,
    /// Distance within which an outranked vehicle steps aside, metres.
    pub yield_within_m: f64,
    /// A static hazard closer than this in the stepping direction stops the step, metres.
    pub wall_stop_m: f64,
    /// Distance from a wall (along a static ray) at which the filter adds no speed towards it,
    /// metres.
    pub wall_safe_m: f64,
}

impl Default for SeparationConfig {
    fn default() -> Self {
        Self {
            safe_m: 1.1,
            range_m: 3.0,
            gain_per_s: 0.6,
            yield_mps: 0.3,
            yield_within_m: 1.8,
            wall_stop_m: 0.9,
            wall_safe_m: 0.55,
        }
    }
}

/// Another vehicle as this one senses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Its position minus ours, world frame, metres.
    pub rel: [f64; 2],
    /// Whether it outranks us (we make way for it).
    pub outranks_me: bool,
}

/// Filters `cmd` (body frame, vehicle yaw `yaw_rad`) against `neighbours`. `static_rays` are
/// the 36 hazard distances to walls and obstacles only (body angles 0, 10, ..., 350 degrees)
/// that decide whether a step aside is free.
pub fn separate(
    cfg: &SeparationConfig,
    yaw_rad: f64,
    cmd: BodyVelocity,
    neighbours: &[Neighbour],
    static_rays: &[f32],
) -> BodyVelocity {
    if neighbours.is_empty() {
        return cmd;
    }
    let (s, c) = yaw_rad.sin_cos();
    // Body to world.
    let mut v = [
        c * cmd.vx_mps - s * cmd.vy_mps,
        s * cmd.vx_mps + c * cmd.vy_mps,
    ];
    let mut step = [0.0f64; 2];
    for nb in neighbours {
        let d = nb.rel[0].hypot(nb.rel[1]);
        if !(d.is_finite() && d > 1e-6 && d <= cfg.range_m) {
            continue;
        }
        let u = [nb.rel[0] / d, nb.rel[1] / d];
        crate::cap_along(&mut v, u, (cfg.gain_per_s * (d - cfg.safe_m)).max(0.0));
        if nb.outranks_me && d <= cfg.yield_within_m {
            // Away from it and to our right of the line to it.
            let away = [-u[0], -u[1]];
            let right = [u[1], -u[0]];
            let weight = ((cfg.yield_within_m - d) / (cfg.yield_within_m - cfg.safe_m * 0.5))
                .clamp(0.2, 1.0);
            for side in [right, [-right[0], -right[1]]] {
                let dir = normalise([away[0] + side[0], away[1] + side[1]]);
                if free_towards(dir, s, c, static_rays, cfg.wall_stop_m) {
                    step[0] += dir[0] * cfg.yield_mps * weight;
                    step[1] += dir[1] * cfg.yield_mps * weight;
                    break;
                }
            }
        }
    }
    v[0] += step[0];
    v[1] += step[1];
    // What the filter changed must not fly the vehicle at a wall faster than the command did.
    let orig = [
        c * cmd.vx_mps - s * cmd.vy_mps,
        s * cmd.vx_mps + c * cmd.vy_mps,
    ];
    let n = static_rays.len();
    for (k, &ray) in static_rays.iter().enumerate() {
        let ray = f64::from(ray);
        if ray > cfg.range_m {
            continue;
        }
        let a = k as f64 * std::f64::consts::TAU / n as f64;
        let (sa, ca) = a.sin_cos();
        let dir = [c * ca - s * sa, s * ca + c * sa];
        let before = orig[0] * dir[0] + orig[1] * dir[1];
        let allowed = before
            .max(cfg.gain_per_s * (ray - cfg.wall_safe_m))
            .max(0.0);
        crate::cap_along(&mut v, dir, allowed);
    }
    // World to body.
    BodyVelocity::new(
        c * v[0] + s * v[1],
        -s * v[0] + c * v[1],
        cmd.yaw_rate_radps,
    )
}

fn normalise(a: [f64; 2]) -> [f64; 2] {
    let n = a[0].hypot(a[1]);
    if n > 1e-12 {
        [a[0] / n, a[1] / n]
    } else {
        [0.0, 0.0]
    }
}

/// Whether the static ray nearest world direction `dir` is at least `stop_m` long.
fn free_towards(dir: [f64; 2], s: f64, c: f64, rays: &[f32], stop_m: f64) -> bool {
    if rays.is_empty() {
        return true;
    }
    // World to body, then the ray index.
    let body = [c * dir[0] + s * dir[1], -s * dir[0] + c * dir[1]];
    let angle = body[1].atan2(body[0]).rem_euclid(std::f64::consts::TAU);
    let k = ((angle / std::f64::consts::TAU * rays.len() as f64).round() as usize) % rays.len();
    let n = rays.len();
    // The ray and its two neighbours must all be clear.
    [k + n - 1, k, k + 1]
        .iter()
        .all(|&i| f64::from(rays[i % n]) >= stop_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OPEN: [f32; 36] = [6.0; 36];

    #[test]
    fn no_neighbours_no_change() {
        let cmd = BodyVelocity::new(0.4, -0.1, 0.2);
        assert_eq!(
            separate(&SeparationConfig::default(), 0.7, cmd, &[], &OPEN),
            cmd
        );
    }

    #[test]
    fn closing_speed_is_capped_and_sliding_past_is_not() {
        let cfg = SeparationConfig::default();
        let ahead = Neighbour {
            rel: [1.3, 0.0],
            outranks_me: false,
        };
        let out = separate(&cfg, 0.0, BodyVelocity::new(0.5, 0.3, 0.0), &[ahead], &OPEN);
        assert!((out.vx_mps - 0.6 * 0.2).abs() < 1e-9, "{out:?}");
        assert!((out.vy_mps - 0.3).abs() < 1e-9, "{out:?}");
        // At the safe distance nothing may close in; moving away is free.
        let close = Neighbour {
            rel: [1.0, 0.0],
            outranks_me: false,
        };
        let out = separate(&cfg, 0.0, BodyVelocity::new(0.5, 0.0, 0.0), &[close], &OPEN);
        assert!(out.vx_mps.abs() < 1e-9, "{out:?}");
        let back = separate(
            &cfg,
            0.0,
            BodyVelocity::new(-0.5, 0.0, 0.0),
            &[close],
            &OPEN,
        );
        assert_eq!(back.vx_mps, -0.5);
    }

    #[test]
    fn two_vehicles_flying_at_each_other_stop_apart() {
        // Two basic-model vehicles (velocity follows the command) on one line, 4 m apart.
        let cfg = SeparationConfig::default();
        let (mut a, mut b) = (0.0f64, 4.0f64);
        let mut least = f64::INFINITY;
        for _ in 0..400 {
            let na = Neighbour {
                rel: [b - a, 0.0],
                outranks_me: false,
            };
            let nb = Neighbour {
                rel: [a - b, 0.0],
                outranks_me: true,
            };
            let va = separate(&cfg, 0.0, BodyVelocity::new(0.5, 0.0, 0.0), &[na], &OPEN);
            let vb = separate(
                &cfg,
                std::f64::consts::PI,
                BodyVelocity::new(0.5, 0.0, 0.0),
                &[nb],
                &OPEN,
            );
            a += va.vx_mps * 0.05;
            b -= vb.vx_mps * 0.05;
            least = least.min(b - a);
        }
        assert!(least >= 0.6, "discs touched: {least}");
    }

    #[test]
    fn an_outranked_vehicle_steps_aside_but_not_into_a_wall() {
        let cfg = SeparationConfig::default();
        let boss = Neighbour {
            rel: [1.2, 0.0],
            outranks_me: true,
        };
        let out = separate(&cfg, 0.0, BodyVelocity::default(), &[boss], &OPEN);
        // Away (-x) and to the right (-y) of the line to it.
        assert!(out.vx_mps < 0.0 && out.vy_mps < 0.0, "{out:?}");
        // A wall close on the right: it steps to the left instead.
        let mut rays = OPEN;
        rays[20..=34].fill(0.4);
        let out = separate(&cfg, 0.0, BodyVelocity::default(), &[boss], &rays);
        assert!(out.vx_mps < 0.0 && out.vy_mps > 0.0, "{out:?}");
    }
}
