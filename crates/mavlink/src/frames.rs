//! Frame conversions between Scoutflow and MAVLink/PX4.
//!
//! Scoutflow (SPEC.md): the world frame is planar with yaw counter-clockwise from world +x, which
//! this crate reads as ENU (x east, y north, z up); the body frame is FLU (x forward, y left,
//! z up), and a yaw rate is counter-clockwise positive.
//!
//! MAVLink/PX4: the local frame is NED (x north, y east, z down), yaw is clockwise from north;
//! a body velocity is in the heading-aligned FRD frame (x forward, y right, z down), which the
//! setpoints turn into north and east with the vehicle's heading (they are sent in
//! `MAV_FRAME_LOCAL_NED`, where PX4 also reads the height target), and a yaw rate is clockwise
//! positive seen from above.
//!
//! So, for a body velocity: forward stays, left = -right, up = -down, yaw rate flips sign. For a
//! pose: east = y_ned, north = x_ned, yaw_enu = pi/2 - yaw_ned. The autopilot's local origin is
//! wherever its estimator started; [`WorldAnchor`] says where that frame lies in the map.

use scoutflow_msg::{BodyVelocity, Pose2, wrap_angle};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// A velocity in the heading-aligned FRD body frame (what `MAV_FRAME_BODY_NED` would carry).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyNedVelocity {
    /// Forward speed (body x), metres per second.
    pub forward_mps: f64,
    /// Rightward speed (body y, FRD), metres per second.
    pub right_mps: f64,
    /// Downward speed (z, NED), metres per second.
    pub down_mps: f64,
    /// Yaw rate, clockwise seen from above, radians per second.
    pub yaw_rate_cw_radps: f64,
}

/// A Scoutflow body velocity (FLU) and vertical speed (up) as a MAVLink body-frame setpoint.
pub fn body_ned_from_flu(vel_in_body: BodyVelocity, up_mps: f64) -> BodyNedVelocity {
    BodyNedVelocity {
        forward_mps: vel_in_body.vx_mps,
        right_mps: -vel_in_body.vy_mps,
        down_mps: -up_mps,
        yaw_rate_cw_radps: -vel_in_body.yaw_rate_radps,
    }
}

/// A MAVLink body-frame setpoint as a Scoutflow body velocity (FLU) and vertical speed (up).
pub fn flu_from_body_ned(v: BodyNedVelocity) -> (BodyVelocity, f64) {
    (
        BodyVelocity::new(v.forward_mps, -v.right_mps, -v.yaw_rate_cw_radps),
        -v.down_mps,
    )
}

/// The vehicle's state in the autopilot's local NED frame: LOCAL_POSITION_NED with the yaw and
/// yaw rate of ATTITUDE.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NedState {
    /// Position north, metres.
    pub north_m: f64,
    /// Position east, metres.
    pub east_m: f64,
    /// Position down, metres (negative when above the origin).
    pub down_m: f64,
    /// Velocity north, metres per second.
    pub v_north_mps: f64,
    /// Velocity east, metres per second.
    pub v_east_mps: f64,
    /// Velocity down, metres per second.
    pub v_down_mps: f64,
    /// Heading, radians clockwise from north (ATTITUDE.yaw).
    pub yaw_ned_rad: f64,
    /// Body yaw rate, clockwise positive, radians per second (ATTITUDE.yawspeed).
    pub yaw_rate_cw_radps: f64,
}

impl NedState {
    /// The vehicle's planar pose in the local frame read as ENU (x east, y north, yaw
    /// counter-clockwise from east).
    pub fn local_enu_pose(&self) -> Pose2 {
        Pose2::new(
            self.east_m,
            self.north_m,
            wrap_angle(FRAC_PI_2 - self.yaw_ned_rad),
        )
    }

    /// The velocity in Scoutflow's body frame (x forward, y left) with the counter-clockwise
    /// yaw rate. Independent of where the local frame lies in the world.
    pub fn vel_in_body(&self) -> BodyVelocity {
        let pose = self.local_enu_pose();
        let [vx, vy] = pose.rotate_to_body([self.v_east_mps, self.v_north_mps]);
        BodyVelocity::new(vx, vy, -self.yaw_rate_cw_radps)
    }

