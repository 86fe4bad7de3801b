//! The kinematic lower bounds of SPEC.md: the least time physics allows for a sweep or a mission.

/// Fastest ground speed with body x and y limited separately: sqrt(2) x `v_axis_mps`.
pub fn v_diag_mps(v_axis_mps: f64) -> f64 {
    std::f64::consts::SQRT_2 * v_axis_mps
}

/// Least time to sweep `area_m2` with view radius `view_radius_m`: A / (2 r v_diag), seconds.
pub fn sweep_bound_s(area_m2: f64, view_radius_m: f64, v_axis_mps: f64) -> f64 {
    area_m2 / (2.0 * view_radius_m * v_diag_mps(v_axis_mps))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_speed_and_sweep_bound() {
        assert!((v_diag_mps(0.5) - 0.5 * std::f64::consts::SQRT_2).abs() < 1e-12);
        // 100 m^2, r = 1 m, v_diag = 0.7071 m/s: 100 / 1.41421 = 70.71 s.
        assert!((sweep_bound_s(100.0, 1.0, 0.5) - 70.710_678_118_654_76).abs() < 1e-9);
        // A 0.5 m view radius doubles it.
        assert!((sweep_bound_s(100.0, 0.5, 0.5) - 2.0 * 70.710_678_118_654_76).abs() < 1e-9);
    }
}
