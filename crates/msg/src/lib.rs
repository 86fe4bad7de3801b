//! The messages that flow between Scoutflow's operators, in one home.
//!
//! Every on-board message is a fixed-size `#[repr(C)]` `Copy` struct, so that the dataflow issue
//! can send it over iceoryx2 shared memory unchanged; off-board messages (postcard over Zenoh)
//! join them here when that transport lands. Names carry units and frames (SPEC.md): `_m`,
//! `_rad`, `_mps`, `_radps`, `in_body`, `in_world`.

use serde::{Deserialize, Serialize};

/// Number of hazard rays in both observation vectors (body angles 0, 10, ..., 350 degrees).
pub const HAZARD_RAYS: usize = 36;
/// Number of exploration sectors (45 degrees each, centred on body angle 45 k degrees).
pub const SECTORS: usize = 8;
/// Length of the search observation vector (SPEC.md: 36 hazards, 8 sectors, 3 velocities).
pub const SEARCH_OBS_LEN: usize = 47;
/// Length of the transit observation vector (36 hazards, 8 sectors, 1 bearing, 3 velocities).
pub const TRANSIT_OBS_LEN: usize = 48;

/// A planar pose in the world frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// Position x, metres.
    pub x_m: f64,
    /// Position y, metres.
    pub y_m: f64,
    /// Heading, radians counter-clockwise from +x.
    pub yaw_rad: f64,
}

impl Pose2 {
    /// A pose from its parts.
    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    /// The position as `[x, y]`, metres.
    pub fn position(&self) -> [f64; 2] {
        [self.x_m, self.y_m]
    }

    /// Rotates a body-frame vector into the world frame (`world_from_body` rotation only).
    pub fn rotate_to_world(&self, v_in_body: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [
            c * v_in_body[0] - s * v_in_body[1],
            s * v_in_body[0] + c * v_in_body[1],
        ]
    }

    /// Rotates a world-frame vector into the body frame (`body_from_world` rotation only).
    pub fn rotate_to_body(&self, v_in_world: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [
            c * v_in_world[0] + s * v_in_world[1],
            -s * v_in_world[0] + c * v_in_world[1],
        ]
    }
}

/// A velocity in the body frame (x forward, y left) with the yaw rate: what the vehicle measures
/// and what the local planner commands.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BodyVelocity {
    /// Forward speed, metres per second.
    pub vx_mps: f64,
    /// Leftward speed, metres per second.
    pub vy_mps: f64,
    /// Yaw rate, radians per second, counter-clockwise positive.
    pub yaw_rate_radps: f64,
}

impl BodyVelocity {
    /// A velocity from its parts.
    pub const fn new(vx_mps: f64, vy_mps: f64, yaw_rate_radps: f64) -> Self {
        Self {
            vx_mps,
            vy_mps,
            yaw_rate_radps,
        }
    }

    /// The three components as an array `[vx, vy, yaw_rate]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.vx_mps, self.vy_mps, self.yaw_rate_radps]
    }

    /// From an array `[vx, vy, yaw_rate]`.
    pub fn from_array(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
}

/// The local planner's action (SPEC.md): three numbers in [-0.25, 0.25] added to the velocity
/// setpoint in body x, body y and yaw rate.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LocalAction {
    /// Change of the body-x setpoint, metres per second.
    pub dvx_mps: f32,
    /// Change of the body-y setpoint, metres per second.
    pub dvy_mps: f32,
    /// Change of the yaw-rate setpoint, radians per second.
    pub dyaw_rate_radps: f32,
}

/// The search observation vector, in SPEC.md's order.
pub type SearchObservation = [f32; SEARCH_OBS_LEN];
/// The transit observation vector, in SPEC.md's order.
pub type TransitObservation = [f32; TRANSIT_OBS_LEN];

/// What the global planner sees (the paper's global observation without the static room map):
/// where the vehicle is and which rooms are searched.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GlobalObservation {
    /// Index of the room the vehicle is in.
    pub location: usize,
    /// For each room, whether it is searched (or, in a swarm, claimed by another vehicle).
    pub searched: Vec<bool>,
}

/// One cell of the map: room index and cell index within the room's grid (row-major, as
/// `World::cells` lists them). Rooms hold at most 20 x 20 cells, so both fit in 16 bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct CellId {
    /// Room index.
    pub room: u16,
    /// Cell index within the room.
    pub cell: u16,
}

/// What one vehicle explored since its last delta (the swarm's shared map is the grow-only union
/// of every vehicle's deltas, so merging them in any order, twice or late gives one map).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MapDelta {
    /// The vehicle that explored the cells.
    pub vehicle: u16,
    /// Its delta counter, from 0 (a gap tells a receiver it missed one and should ask for the
    /// whole map).
    pub seq: u32,
    /// The newly explored cells.
    pub cells: Vec<CellId>,
}

/// A vehicle's claim on a room: "I search this one". Among live claims on one room the least
/// `(stamp_tick, cost_dm, vehicle)` holds it, so every vehicle that has seen the same claims
/// agrees on the holder whatever order they came in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RoomClaim {
    /// Mission tick at which the claim was made.
    pub stamp_tick: u64,
    /// The claimer's transit distance to the room, decimetres (0 for the room it is in).
    pub cost_dm: u32,
    /// The claiming vehicle.
    pub vehicle: u16,
    /// The room claimed.
    pub room: u16,
}

/// Wraps an angle into [-pi, pi].
pub fn wrap_angle(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = a_rad % two_pi;
    if a > std::f64::consts::PI {
        a -= two_pi;
    } else if a < -std::f64::consts::PI {
        a += two_pi;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_are_inverse() {
        let p = Pose2::new(1.0, 2.0, 0.7);
        let v = [0.3, -1.2];
        let back = p.rotate_to_body(p.rotate_to_world(v));
        assert!((back[0] - v[0]).abs() < 1e-12 && (back[1] - v[1]).abs() < 1e-12);
        let q = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let w = q.rotate_to_world([1.0, 0.0]);
        assert!(w[0].abs() < 1e-12 && (w[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..20 {
            let a = wrap_angle(k as f64 * 0.9);
            assert!((-std::f64::consts::PI..=std::f64::consts::PI).contains(&a));
        }
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-9);
    }
}
