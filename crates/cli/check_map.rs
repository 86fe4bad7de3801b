//! `scoutflow check-map`: a summary of each map, or every problem in it.

use std::path::PathBuf;
use std::process::ExitCode;

use scoutflow_map::load_map;
use scoutflow_world::{World, WorldConfig};

/// Check map files.
///
/// For a good map it prints the rooms (kind, size, explorable 0.5 m cells), the room graph and
/// the start poses. For a bad one it prints every problem, each naming the file, the element and
/// the reason, and exits with status 1.
#[derive(clap::Args, Debug)]
pub struct CheckMapArgs {
    /// Map files (YAML, see maps/README.md).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: &CheckMapArgs) -> anyhow::Result<ExitCode> {
    let mut ok = true;
    for file in &args.files {
        match load_map(file) {
            Ok(map) => {
                let world = World::new(map, WorldConfig::default());
                print!("{}", summary(&world, &file.display().to_string()));
            }
            Err(e) => {
                ok = false;
                eprintln!("{e}");
            }
        }
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn summary(world: &World, file: &str) -> String {
    use std::fmt::Write;
    let map = world.map();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{file}: map {:?}: {} rooms, {} doors, {} obstacles, {} start poses",
        map.name,
        map.rooms.len(),
        map.doors.len(),
        map.obstacles.len(),
        map.starts.len()
    );
    let _ = writeln!(
        s,
        "  {:<12} {:<13} {:>11} {:>10}  adjoins",
        "room", "kind", "size (m)", "cells"
    );
    let mut total = 0;
    for r in &map.rooms {
        let [w, h] = r.size();
        let cells = world.explorable_count(r.index);
        total += cells;
        let adj: Vec<&str> = map.adjacency[r.index]
            .iter()
            .map(|&j| map.rooms[j].id.as_str())
            .collect();
        let _ = writeln!(
            s,
            "  {:<12} {:<13} {:>11} {:>10}  {}",
            r.id,
            r.kind.as_str(),
            format!("{w} x {h}"),
            cells,
            adj.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "  explorable cells in all: {total} ({} m2)",
        total as f64 * 0.25
    );
    for (i, p) in map.starts.iter().enumerate() {
        let room = map
            .room_at(p.position)
            .map_or("-", |r| map.rooms[r].id.as_str());
        let _ = writeln!(
            s,
            "  start {i}: ({:.2}, {:.2}) yaw {:.2} rad in room {room}",
            p.position[0], p.position[1], p.yaw_rad
        );
    }
    s
}
