//! Issue 18, "doors from 1.0 m": the scripted stack flies every door of at least the body
//! diameter plus 2 x 0.2 m (1.0 m at the default 0.30 m radius), clean and noisy, with no
//! collision: doors of 1.0, 1.1 and 1.2 m, centred, off-centre (off the planning lattice) and
//! beside a corner, a door beside an obstacle, and a 1.0 m corridor between two rooms. Real
//! missions through `scoutflow_runner`, in buildings made in code (`scoutflow_eval::doors`), on
//! seeds of the tuning block, each twice: a whole search (the transit starts where the search
//! of the start room ended, moving, often near a wall) and a transit from rest at any heading.
//!
//! The whole search of the corridor building searches its 1 m wide corridor as a room: the
//! scripted search keeps 0.6 m from hazards, more than the corridor leaves on either side, and
//! until the avoidance shared the width between the two walls (`AvoidanceParams::squeeze_min_m`)
//! it drifted into one of them (2 of 4 clean searches collided).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_eval::doors::{
    DOOR_SEED, DOOR_WIDTHS_M, DoorGoal, DoorPlace, door_map, door_row, door_table_markdown,
};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_runner::seeds::TUNING_SEEDS;
use scoutflow_vehicle::Limits;
use scoutflow_world::{World, WorldConfig};

/// Seeds per row (tuning block).
const SEEDS: u64 = 4;

fn fly(place: DoorPlace, goals: &[DoorGoal]) {
    assert!(TUNING_SEEDS.contains(&(DOOR_SEED + SEEDS)));
    let make = || Ok(LocalPlanner::scripted(Limits::default()));
    let widths: &[f64] = if place == DoorPlace::Corridor {
        &[1.0]
    } else {
        &DOOR_WIDTHS_M
    };
    let mut rows = Vec::new();
    for &w in widths {
        let map = door_map(w, place).unwrap();
        for &goal in goals {
            for noisy in [false, true] {
                rows.push(door_row(&map, w, place, goal, noisy, SEEDS, &make, "scripted").unwrap());
            }
        }
    }
    let table = door_table_markdown("scripted", &rows);
    for r in &rows {
        assert_eq!(r.collisions, 0, "collision\n{table}");
        assert_eq!(r.completed, r.runs, "not completed\n{table}");
    }
}

#[test]
fn centred_doors_of_1_0_to_1_2_m_are_flown() {
    fly(DoorPlace::Centred, &DoorGoal::ALL);
}

#[test]
fn off_centre_doors_of_1_0_to_1_2_m_are_flown() {
    fly(DoorPlace::OffCentre, &DoorGoal::ALL);
}

#[test]
fn doors_beside_a_corner_are_flown() {
    fly(DoorPlace::Corner, &DoorGoal::ALL);
}

#[test]
fn doors_beside_an_obstacle_are_flown() {
    fly(DoorPlace::BesideObstacle, &DoorGoal::ALL);
}

#[test]
fn a_1_0_m_corridor_between_two_rooms_is_flown() {
    fly(DoorPlace::Corridor, &DoorGoal::ALL);
}

/// The planned path through each door keeps the clearance (body radius plus transit margin)
/// by parry2d's segment distances, and a 1.0 m door is crossed through its middle.
#[test]
fn transit_paths_keep_the_clearance_through_every_door() {
    for place in DoorPlace::ALL {
        for &w in &DOOR_WIDTHS_M {
            let map = door_map(w, place).unwrap();
            let target = map.rooms.len() - 1;
            let world = World::new(map, WorldConfig::default());
            let need = world.config().transit_clearance_m();
            for from in [[3.0, 3.0], [1.0, 5.0], [5.0, 0.8], [5.0, 5.2], [1.0, 1.0]] {
                let r = world.transit_route(from, target).unwrap();
                assert!(
                    r.min_clearance_m >= need - 0.02,
                    "{} {w}: {:.3} m from a hazard: {:?}",
                    place.as_str(),
                    r.min_clearance_m,
                    r.polyline
                );
                for seg in r.polyline.windows(2) {
                    let c = world.segment_clearance_m(seg[0], seg[1], 1.0);
                    assert!(c >= need - 0.02, "{seg:?}: {c}");
                }
                // Consecutive transit cells at most 0.5 m apart.
                for c in r.cells.windows(2) {
                    assert!((c[1][0] - c[0][0]).hypot(c[1][1] - c[0][1]) <= 0.5 + 1e-9);
                }
            }
        }
    }
}
