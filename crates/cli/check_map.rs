//! `scoutflow check-map`: a summary of each map, or every problem in it.

use std::path::PathBuf;
use std::process::ExitCode;

use scoutflow_map::load_map;
use scoutflow_world::reach::{DOOR_MARGIN_M, ReachConfig, check_reachability, describe};
use scoutflow_world::{World, WorldConfig};

/// Check map files (the help text is the `CheckMap` command's in `main.rs`).
#[derive(clap::Args, Debug)]
pub struct CheckMapArgs {
    /// Map files (YAML, see maps/README.md).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub reach: ReachArgs,
}

/// The reachability check's flags.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct ReachArgs {
    /// Radius of the vehicle's collision disc, metres (SPEC.md: 0.30).
    #[arg(long, default_value_t = 0.30, value_parser = positive_m)]
    pub body_radius: f64,
    /// Margin each side of the body a door must leave, metres (SPEC.md: a door of the body
    /// diameter plus 2 x 0.2 m is flown).
    #[arg(long, default_value_t = DOOR_MARGIN_M, value_parser = margin_m)]
    pub margin: f64,
    /// Accept a map with a room some start cannot reach (the reasons are printed as warnings).
    #[arg(long)]
    pub allow_unreachable: bool,
}

impl ReachArgs {
    /// The check for these flags.
    pub fn config(&self) -> ReachConfig {
        ReachConfig {
            body_radius_m: self.body_radius,
            margin_m: self.margin,
            ..ReachConfig::default()
        }
    }
}

fn positive_m(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if v.is_finite() && v > 0.0 && v <= 10.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not a radius in metres in (0, 10]"))
    }
}

fn margin_m(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if v.is_finite() && (0.0..=10.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not a margin in metres in [0, 10]"))
    }
}

/// The check before a flight ([`scoutflow_world::reach::preflight`]), printing its warnings.
pub fn preflight_or_warn(
    map: &scoutflow_map::Map,
    file: &std::path::Path,
    world: &WorldConfig,
    flown: Option<&[usize]>,
    allow: bool,
) -> anyhow::Result<()> {
    for w in
        scoutflow_world::reach::preflight(map, &file.display().to_string(), world, flown, allow)?
    {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// Runs the subcommand.
pub fn run(args: &CheckMapArgs) -> anyhow::Result<ExitCode> {
    let mut ok = true;
    let cfg = args.reach.config();
    for file in &args.files {
        match load_map(file) {
            Ok(map) => {
                let name = file.display().to_string();
                let problems = check_reachability(&map, &cfg);
                for u in &problems {
                    let line = describe(&map, &name, u, &cfg);
                    if args.reach.allow_unreachable {
                        eprintln!("warning: {line}");
                    } else {
                        eprintln!("{line}");
                    }
                }
                if !problems.is_empty() && !args.reach.allow_unreachable {
                    ok = false;
                    continue;
                }
                let world = World::new(map, WorldConfig::default());
                print!("{}", summary(&world, &name));
                if problems.is_empty() {
                    println!(
                        "  every room is reached from every start by a vehicle of radius {:.2} m \
                         (doors of {:.2} m or more)",
                        cfg.body_radius_m,
                        cfg.needed_width_m()
                    );
                }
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
