//! Prints the transit routes of the door buildings (a debugging aid for issue 18).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use scoutflow_eval::doors::{DOOR_WIDTHS_M, DoorPlace, door_map};
use scoutflow_world::{World, WorldConfig};

fn main() {
    for place in DoorPlace::ALL {
        for &w in &DOOR_WIDTHS_M {
            let map = door_map(w, place).unwrap();
            let target = map.rooms.len() - 1;
            let t = std::time::Instant::now();
            let world = World::new(map, WorldConfig::default());
            for from in [[3.0, 3.0], [1.0, 5.0], [5.0, 0.8]] {
                match world.transit_route(from, target) {
                    Ok(r) => println!(
                        "{} {w:.1} from {from:?}: {:.2} m, min clearance {:.3}, {} cells, {:?}",
                        place.as_str(),
                        r.length_m,
                        r.min_clearance_m,
                        r.cells.len(),
                        r.polyline
                            .iter()
                            .map(|p| format!("({:.2},{:.2})", p[0], p[1]))
                            .collect::<Vec<_>>()
                    ),
                    Err(e) => println!("{} {w:.1} from {from:?}: {e}", place.as_str()),
                }
            }
            println!("  {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
        }
    }
}
