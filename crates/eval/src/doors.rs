//! Narrow doors (issue 18, "doors from 1.0 m"): small buildings whose doors are the body
//! diameter plus 2 x 0.2 m (1.0 m at the default radius) to 1.2 m wide, centred, off-centre and
//! beside a corner, a door beside an obstacle, and a 1.0 m corridor between two rooms; a whole
//! search mission in each (search the start room, fly through the door, search the next room),
//! clean and noisy, on seeds of the tuning block.
//!
//! `crates/eval/tests/doors.rs` asserts that the scripted stack completes every one with no
//! collision; `cargo run -p scoutflow-eval --example doors` prints the table for the scripted
//! stack and the learned transit (`policies/transit-dart.onnx`).

use scoutflow_local_planner::LocalPlanner;
use scoutflow_map::{Map, MapError, parse_map};
use scoutflow_runner::{Goal, MissionConfig, MissionSummary, RunnerError, run_mission_with};
use scoutflow_vehicle::PoseNoise;

use crate::common::draw_start;

/// The door widths the tests fly, metres.
pub const DOOR_WIDTHS_M: [f64; 3] = [1.0, 1.1, 1.2];

/// The first seed of the door trials (tuning block: below 1,000,000).
pub const DOOR_SEED: u64 = 18_000;

/// Where a door lies in its wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DoorPlace {
    /// In the middle of the 6 m wall.
    Centred,
    /// 1.37 m above the middle, off the 0.05 m planning lattice.
    OffCentre,
    /// Against the corner: the opening runs from the room's bottom wall.
    Corner,
    /// In the middle, a 0.6 m box beside the upper jamb leaving no way between it and the wall.
    BesideObstacle,
    /// A 4 m corridor, as wide as the door, between the two rooms (a third room).
    Corridor,
}

impl DoorPlace {
    /// Every place, in table order.
    pub const ALL: [DoorPlace; 5] = [
        DoorPlace::Centred,
        DoorPlace::OffCentre,
        DoorPlace::Corner,
        DoorPlace::BesideObstacle,
        DoorPlace::Corridor,
    ];

    /// Its name in the table.
    pub fn as_str(self) -> &'static str {
        match self {
            DoorPlace::Centred => "centred",
            DoorPlace::OffCentre => "off-centre",
            DoorPlace::Corner => "corner",
            DoorPlace::BesideObstacle => "obstacle",
            DoorPlace::Corridor => "corridor",
        }
    }
}

/// The map text of a door building: room `a` (x 0..6, y 0..6, the start) and room `b` (x 6..12
/// or, past the corridor, 10..16) joined by a door `width_m` wide at `place`.
pub fn door_map_yaml(width_m: f64, place: DoorPlace) -> String {
    let name = format!("door-{}-{width_m:.2}", place.as_str());
    let mut rooms = vec![
        "  - {id: a, min: [0, 0], max: [6, 6]}".to_string(),
        "  - {id: b, min: [6, 0], max: [12, 6]}".to_string(),
    ];
    let mut doors = Vec::new();
    let mut obstacles = Vec::new();
    match place {
        DoorPlace::Centred => doors.push(format!(
            "  - {{id: d, rooms: [a, b], center: [6, 3], width_m: {width_m}}}"
        )),
        DoorPlace::OffCentre => doors.push(format!(
            "  - {{id: d, rooms: [a, b], center: [6, 4.37], width_m: {width_m}}}"
        )),
        DoorPlace::Corner => doors.push(format!(
            "  - {{id: d, rooms: [a, b], center: [6, {}], width_m: {width_m}}}",
            0.5 * width_m
        )),
        DoorPlace::BesideObstacle => {
            doors.push(format!(
                "  - {{id: d, rooms: [a, b], center: [6, 3], width_m: {width_m}}}"
            ));
            let top = 3.0 + 0.5 * width_m;
            obstacles.push(format!(
                "  - {{id: box, shape: {{box: {{center: [5.2, {}], size: [0.6, 0.6]}}}}}}",
                top + 0.45
            ));
        }
        DoorPlace::Corridor => {
            // The corridor's rectangle lies on the 0.5 m grid, so it is 1.0 m wide whatever the
            // width asked; the doors at its ends open its whole width.
            rooms[1] = "  - {id: c, min: [6, 2.5], max: [10, 3.5], kind: general}".to_string();
            rooms.push("  - {id: b, min: [10, 0], max: [16, 6]}".to_string());
            doors.push("  - {id: d1, rooms: [a, c], center: [6, 3], width_m: 1.0}".to_string());
            doors.push("  - {id: d2, rooms: [c, b], center: [10, 3], width_m: 1.0}".to_string());
        }
    }
    let mut s = format!(
        "name: {name}\nrooms:\n{}\ndoors:\n{}\n",
        rooms.join("\n"),
        doors.join("\n")
    );
    if !obstacles.is_empty() {
        s.push_str(&format!("obstacles:\n{}\n", obstacles.join("\n")));
    }
    s.push_str("starts:\n  - {position: [3, 3]}\n");
    s
}