    /// Height above the local origin, metres.
    pub fn altitude_m(&self) -> f64 {
        -self.down_m
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        [
            self.north_m,
            self.east_m,
            self.down_m,
            self.v_north_mps,
            self.v_east_mps,
            self.v_down_mps,
            self.yaw_ned_rad,
            self.yaw_rate_cw_radps,
        ]
        .iter()
        .all(|x| x.is_finite())
    }
}

/// Where the autopilot's local frame lies in Scoutflow's world (map) frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum WorldAnchor {
    /// The local frame's origin is at this world position and its east axis points along this
    /// world yaw (`world_from_local`); `Pose2::default()` makes local ENU the world frame.
    LocalFrameAt(Pose2),
    /// The first pose the autopilot reports is this world pose (the vehicle stands on the map's
    /// start pose when the link opens).
    FirstPose(Pose2),
}

impl Default for WorldAnchor {
    fn default() -> Self {
        Self::LocalFrameAt(Pose2::default())
    }
}

impl WorldAnchor {
    /// The `world_from_local` transform, given the first local ENU pose reported.
    pub fn resolve(&self, first_local: Pose2) -> Pose2 {
        match *self {
            Self::LocalFrameAt(p) => p,
            Self::FirstPose(world) => {
                let yaw = wrap_angle(world.yaw_rad - first_local.yaw_rad);
                let rot = Pose2::new(0.0, 0.0, yaw);
                let [dx, dy] = rot.rotate_to_world(first_local.position());
                Pose2::new(world.x_m - dx, world.y_m - dy, yaw)
            }
        }
    }
}

