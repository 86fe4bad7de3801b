//! How long the transit planner takes on a map: the lattice, one way field per room, and a
//! route (a measurement aid for issue 18).
//! `cargo run --release -p scoutflow-eval --example planner_timing -- maps/floor-12.yaml`
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::time::Instant;

use scoutflow_world::{World, WorldConfig};

fn main() {
    for file in std::env::args().skip(1) {
        let map = scoutflow_map::load_map(std::path::Path::new(&file)).unwrap();
        let start = map.starts[0].position;
        let n = map.rooms.len();
        let t = Instant::now();
        let world = World::new(map, WorldConfig::default());
        let built = t.elapsed();
        let t = Instant::now();
        let _ = world.transit_reaches(start, n - 1);
        let first = t.elapsed();
        let t = Instant::now();
        for r in 0..n {
            let _ = world.transit_reaches(start, r);
        }
        let fields = t.elapsed();
        let t = Instant::now();
        let mut len = 0.0;
        for r in 0..n {
            len += world.transit_route(start, r).map_or(0.0, |r| r.length_m);
        }
        let routes = t.elapsed();
        println!(
            "{file}: world {:.1} ms, lattice + first field {:.1} ms, all {n} fields {:.1} ms, {n} routes {:.1} ms ({len:.0} m)",
            built.as_secs_f64() * 1e3,
            first.as_secs_f64() * 1e3,
            fields.as_secs_f64() * 1e3,
            routes.as_secs_f64() * 1e3
        );
    }
}
