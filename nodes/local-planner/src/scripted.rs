//! The classical local planner: nearest-unexplored-sector search and bearing-following transit,
//! both with braking-distance hazard avoidance. It reads only the observation vector (and the
//! setpoint in force), the same information a learned policy gets, so it is a fair baseline.
//!
//! Hazard avoidance: for every hazard ray i (body angle 10 i degrees, distance h_i) the desired
//! velocity's component along the ray is limited to `sqrt(2 a (h_i - d_safe))`, the speed from
//! which the vehicle can still brake before it comes within `d_safe` of the surface; inside
//! `d_safe` the component is pushed negative (repulsion). What remains of the velocity slides
//! along walls and around obstacles.

use scoutflow_msg::{BodyVelocity, HAZARD_RAYS, LocalAction, SECTORS};
use scoutflow_vehicle::Limits;

use crate::{LocalPolicy, toward};

/// Tuning of the hazard avoidance, shared by search and transit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoidanceParams {
    /// Distance from the vehicle centre to a surface that must not be crossed, metres
    /// (body radius plus margin for lag and pose noise).
    pub d_safe_m: f64,
    /// Deceleration assumed for braking, m/s^2.
    pub brake_mps2: f64,
    /// Repulsion gain inside `d_safe_m`, (m/s) per metre.
    pub repulsion_gain: f64,
}

impl Default for AvoidanceParams {
    fn default() -> Self {
        Self {
            d_safe_m: 0.6,
            brake_mps2: 0.35,
            repulsion_gain: 1.5,
        }
    }
}

/// The body-frame unit vector of hazard ray `i`.
fn ray_dir(i: usize) -> [f64; 2] {
    let a = (i as f64 * 360.0 / HAZARD_RAYS as f64).to_radians();
    [a.cos(), a.sin()]
}

/// Limits `v` (body frame, m/s) so that no hazard ray is approached faster than it can brake.
pub fn avoid(v: [f64; 2], hazards: &[f32], p: &AvoidanceParams) -> [f64; 2] {
    let mut v = v;
    // Closest hazards first, so the tightest limit is applied before the looser ones.
    let mut order: Vec<usize> = (0..hazards.len()).collect();
    order.sort_by(|&a, &b| hazards[a].total_cmp(&hazards[b]).then(a.cmp(&b)));
    for i in order {
        let h = f64::from(hazards[i]);
        if !h.is_finite() {
            continue;
        }
        let u = ray_dir(i);
        let along = v[0] * u[0] + v[1] * u[1];
        let allowed = if h > p.d_safe_m {
            (2.0 * p.brake_mps2 * (h - p.d_safe_m)).sqrt()
        } else {
            -p.repulsion_gain * (p.d_safe_m - h)
        };
        if along > allowed {
            let cut = along - allowed;
            v = [v[0] - cut * u[0], v[1] - cut * u[1]];
        }
    }
    v
}

/// The fastest velocity in direction `angle_rad` (body frame) within the per-axis limit.
fn full_speed(angle_rad: f64, max_axis_mps: f64) -> [f64; 2] {
    let (s, c) = angle_rad.sin_cos();
    let scale = max_axis_mps / c.abs().max(s.abs()).max(1e-9);
    [c * scale, s * scale]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// Search: fly toward the sector whose nearest unexplored cell is closest, preferring to keep
/// the current direction and directions that the hazards leave open; yaw held still.
#[derive(Debug, Clone)]
pub struct ScriptedSearch {
    limits: Limits,
    avoidance: AvoidanceParams,
    current: Option<usize>,
}

impl ScriptedSearch {
    /// The planner with default tuning.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            avoidance: AvoidanceParams::default(),
            current: None,
        }
    }

    /// The sector chosen last (`None` before the first step or after a reset).
    pub fn current_sector(&self) -> Option<usize> {
        self.current
    }

    fn score(&self, k: usize, dist: f64, hazards: &[f32]) -> f64 {
        let angle = (k as f64 * 45.0).to_radians();
        let raw = full_speed(angle, self.limits.max_vel_xy_mps);
        let free = norm(avoid(raw, hazards, &self.avoidance)) / norm(raw);
        let turn = match self.current {
            Some(c) => {
                let d = (k as f64 - c as f64) * 45.0;
                1.0 - d.to_radians().cos()
            }
            None => 0.0,
        };
        dist + 1.5 * turn + 4.0 * (1.0 - free)
    }
}