/// A local ENU pose in the world frame, through `world_from_local`.
pub fn world_pose(world_from_local: Pose2, local: Pose2) -> Pose2 {
    let [dx, dy] = world_from_local.rotate_to_world(local.position());
    Pose2::new(
        world_from_local.x_m + dx,
        world_from_local.y_m + dy,
        wrap_angle(world_from_local.yaw_rad + local.yaw_rad),
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use std::f64::consts::PI;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn body_setpoint_forward_left_ccw_up_become_forward_minus_right_cw_minus_down() {
        // Forward 0.3, left 0.2, turning left (counter-clockwise) 0.4, climbing 0.1:
        // FRD/NED says forward 0.3, right -0.2, down -0.1, clockwise -0.4.
        let v = body_ned_from_flu(BodyVelocity::new(0.3, 0.2, 0.4), 0.1);
        assert_eq!(
            v,
            BodyNedVelocity {
                forward_mps: 0.3,
                right_mps: -0.2,
                down_mps: -0.1,
                yaw_rate_cw_radps: -0.4,
            }
        );
        assert_eq!(
            flu_from_body_ned(v),
            (BodyVelocity::new(0.3, 0.2, 0.4), 0.1)
        );
    }

    #[test]
    fn a_vehicle_facing_north_faces_world_plus_y() {
        // NED yaw 0 = north; in ENU north is +y, i.e. yaw pi/2 counter-clockwise from east.
        let s = NedState {
            north_m: 5.0,
            east_m: -3.0,
            down_m: -1.5,
            ..NedState::default()
        };
        let p = s.local_enu_pose();
        assert!(close(p.x_m, -3.0) && close(p.y_m, 5.0) && close(p.yaw_rad, FRAC_PI_2));
        assert!(close(s.altitude_m(), 1.5));
        // Facing east (NED yaw +pi/2, clockwise from north) is ENU yaw 0.
        let east = NedState {
            yaw_ned_rad: FRAC_PI_2,
            ..NedState::default()
        };
        assert!(close(east.local_enu_pose().yaw_rad, 0.0));
        // Facing west (NED -pi/2) is ENU pi.
        let west = NedState {
            yaw_ned_rad: -FRAC_PI_2,
            ..NedState::default()
        };
        assert!(close(west.local_enu_pose().yaw_rad.abs(), PI));
    }

    #[test]
    fn ned_velocity_reads_back_as_the_body_velocity_it_came_from() {
        // Heading north-east (NED yaw pi/4) and flying forward at 1 m/s: NED velocity
        // (north, east) = (0.707, 0.707); in the body: forward 1, left 0. Turning right
        // (clockwise) at 0.2 rad/s reads as -0.2 counter-clockwise.
        let h = 0.5_f64.sqrt();
        let s = NedState {
            v_north_mps: h,
            v_east_mps: h,
            yaw_ned_rad: PI / 4.0,
            yaw_rate_cw_radps: 0.2,
            ..NedState::default()
        };
        let v = s.vel_in_body();
        assert!(close(v.vx_mps, 1.0) && close(v.vy_mps, 0.0) && close(v.yaw_rate_radps, -0.2));
        // Same heading, flying east only: forward h, and to the right, so left -h.
        let s = NedState {
            v_north_mps: 0.0,
            v_east_mps: 1.0,
            ..s
        };
        let v = s.vel_in_body();
        assert!(close(v.vx_mps, h) && close(v.vy_mps, -h), "{v:?}");
    }

    #[test]
    fn the_body_setpoint_px4_flies_moves_the_vehicle_where_scoutflow_expects() {
        // PX4 rotates a BODY_NED velocity into NED with the heading: n = c f - s r,
        // e = s f + c r. Scoutflow's own rotation of the FLU velocity must agree.
        for yaw_ned in [0.0, 0.3, 1.2, -2.0, 3.0] {
            for v in [
                BodyVelocity::new(0.5, 0.0, 0.0),
                BodyVelocity::new(0.0, 0.5, 0.0),
                BodyVelocity::new(-0.2, -0.4, 0.0),
            ] {
                let b = body_ned_from_flu(v, 0.0);
                let (s, c) = f64::sin_cos(yaw_ned);
                let n = c * b.forward_mps - s * b.right_mps;
                let e = s * b.forward_mps + c * b.right_mps;
                let state = NedState {
                    yaw_ned_rad: yaw_ned,
                    ..NedState::default()
                };
                let [wx, wy] = state.local_enu_pose().rotate_to_world([v.vx_mps, v.vy_mps]);
                assert!(close(wx, e) && close(wy, n), "yaw {yaw_ned} {v:?}");
            }
        }
    }

    #[test]
    fn anchors_place_the_local_frame_in_the_world() {
        let local = Pose2::new(2.0, 1.0, 0.3);
        let identity = WorldAnchor::default().resolve(local);
        assert_eq!(world_pose(identity, local), local);
        // Local frame turned by 90 degrees and moved to (10, 20).
        let at = WorldAnchor::LocalFrameAt(Pose2::new(10.0, 20.0, FRAC_PI_2)).resolve(local);
        let w = world_pose(at, local);
        assert!(close(w.x_m, 9.0) && close(w.y_m, 22.0) && close(w.yaw_rad, 0.3 + FRAC_PI_2));
        // The first pose becomes the map's start pose, and later motion follows rigidly.
        let start = Pose2::new(1.0, 2.0, -0.5);
        let t = WorldAnchor::FirstPose(start).resolve(local);
        let w0 = world_pose(t, local);
        assert!(close(w0.x_m, 1.0) && close(w0.y_m, 2.0) && close(w0.yaw_rad, -0.5));
        // One metre forward in the local frame is one metre forward in the world.
        let moved = Pose2::new(2.0 + 0.3_f64.cos(), 1.0 + 0.3_f64.sin(), 0.3);
        let w1 = world_pose(t, moved);
        assert!(close(w1.x_m, 1.0 + (-0.5_f64).cos()) && close(w1.y_m, 2.0 + (-0.5_f64).sin()));
    }

    #[test]
    fn anchors_read_from_yaml_like_config() {
        let a: WorldAnchor =
            serde_json::from_str(r#"{"first_pose": {"x_m": 1.0, "y_m": 2.0, "yaw_rad": 0.0}}"#)
                .unwrap();
        assert_eq!(a, WorldAnchor::FirstPose(Pose2::new(1.0, 2.0, 0.0)));
        assert!(serde_json::from_str::<WorldAnchor>(r#"{"somewhere": {}}"#).is_err());
    }
}