/// The map of [`door_map_yaml`], validated.
pub fn door_map(width_m: f64, place: DoorPlace) -> Result<Map, MapError> {
    parse_map(&door_map_yaml(width_m, place), "door-map.yaml")
}

/// What a door mission is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DoorGoal {
    /// Search every room (start room, then through the door): the transit starts where the
    /// search of the start room ended, often near a wall, moving.
    SearchAll,
    /// Fly from the start to the last room (the paper's Case 2): the transit starts from
    /// rest, at any heading.
    TransitToLast,
}

impl DoorGoal {
    /// Both, in table order.
    pub const ALL: [DoorGoal; 2] = [DoorGoal::SearchAll, DoorGoal::TransitToLast];

    /// Its name in the table.
    pub fn as_str(self) -> &'static str {
        match self {
            DoorGoal::SearchAll => "search all",
            DoorGoal::TransitToLast => "transit",
        }
    }
}

/// One mission in `map` from a start drawn from `seed` in room `a` (uniform, 1 m from every
/// hazard, any heading), 600 s at most.
pub fn door_mission(
    map: &Map,
    goal: DoorGoal,
    noisy: bool,
    seed: u64,
    planner: LocalPlanner,
    name: &str,
) -> Result<MissionSummary, RunnerError> {
    let mut cfg = MissionConfig::new(map.clone());
    cfg.noise = PoseNoise::when(noisy);
    cfg.seed = seed;
    cfg.time_limit_s = 600.0;
    cfg.start_pose = draw_start(map, 0, seed, 1.0).ok();
    if goal == DoorGoal::TransitToLast {
        cfg.goal = Goal::TransitTo(map.rooms.len().saturating_sub(1));
    }
    run_mission_with(&cfg, planner, name, None)
}

/// One row of the door table.
#[derive(Debug, Clone, PartialEq)]
pub struct DoorRow {
    /// Door width, metres (the corridor: its width).
    pub width_m: f64,
    /// Where the door lies.
    pub place: DoorPlace,
    /// What the missions were for.
    pub goal: DoorGoal,
    /// Pose noise on.
    pub noisy: bool,
    /// Missions flown.
    pub runs: usize,
    /// Missions completed (by the truth).
    pub completed: usize,
    /// Missions that ended in a collision.
    pub collisions: usize,
    /// Mean mission time, seconds.
    pub mean_time_s: f64,
    /// How the missions that did not complete ended (`outcome@time`, per seed).
    pub failures: Vec<String>,
}

/// Flies `seeds` missions from [`DOOR_SEED`] for every width and place, both goals, clean and
/// noisy, with planners from `make`.
pub fn door_table(
    seeds: u64,
    make: &dyn Fn() -> Result<LocalPlanner, String>,
    name: &str,
) -> Result<Vec<DoorRow>, String> {
    let mut rows = Vec::new();
    for place in DoorPlace::ALL {
        let widths: &[f64] = if place == DoorPlace::Corridor {
            &[1.0]
        } else {
            &DOOR_WIDTHS_M
        };
        for &width_m in widths {
            let map = door_map(width_m, place).map_err(|e| e.to_string())?;
            for goal in DoorGoal::ALL {
                for noisy in [false, true] {
                    rows.push(door_row(
                        &map, width_m, place, goal, noisy, seeds, make, name,
                    )?);
                }
            }
        }
    }
    Ok(rows)
}

/// One row of [`door_table`].
#[allow(clippy::too_many_arguments)]
pub fn door_row(
    map: &Map,
    width_m: f64,
    place: DoorPlace,
    goal: DoorGoal,
    noisy: bool,
    seeds: u64,
    make: &dyn Fn() -> Result<LocalPlanner, String>,
    name: &str,
) -> Result<DoorRow, String> {
    let mut row = DoorRow {
        width_m,
        place,
        goal,
        noisy,
        runs: 0,
        completed: 0,
        collisions: 0,
        mean_time_s: 0.0,
        failures: Vec::new(),
    };
    for seed in DOOR_SEED..DOOR_SEED + seeds {
        let s = door_mission(map, goal, noisy, seed, make()?, name).map_err(|e| e.to_string())?;
        row.runs += 1;
        row.completed += usize::from(s.completed);
        row.collisions += s.collisions as usize;
        row.mean_time_s += s.sim_time_s;
        if !s.completed {
            row.failures.push(format!(
                "{seed}: {} at {:.1} s",
                s.outcome.as_str(),
                s.sim_time_s
            ));
        }
    }
    row.mean_time_s /= row.runs.max(1) as f64;
    Ok(row)
}

/// The door table as markdown.
pub fn door_table_markdown(name: &str, rows: &[DoorRow]) -> String {
    let mut s = String::from(
        "| stack | door | width (m) | mission | pose | runs | completed | collisions | mean time (s) | not completed |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {name} | {} | {:.1} | {} | {} | {} | {} | {} | {:.1} | {} |\n",
            r.place.as_str(),
            r.width_m,
            r.goal.as_str(),
            if r.noisy { "noisy" } else { "clean" },
            r.runs,
            r.completed,
            r.collisions,
            r.mean_time_s,
            if r.failures.is_empty() {
                "-".to_string()
            } else {
                r.failures.join(", ")
            }
        ));
    }
    s
}
