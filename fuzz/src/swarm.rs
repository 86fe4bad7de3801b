//! The swarm's messages after decoding: what `check_delta`, `check_claim`, `check_pose` and
//! `check_snapshot` let through, and what the shared map does with it.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use scoutflow_transport::swarm::NO_ROOM;
use scoutflow_transport::{
    MAX_DELTA_CELLS, MAX_SNAPSHOT_ROOMS, MapShape, SwarmCell, SwarmClaim, SwarmDelta, SwarmMap,
    SwarmPose, SwarmRejection, check_claim, check_delta, check_pose, check_snapshot,
};

/// Vehicles in the swarm the checks run for (ids 0 to 3).
pub const SWARM_SIZE: u16 = 4;

/// The shape of a map's cells as the swarm checks see it: per room, per cell in
/// `Room::cell_centers` order, whether the cell is explorable.
pub fn shape_of(map: &scoutflow_map::Map) -> MapShape {
    MapShape::new(
        map.rooms
            .iter()
            .map(|r| {
                r.cell_centers()
                    .iter()
                    .map(|c| !map.is_blocked(*c))
                    .collect()
            })
            .collect(),
    )
}

/// The maps the checks run against: two real ones (rooms of 400 cells, obstacles) and a
/// synthetic one with rooms whose cell counts are not multiples of 8 (padding bits), a room of
/// no cells and a room of no explorable cell.
pub fn shapes() -> &'static [MapShape; 3] {
    static SHAPES: OnceLock<[MapShape; 3]> = OnceLock::new();
    SHAPES.get_or_init(|| {
        let real = |text: &str| {
            shape_of(&scoutflow_map::parse_map(text, "map").expect("a repository map loads"))
        };
        [
            real(include_str!("../../maps/case3-four-rooms-obstacles.yaml")),
            real(include_str!("../../maps/case1-one-obstacle.yaml")),
            MapShape::new(vec![
                (0..13).map(|i| i % 3 != 0).collect(),
                vec![true],
                Vec::new(),
                vec![true; 17],
                vec![false; 9],
            ]),
        ]
    })
}

fn check_sender_refusal(e: &SwarmRejection, claimed: u16, key: u32) -> bool {
    match e {
        SwarmRejection::ForgedSender {
            key_vehicle,
            claimed: c,
        } => {
            assert_eq!((*key_vehicle, *c), (key, claimed));
            assert_ne!(
                u32::from(claimed),
                key,
                "refused a sender that matches its key"
            );
            true
        }
        SwarmRejection::NoSuchVehicle {
            vehicle,
            swarm_size,
        } => {
            assert_eq!(*vehicle, claimed);
            assert!(
                *vehicle >= *swarm_size,
                "refused vehicle {vehicle} of {swarm_size}"
            );
            true
        }
        _ => false,
    }
}

/// A delta that passes `check_delta` comes from its key's vehicle, holds at most
/// `MAX_DELTA_CELLS` cells and names only explorable cells inside the map; applied to the
/// shared map it adds exactly its distinct cells, a second time nothing, and the map stays a
/// valid snapshot. A refusal names a real fault of the delta.
pub fn delta(d: &SwarmDelta, key: u32, shape: &MapShape) {
    match check_delta(d, key, shape, SWARM_SIZE) {
        Ok(()) => {
            assert!(d.cells.len() <= MAX_DELTA_CELLS);
            assert_eq!(u32::from(d.vehicle), key);
            assert!(d.vehicle < SWARM_SIZE);
            for c in &d.cells {
                assert!(usize::from(c.room) < shape.rooms(), "{c:?} outside the map");
                assert!(usize::from(c.cell) < shape.cells(usize::from(c.room)));
                assert_eq!(shape.is_explorable(c.room, c.cell), Some(true), "{c:?}");
            }
            let distinct: BTreeSet<SwarmCell> = d.cells.iter().copied().collect();
            let mut map = SwarmMap::empty(shape);
            assert_eq!(map.apply(d), distinct.len());
            assert_eq!(map.count(), distinct.len());
            assert_eq!(map.apply(d), 0, "a repeated delta added cells");
            check_snapshot(&map, shape).expect("a map grown from checked deltas is refused");
            let listed: Vec<(u16, u16)> = map.cells().collect();
            let want: Vec<(u16, u16)> = distinct.iter().map(|c| (c.room, c.cell)).collect();
            assert_eq!(
                listed, want,
                "SwarmMap::cells lists other cells than were applied"
            );
            for c in &distinct {
                assert!(map.contains(c.room, c.cell));
            }
        }
        Err(e) => {
            // Receivers apply only checked deltas; an unchecked one must still do no harm.
            let mut map = SwarmMap::empty(shape);
            assert!(map.apply(d) <= d.cells.len());
            assert_eq!(map.rooms(), shape.rooms());
            if check_sender_refusal(&e, d.vehicle, key) {
                return;
            }
            match e {
                SwarmRejection::TooManyCells { cells } => {
                    assert_eq!(cells, d.cells.len());
                    assert!(cells > MAX_DELTA_CELLS);
                }
                SwarmRejection::CellOutsideMap { room, cell } => {
                    assert!(d.cells.contains(&SwarmCell { room, cell }));
                    assert_eq!(shape.is_explorable(room, cell), None);
                }
                SwarmRejection::NotExplorable { room, cell } => {
                    assert!(d.cells.contains(&SwarmCell { room, cell }));
                    assert_eq!(shape.is_explorable(room, cell), Some(false));
                }
                other => panic!("check_delta refused with {other:?}"),
            }
        }
    }
}

