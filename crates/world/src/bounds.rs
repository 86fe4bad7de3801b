//! The kinematic lower bounds of SPEC.md: the least time physics allows for a sweep or a mission.

/// Fastest ground speed with body x and y limited separately: sqrt(2) x `v_axis_mps`.
pub fn v_diag_mps(v_axis_mps: f64) -> f64 {
    std::f64::consts::SQRT_2 * v_axis_mps
}

/// Least time to sweep `area_m2` with view radius `view_radius_m`: A / (2 r v_diag), seconds.
pub fn sweep_bound_s(area_m2: f64, view_radius_m: f64, v_axis_mps: f64) -> f64 {
    area_m2 / (2.0 * view_radius_m * v_diag_mps(v_axis_mps))
}
