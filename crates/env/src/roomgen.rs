//! Rooms for the search env, generated per reset from the seed and validated like map files.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use scoutflow_map::{Map, MapSpec, ObstacleSpec, RoomKind, ShapeSpec, Vec2};
use scoutflow_msg::Pose2;
use scoutflow_world::World;

use crate::{EnvError, RoomGen, SearchConfig};

/// How far a generated start pose keeps from every wall and obstacle surface, metres.
pub const START_CLEARANCE_M: f64 = 0.6;
/// Free ring between a generated obstacle and the room's walls, metres.
pub const FREE_RING_M: f64 = 1.0;
/// Smallest and largest generated room side, metres.
pub const ROOM_SIDE_RANGE_M: (f64, f64) = (4.0, 10.0);
/// Tries to find a clear start pose before giving up.
const START_TRIES: usize = 10_000;

fn grid_side(rng: &mut ChaCha8Rng) -> f64 {
    // 4.0, 4.5, ..., 10.0: 13 values on the 0.5 m grid.
    let steps = ((ROOM_SIDE_RANGE_M.1 - ROOM_SIDE_RANGE_M.0) / 0.5).round() as u32;
    ROOM_SIDE_RANGE_M.0 + 0.5 * f64::from(rng.random_range(0..=steps))
}

fn random_obstacle(rng: &mut ChaCha8Rng, w: f64, h: f64) -> ShapeSpec {
    // The obstacle fits in a disc of radius `r_max` whose centre keeps the free ring.
    let r_max = (0.5 * w.min(h) - FREE_RING_M).min(1.5);
    let r_bound = rng.random_range(0.35..=r_max.max(0.35));
    let cx = rng.random_range(FREE_RING_M + r_bound..=w - FREE_RING_M - r_bound);
    let cy = rng.random_range(FREE_RING_M + r_bound..=h - FREE_RING_M - r_bound);
    if rng.random_bool(0.5) {
        // A box whose half diagonal is r_bound, of random aspect and yaw.
        let angle = rng.random_range(0.3..=(std::f64::consts::FRAC_PI_2 - 0.3));
        let size = [2.0 * r_bound * angle.cos(), 2.0 * r_bound * angle.sin()];
        ShapeSpec::Box {
            center: [cx, cy],
            size,
            yaw_rad: rng.random_range(0.0..std::f64::consts::PI),
        }
    } else {
        // A convex polygon: 3 to 7 points on the circle of radius r_bound at jittered, evenly
        // spread angles (points on a circle in angular order are convex).
        let k = rng.random_range(3..=7usize);
        let phase = rng.random_range(0.0..std::f64::consts::TAU);
        let gap = std::f64::consts::TAU / k as f64;
        let points = (0..k)
            .map(|i| {
                let a = phase + gap * (i as f64 + rng.random_range(-0.3..=0.3));
                [cx + r_bound * a.cos(), cy + r_bound * a.sin()]
            })
            .collect();
        ShapeSpec::Polygon { points }
    }
}

/// A room for the search env: its validated map (one room at [0, 0]..[w, h], the start pose is
/// a placeholder) and its kind.
pub fn generate_room(rng: &mut ChaCha8Rng, cfg: &SearchConfig) -> Result<Map, EnvError> {
    let (w, h) = if cfg.random_size {
        (grid_side(rng), grid_side(rng))
    } else {
        (10.0, 10.0)
    };
    let one = match cfg.room_gen {
        RoomGen::Empty => false,
        RoomGen::OneObstacle => true,
        RoomGen::General => rng.random_bool(0.5),
    };
    let mut obstacles = Vec::new();
    if one {
        let shape = if cfg.random_shapes {
            random_obstacle(rng, w, h)
        } else {
            ShapeSpec::Box {
                center: [0.5 * w, 0.5 * h],
                size: [2.0, 2.0],
                yaw_rad: 0.0,
            }
        };
        obstacles.push(ObstacleSpec {
            id: "obstacle".into(),
            shape,
        });
    }
    let kind = if one {
        RoomKind::OneObstacle
    } else {
        RoomKind::Empty
    };
    // A corner placeholder start: clear of the walls and, by the free ring, of the obstacle.
    let spec = MapSpec::single_room(
        format!("generated-{w}x{h}"),
        [w, h],
        kind,
        obstacles,
        [0.5, 0.5],
    );
    Map::from_spec(spec, "generated room").map_err(|e| EnvError::Map(e.to_string()))
}

/// A pose drawn uniformly in room `room` (yaw uniform) at least [`START_CLEARANCE_M`] from every
/// wall and obstacle.
pub fn sample_start(rng: &mut ChaCha8Rng, world: &World, room: usize) -> Result<Pose2, EnvError> {
    let r = world
        .map()
        .rooms
        .get(room)
        .ok_or_else(|| EnvError::NoEpisode(format!("room {room} does not exist")))?;
    let c = START_CLEARANCE_M;
    let (lo, hi): (Vec2, Vec2) = ([r.min[0] + c, r.min[1] + c], [r.max[0] - c, r.max[1] - c]);
    if lo[0] >= hi[0] || lo[1] >= hi[1] {
        return Err(EnvError::NoEpisode(format!("room {} is too small", r.id)));
    }
    for _ in 0..START_TRIES {
        let p = [
            rng.random_range(lo[0]..hi[0]),
            rng.random_range(lo[1]..hi[1]),
        ];
        let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        if world.clearance_m(p) >= c {
            return Ok(Pose2::new(p[0], p[1], yaw));
        }
    }
    Err(EnvError::NoEpisode(format!(
        "no point of room {} is {c} m clear of hazards",
        r.id
    )))
}