/// A claim that passes `check_claim` comes from its key's vehicle and names a room of the map
/// or `NO_ROOM`.
pub fn claim(c: &SwarmClaim, key: u32, rooms: usize) {
    match check_claim(c, key, rooms, SWARM_SIZE) {
        Ok(()) => {
            assert_eq!(u32::from(c.vehicle), key);
            assert!(c.vehicle < SWARM_SIZE);
            assert!(c.room == NO_ROOM || usize::from(c.room) < rooms);
        }
        Err(e) => {
            if check_sender_refusal(&e, c.vehicle, key) {
                return;
            }
            match e {
                SwarmRejection::NoSuchRoom { room, rooms: r } => {
                    assert_eq!((room, r), (c.room, rooms));
                    assert!(room != NO_ROOM && usize::from(room) >= rooms);
                }
                other => panic!("check_claim refused with {other:?}"),
            }
        }
    }
}

/// A pose that passes `check_pose` comes from its key's vehicle, holds finite numbers and a
/// known mode.
pub fn pose(p: &SwarmPose, key: u32) {
    match check_pose(p, key, SWARM_SIZE) {
        Ok(()) => {
            assert_eq!(u32::from(p.vehicle), key);
            assert!(p.x_m.is_finite() && p.y_m.is_finite() && p.yaw_rad.is_finite());
            assert!(p.mode <= SwarmPose::MODE_TRANSIT);
        }
        Err(e) => {
            if check_sender_refusal(&e, p.vehicle, key) {
                return;
            }
            match e {
                SwarmRejection::BadNumber { field, .. } => {
                    let v = match field {
                        "x_m" => p.x_m,
                        "y_m" => p.y_m,
                        "yaw_rad" => p.yaw_rad,
                        other => panic!("BadNumber names field {other}"),
                    };
                    assert!(!v.is_finite());
                }
                SwarmRejection::BadMode { mode, .. } => {
                    assert_eq!(mode, p.mode);
                    assert!(mode > SwarmPose::MODE_TRANSIT);
                }
                other => panic!("check_pose refused with {other:?}"),
            }
        }
    }
}

/// A snapshot that passes `check_snapshot` has the map's rooms and bitset sizes and marks only
/// explorable cells; merged into an empty map it gives itself back, merged again nothing new,
/// and merged into a map grown from it it changes nothing. An unchecked snapshot merges
/// without a panic.
pub fn snapshot(m: &SwarmMap, shape: &MapShape) {
    let mut base = SwarmMap::empty(shape);
    match check_snapshot(m, shape) {
        Ok(()) => {
            assert!(m.rooms() <= MAX_SNAPSHOT_ROOMS);
            assert_eq!(m.rooms(), shape.rooms());
            assert_eq!(m.rooms_searched.len(), shape.rooms());
            for (r, bits) in m.explored.iter().enumerate() {
                assert_eq!(bits.len(), shape.cells(r).div_ceil(8));
            }
            for (room, cell) in m.cells() {
                assert_eq!(
                    shape.is_explorable(room, cell),
                    Some(true),
                    "snapshot accepted with cell {cell} of room {room}"
                );
            }
            assert_eq!(base.merge(m), m.count());
            assert_eq!(
                &base, m,
                "merging a checked snapshot into nothing changed it"
            );
            assert_eq!(base.merge(m), 0);
            check_snapshot(&base, shape).expect("a merge of checked snapshots is refused");
        }
        Err(SwarmRejection::BadSnapshot { reason }) => {
            assert!(!reason.is_empty());
            base.merge(m);
        }
        Err(other) => panic!("check_snapshot refused with {other:?}"),
    }
}
