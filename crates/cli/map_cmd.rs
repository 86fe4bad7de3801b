//! `scoutflow map generate`: a random floor plan in the map format (`scoutflow_mapgen`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use scoutflow_mapgen::{GenConfig, HELD_OUT_SEEDS, Kind, TRAINING_SEEDS};

/// Work with map files.
#[derive(Args, Debug)]
pub struct MapArgs {
    #[command(subcommand)]
    command: MapCommand,
}

#[derive(Subcommand, Debug)]
enum MapCommand {
    /// Write a random floor plan (one seed, one map) in the map format.
    ///
    /// Rooms of 3 to 10 m (halls split into sub-maps), corridors, L-shapes, doors of 1.0 to
    /// 2.0 m anywhere on shared walls, obstacles of several shapes (boxes, rotated boxes,
    /// convex polygons, clusters, furniture along walls), 1 to 8 starts. Every generated map
    /// passes `scoutflow check-map`. Seeds below 1,000,000 are the training block; 1,000,000 to
    /// 1,999,999 the held-out block, for evaluation only.
    ///
    ///   scoutflow map generate --seed 7 --kind office --rooms 8 --out out/office-7.yaml
    ///   scoutflow render --map out/office-7.yaml --out out/office-7.png
    #[command(verbatim_doc_comment)]
    Generate(GenerateArgs),
}

/// The kind of building.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum KindArg {
    /// One room with obstacles.
    Room,
    /// A rectangle split into rooms, doors between them, some rooms L-shaped.
    House,
    /// A corridor of sub-maps with offices on one or both sides.
    Office,
    /// An open hall split into sub-maps (often L-shaped), pillars, side rooms.
    Hall,
    /// A hall with rows of shelves.
    Warehouse,
}

#[derive(Args, Debug)]
struct GenerateArgs {
    /// Seed of the floor plan (the same seed gives the same map on every machine).
    #[arg(long)]
    seed: u64,
    /// Kind of building.
    #[arg(long, value_enum, default_value_t = KindArg::House)]
    kind: KindArg,
    /// Rooms (sub-maps) wanted, 1 to 40; drawn if absent. Met exactly where the kind allows,
    /// else as closely as it can.
    #[arg(long)]
    rooms: Option<usize>,
    /// Start poses, 1 to 8; drawn if absent.
    #[arg(long)]
    starts: Option<usize>,
    /// Where to write the map (YAML).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &MapArgs) -> anyhow::Result<ExitCode> {
    match &args.command {
        MapCommand::Generate(g) => generate(g),
    }
}

fn generate(args: &GenerateArgs) -> anyhow::Result<ExitCode> {
    let kind = match args.kind {
        KindArg::Room => Kind::Room,
        KindArg::House => Kind::House,
        KindArg::Office => Kind::Office,
        KindArg::Hall => Kind::Hall,
        KindArg::Warehouse => Kind::Warehouse,
    };
    let mut cfg = GenConfig::new(args.seed, kind);
    cfg.rooms = args.rooms;
    cfg.starts = args.starts;
    let spec = scoutflow_mapgen::generate(&cfg)?;
    let text = serde_yaml_ng::to_string(&spec).context("writing the map as YAML")?;
    // Check what will be written, as check-map would read it.
    let map = scoutflow_map::parse_map(&text, &args.out.display().to_string())?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let header = format!(
        "# {}\n# Regenerate: scoutflow map generate --seed {} --kind {}{}{} --out {}\n",
        spec.description,
        args.seed,
        kind.as_str(),
        args.rooms
            .map_or(String::new(), |r| format!(" --rooms {r}")),
        args.starts
            .map_or(String::new(), |s| format!(" --starts {s}")),
        args.out.display()
    );
    std::fs::write(&args.out, header + &text)
        .with_context(|| format!("writing {}", args.out.display()))?;
    // Doors proper, not the full-width openings that split a hall into sub-maps.
    let widths: Vec<f64> = spec
        .doors
        .iter()
        .filter(|d| !d.id.starts_with("open"))
        .map(|d| d.width_m)
        .collect();
    let openings = spec.doors.len() - widths.len();
    let (lo, hi) = widths
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &w| (a.min(w), b.max(w)));
    let block = if HELD_OUT_SEEDS.contains(&args.seed) {
        "held-out block: evaluation only"
    } else if TRAINING_SEEDS.contains(&args.seed) {
        "training block"
    } else {
        "outside both seed blocks"
    };
    println!(
        "wrote {}: {}, {} rooms, {} doors{}, {openings} openings, {} obstacles, {} starts (seed {}, {block})",
        args.out.display(),
        map.name,
        map.rooms.len(),
        widths.len(),
        if widths.is_empty() {
            String::new()
        } else {
            format!(" ({lo:.2}-{hi:.2} m)")
        },
        map.obstacles.len(),
        map.starts.len(),
        args.seed
    );
    Ok(ExitCode::SUCCESS)
}
