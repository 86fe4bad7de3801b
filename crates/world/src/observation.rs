//! The observation vectors of SPEC.md.

use crate::{Exploration, Region, TransitCells, World};
use scoutflow_map::Vec2;
use scoutflow_msg::{
    BodyVelocity, HAZARD_RAYS, Pose2, SECTORS, SearchObservation, TransitObservation,
};

const SECTORS_AT: usize = HAZARD_RAYS;
const AFTER_SECTORS: usize = HAZARD_RAYS + SECTORS;

fn put_velocity(out: &mut [f32], vel: &BodyVelocity) {
    for (o, v) in out.iter_mut().zip(vel.to_array()) {
        *o = v as f32;
    }
}

/// The 47-value search observation of SPEC.md for a vehicle at `pose` (the believed pose)
/// searching room `room`, with measured velocity `vel` and other vehicles at `others_in_world`.
///
/// Layout: 36 hazard distances (body angles 0, 10, ..., 350 degrees, clipped to
/// `search_ray_max_m`), 8 sector distances ([`Exploration::sector_distances`]), then body vx,
/// vy and yaw rate.
pub fn search_observation(
    world: &World,
    exploration: &Exploration,
    room: usize,
    pose: &Pose2,
    vel: &BodyVelocity,
    others_in_world: &[Vec2],
) -> SearchObservation {
    search_observation_in(world, exploration, room, None, pose, vel, others_in_world)
}

/// [`search_observation`] whose sectors see only the unexplored cells in `region` (a swarm
/// vehicle's share of a room it searches with others); `None`: the whole room.
pub fn search_observation_in(
    world: &World,
    exploration: &Exploration,
    room: usize,
    region: Option<&Region>,
    pose: &Pose2,
    vel: &BodyVelocity,
    others_in_world: &[Vec2],
) -> SearchObservation {
    let mut obs = [0.0_f32; scoutflow_msg::SEARCH_OBS_LEN];
    let max_m = world.config().search_ray_max_m;
    world.hazard_rays(pose, others_in_world, max_m, &mut obs[..HAZARD_RAYS]);
    let mut sectors = [0.0_f32; SECTORS];
    match region {
        None => exploration.sector_distances(world, room, pose, &mut sectors),
        Some(region) => exploration.sector_distances_in(world, room, region, pose, &mut sectors),
    }
    obs[SECTORS_AT..AFTER_SECTORS].copy_from_slice(&sectors);
    put_velocity(&mut obs[AFTER_SECTORS..], vel);
    obs
}

/// The 48-value transit observation of SPEC.md.
///
/// Layout: 36 hazard distances clipped to `transit_ray_max_m`, 8 sector distances to the
/// nearest remaining transit cell ([`World::transit_empty_sector_m`] where a sector has none),
/// the bearing in the body frame to the nearest remaining cell in [-pi, pi] (0 when none is
/// left or it lies at the vehicle's position), then body vx, vy and yaw rate.
pub fn transit_observation(
    world: &World,
    transit: &TransitCells,
    pose: &Pose2,
    vel: &BodyVelocity,
    others_in_world: &[Vec2],
) -> TransitObservation {
    let mut obs = [0.0_f32; scoutflow_msg::TRANSIT_OBS_LEN];
    let max_m = world.config().transit_ray_max_m;
    world.hazard_rays(pose, others_in_world, max_m, &mut obs[..HAZARD_RAYS]);
    let mut sectors = [0.0_f32; SECTORS];
    let nearest =
        transit.sector_distances(pose, world.transit_empty_sector_m() as f32, &mut sectors);
    obs[SECTORS_AT..AFTER_SECTORS].copy_from_slice(&sectors);
    let bearing = nearest.map_or(0.0, |p| {
        let b = pose.rotate_to_body([p[0] - pose.x_m, p[1] - pose.y_m]);
        b[1].atan2(b[0])
    });
    obs[AFTER_SECTORS] = bearing as f32;
    put_velocity(&mut obs[AFTER_SECTORS + 1..], vel);
    obs
}
