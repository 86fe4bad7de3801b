//! Position integration shared by the `basic` and `approximate` models (SPEC.md: the mean of the
//! old and new velocity over the step).

use scoutflow_msg::{BodyVelocity, Pose2, wrap_angle};

/// Advances a pose over one step of `dt_s` seconds in which the body velocity changes linearly
/// from `vel_old` to `vel_new` (the paper's "linear change of velocity over this time period").
///
/// The yaw advances by the mean yaw rate times `dt_s`; the displacement is the mean body
/// velocity times `dt_s`, rotated into the world frame at the mid-step yaw (a second-order
/// accurate rule for a turning vehicle). The returned yaw is wrapped into [-pi, pi].
pub fn integrate_pose(
    pose: &Pose2,
    vel_old: BodyVelocity,
    vel_new: BodyVelocity,
    dt_s: f64,
) -> Pose2 {
    let mean_vx = 0.5 * (vel_old.vx_mps + vel_new.vx_mps);
    let mean_vy = 0.5 * (vel_old.vy_mps + vel_new.vy_mps);
    let mean_rate = 0.5 * (vel_old.yaw_rate_radps + vel_new.yaw_rate_radps);
    let dyaw = mean_rate * dt_s;
    let mid = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad + 0.5 * dyaw);
    let d_in_world = mid.rotate_to_world([mean_vx * dt_s, mean_vy * dt_s]);
    Pose2::new(
        pose.x_m + d_in_world[0],
        pose.y_m + d_in_world[1],
        wrap_angle(pose.yaw_rad + dyaw),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn mean_velocity_straight_line() {
        // 0 -> 0.5 m/s forward over 0.1 s: mean 0.25 m/s, 0.025 m.
        let p = integrate_pose(
            &Pose2::new(1.0, 2.0, 0.0),
            BodyVelocity::new(0.0, 0.0, 0.0),
            BodyVelocity::new(0.5, 0.0, 0.0),
            0.1,
        );
        assert!(
            (p.x_m - 1.025).abs() < 1e-12 && (p.y_m - 2.0).abs() < 1e-12,
            "{p:?}"
        );
        assert_eq!(p.yaw_rad, 0.0);
    }

    #[test]
    fn body_velocity_rotates_into_world_at_yaw_90_deg() {
        // Facing +y, forward 0.4 m/s and left 0.2 m/s for 0.1 s: world (-0.02, +0.04).
        let v = BodyVelocity::new(0.4, 0.2, 0.0);
        let p = integrate_pose(&Pose2::new(0.0, 0.0, FRAC_PI_2), v, v, 0.1);
        assert!((p.x_m + 0.02).abs() < 1e-12, "{p:?}");
        assert!((p.y_m - 0.04).abs() < 1e-12, "{p:?}");
        assert!((p.yaw_rad - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn yaw_uses_mean_rate_and_mid_step_heading() {
        // Yaw rate 0 -> 0.5 rad/s: mean 0.25, yaw +0.025 rad; forward 1 m/s at mid yaw 0.0125.
        let p = integrate_pose(
            &Pose2::default(),
            BodyVelocity::new(1.0, 0.0, 0.0),
            BodyVelocity::new(1.0, 0.0, 0.5),
            0.1,
        );
        assert!((p.yaw_rad - 0.025).abs() < 1e-12);
        assert!((p.x_m - 0.1 * 0.0125f64.cos()).abs() < 1e-12);
        assert!((p.y_m - 0.1 * 0.0125f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn yaw_wraps() {
        let v = BodyVelocity::new(0.0, 0.0, 0.5);
        let p = integrate_pose(&Pose2::new(0.0, 0.0, 3.12), v, v, 0.1);
        assert!(
            (p.yaw_rad - (3.17 - std::f64::consts::TAU)).abs() < 1e-12,
            "{p:?}"
        );
    }
}