impl LocalPolicy for ScriptedSearch {
    fn name(&self) -> String {
        "scripted-search".to_string()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let hazards = &obs[..HAZARD_RAYS.min(obs.len())];
        let sectors = obs.get(HAZARD_RAYS..HAZARD_RAYS + SECTORS).unwrap_or(&[]);
        // Empty sectors carry the room diagonal, the largest value any sector can hold.
        let empty = sectors.iter().copied().fold(f32::MIN, f32::max);
        let candidates: Vec<usize> = (0..sectors.len())
            .filter(|&k| sectors[k].is_finite() && sectors[k] < empty - 1e-4)
            .collect();
        let pick = if candidates.is_empty() {
            // One value everywhere: either nothing is left or every sector is equally near.
            (0..sectors.len()).find(|&k| sectors[k].is_finite() && f64::from(sectors[k]) < 1.0)
        } else {
            let best = candidates.iter().copied().min_by(|&a, &b| {
                let sa = self.score(a, f64::from(sectors[a]), hazards);
                let sb = self.score(b, f64::from(sectors[b]), hazards);
                sa.total_cmp(&sb).then(a.cmp(&b))
            });
            // Hysteresis: keep the current sector unless another is clearly better.
            match (self.current, best) {
                (Some(c), Some(b)) if c != b && candidates.contains(&c) => {
                    let sc = self.score(c, f64::from(sectors[c]), hazards);
                    let sb = self.score(b, f64::from(sectors[b]), hazards);
                    if sb + 0.4 < sc { Some(b) } else { Some(c) }
                }
                (_, b) => b,
            }
        };
        self.current = pick;
        let target = match pick {
            Some(k) => {
                let raw = full_speed((k as f64 * 45.0).to_radians(), self.limits.max_vel_xy_mps);
                let v = avoid(raw, hazards, &self.avoidance);
                BodyVelocity::new(v[0], v[1], 0.0)
            }
            None => {
                let v = avoid([0.0, 0.0], hazards, &self.avoidance);
                BodyVelocity::new(v[0], v[1], 0.0)
            }
        };
        toward(setpoint, &self.limits.clamp(target))
    }

    fn reset(&mut self) {
        self.current = None;
    }
}

/// Transit: fly along the bearing to the nearest remaining transit cell, avoiding hazards.
#[derive(Debug, Clone)]
pub struct ScriptedTransit {
    limits: Limits,
    avoidance: AvoidanceParams,
}

impl ScriptedTransit {
    /// The planner with default tuning.
    pub fn new(limits: Limits) -> Self {
        // Transit paths keep only body radius plus margin from hazards: allow closer passes.
        let avoidance = AvoidanceParams {
            d_safe_m: 0.5,
            ..AvoidanceParams::default()
        };
        Self { limits, avoidance }
    }
}

/// Index of the bearing in the transit observation.
const BEARING: usize = HAZARD_RAYS + SECTORS;

impl LocalPolicy for ScriptedTransit {
    fn name(&self) -> String {
        "scripted-transit".to_string()
    }

    fn act(&mut self, obs: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        let hazards = &obs[..HAZARD_RAYS.min(obs.len())];
        let bearing = obs.get(BEARING).copied().unwrap_or(0.0);
        let bearing = if bearing.is_finite() {
            f64::from(bearing)
        } else {
            0.0
        };
        let raw = full_speed(bearing, self.limits.max_vel_xy_mps);
        // Slow down for sharp turns: the nearest cell behind us means we overshot a corner.
        let slow = if bearing.abs() > std::f64::consts::FRAC_PI_2 {
            0.5
        } else {
            1.0
        };
        let v = avoid([raw[0] * slow, raw[1] * slow], hazards, &self.avoidance);
        toward(
            setpoint,
            &self.limits.clamp(BodyVelocity::new(v[0], v[1], 0.0)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs_with(hazard_m: f32, sectors: [f32; 8]) -> Vec<f32> {
        let mut o = vec![hazard_m; HAZARD_RAYS];
        o.extend_from_slice(&sectors);
        o.extend_from_slice(&[0.0; 3]);
        o
    }

    #[test]
    fn avoidance_stops_short_of_a_wall_ahead() {
        let p = AvoidanceParams::default();
        let mut h = vec![6.0f32; HAZARD_RAYS];
        h[0] = p.d_safe_m as f32; // wall straight ahead at the safe distance
        let v = avoid([0.5, 0.0], &h, &p);
        // (The f32 ray rounds the safe distance up by ~2e-8 m, which allows ~1e-4 m/s.)
        assert!(v[0].abs() < 1e-3, "no speed toward the wall: {v:?}");
        // Sideways motion is kept (slides along the wall).
        let v = avoid([0.5, 0.5], &h, &p);
        assert!(v[0].abs() < 1e-3 && (v[1] - 0.5).abs() < 1e-9);
        // Inside the safe distance it is pushed away.
        h[0] = 0.4;
        assert!(avoid([0.0, 0.0], &h, &p)[0] < 0.0);
    }

    #[test]
    fn search_heads_for_the_nearest_sector() {
        let mut s = ScriptedSearch::new(Limits::default());
        let d = 14.142f32;
        let obs = obs_with(6.0, [d, d, 3.0, d, d, d, d, 5.0]); // sector 2 (left) is nearest
        let a = s.act(&obs, &BodyVelocity::default());
        assert_eq!(s.current_sector(), Some(2));
        assert!(a.dvy_mps > 0.2 && a.dvx_mps.abs() < 1e-6, "{a:?}");
    }

    #[test]
    fn search_hovers_when_nothing_is_left() {
        let mut s = ScriptedSearch::new(Limits::default());
        let obs = obs_with(6.0, [14.142; 8]);
        let a = s.act(&obs, &BodyVelocity::new(0.1, 0.0, 0.0));
        assert_eq!(s.current_sector(), None);
        assert!(a.dvx_mps < 0.0);
    }

    #[test]
    fn transit_follows_the_bearing() {
        let mut t = ScriptedTransit::new(Limits::default());
        let mut obs = obs_with(2.5, [14.0; 8]);
        obs.insert(BEARING, std::f32::consts::FRAC_PI_2); // cell to the left
        assert_eq!(obs.len(), 48);
        let a = t.act(&obs, &BodyVelocity::default());
        assert!(a.dvy_mps > 0.2 && a.dvx_mps.abs() < 1e-3, "{a:?}");
    }
}
