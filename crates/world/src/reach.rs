//! Reachability before flight (issue 18, "reachability checked before flight").
//!
//! SPEC.md promises that a door at least the body diameter plus 2 x 0.2 m wide (1.0 m at the
//! default 0.30 m radius) is flown, clean and noisy, and that a map with a room the vehicle
//! cannot reach is refused before flight, naming the door. [`check_reachability`] works out, for
//! a body radius and a door margin, which rooms each start cannot reach:
//!
//! 1. Every door narrower than `2 (radius + margin)` is closed (a wall across it): the map
//!    promises nothing through it.
//! 2. On that map, a room is reached from a start when the transit planner of the flight
//!    ([`crate::World::transit_route`], with the same body radius and transit margin) finds a
//!    way into it: so a map that passes is one whose every transit can be laid.
//! 3. Each room a start cannot reach is explained by the first door on the way to it from the
//!    rooms it can reach (fewest doors, then the lowest door index): a narrow door by its
//!    width and the width needed; a door wide enough by the clearance no path keeps.
//!
//! `scoutflow check-map` prints the result; `scoutflow run`, `launch` and `eval` refuse such a
//! map before they fly (each with `--allow-unreachable` to fly it anyway).

use std::collections::VecDeque;

use scoutflow_map::{Map, Wall, WallSource};

use crate::{World, WorldConfig};

/// The margin each side of the body a door must leave to be promised, metres (SPEC.md: "a
/// door at least the body diameter plus 2 x 0.2 m wide").
pub const DOOR_MARGIN_M: f64 = 0.2;

/// What a vehicle needs of a map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachConfig {
    /// Radius of the vehicle's collision disc, metres (SPEC.md: 0.30).
    pub body_radius_m: f64,
    /// Margin each side of the body a door must leave, metres ([`DOOR_MARGIN_M`]).
    pub margin_m: f64,
    /// Clearance beyond the body radius the transit planner keeps, metres
    /// ([`WorldConfig::transit_margin_m`]).
    pub transit_margin_m: f64,
}

impl Default for ReachConfig {
    fn default() -> Self {
        Self::for_world(&WorldConfig::default())
    }
}

impl ReachConfig {
    /// The check for a vehicle flown with `world` (its body radius and transit margin; the
    /// door margin of SPEC.md).
    pub fn for_world(world: &WorldConfig) -> Self {
        Self {
            body_radius_m: world.body_radius_m,
            margin_m: DOOR_MARGIN_M,
            transit_margin_m: world.transit_margin_m,
        }
    }

    /// The narrowest door promised to this vehicle: `2 (body_radius_m + margin_m)`, metres.
    pub fn needed_width_m(&self) -> f64 {
        2.0 * (self.body_radius_m + self.margin_m)
    }

    /// The clearance the transit planner keeps: `body_radius_m + transit_margin_m`, metres.
    pub fn clearance_m(&self) -> f64 {
        self.body_radius_m + self.transit_margin_m
    }
}

/// A room some starts cannot reach, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Unreachable {
    /// The room, by index.
    pub room: usize,
    /// The starts that cannot reach it, by index, ascending.
    pub starts: Vec<usize>,
    /// Why.
    pub cause: Cause,
}

/// Why a room cannot be reached.
#[derive(Debug, Clone, PartialEq)]
pub enum Cause {
    /// The way to it leads through a door narrower than the vehicle needs.
    NarrowDoor {
        /// The door, by index.
        door: usize,
        /// Its width, metres.
        width_m: f64,
        /// The width needed, metres.
        needed_m: f64,
    },
    /// The doors on the way are wide enough, but no path keeps the clearance (an obstacle in
    /// or before a door, a room filled by obstacles).
    NoClearance {
        /// The first door on the way, by index, if any.
        door: Option<usize>,
        /// The clearance no path keeps, metres.
        clearance_m: f64,
    },
    /// The start itself has no point within 1 m that keeps the clearance.
    StartNotFree {
        /// The clearance, metres.
        clearance_m: f64,
    },
}

/// The rooms the starts of `map` cannot reach, room by room in index order (see the module
/// docs). Empty when every start reaches every room. Never panics; a map with non-finite
/// numbers reaches nothing it cannot plan through.
pub fn check_reachability(map: &Map, cfg: &ReachConfig) -> Vec<Unreachable> {
    let needed = cfg.needed_width_m();
    let width = |d: &scoutflow_map::Door| (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]);
    let narrow: Vec<bool> = map
        .doors
        .iter()
        .map(|d| {
            // A width that is not a number promises nothing either.
            let w = width(d);
            w.is_nan() || w < needed - 1e-9
        })
        .collect();
    let mut closed = map.clone();
    for (d, n) in map.doors.iter().zip(&narrow) {
        if *n {
            closed.walls.push(Wall {
                from: d.from,
                to: d.to,
                source: WallSource::Extra(format!("closed door {}", d.id)),
            });
        }
    }
    let world = World::new(
        closed,
        WorldConfig {
            body_radius_m: cfg.body_radius_m,
            transit_margin_m: cfg.transit_margin_m,
            ..WorldConfig::default()
        },
    );
    let n_rooms = map.rooms.len();
    // (room, cause) -> starts, kept in room order then first-seen cause order.
    let mut out: Vec<Unreachable> = Vec::new();
    let mut add = |room: usize, cause: Cause, start: usize| {
        if let Some(u) = out.iter_mut().find(|u| u.room == room && u.cause == cause) {
            u.starts.push(start);
        } else {
            out.push(Unreachable {
                room,
                starts: vec![start],
                cause,
            });
        }
    };
    for (s, start) in map.starts.iter().enumerate() {
        let p = start.position;
        let home = map.room_at(p);
        let mut reached = vec![false; n_rooms];
        let mut start_free = true;
        for (r, hit) in reached.iter_mut().enumerate() {
            if home == Some(r) {
                *hit = true;
                continue;
            }
            match world.transit_reaches(p, r) {
                Ok(b) => *hit = b,
                Err(crate::TransitError::StartNotFree(..)) => start_free = false,
                Err(_) => {}
            }
        }
        if !start_free {
            for (r, hit) in reached.iter().enumerate() {
                if !hit {
                    add(
                        r,
                        Cause::StartNotFree {
                            clearance_m: cfg.clearance_m(),
                        },
                        s,
                    );
                }
            }
            continue;
        }
        let first_door = first_doors(map, &reached);
        for r in 0..n_rooms {
            if reached[r] {
                continue;
            }
            let cause = match first_door[r] {
                Some(d) if narrow[d] => Cause::NarrowDoor {
                    door: d,
                    width_m: width(&map.doors[d]),
                    needed_m: needed,
                },
                door => Cause::NoClearance {
                    door,
                    clearance_m: cfg.clearance_m(),
                },
            };
            add(r, cause, s);
        }
    }
    out.sort_by_key(|u| u.room);
    out
}

/// For every room not `reached`, the first door on a way to it from the reached rooms (a
/// breadth-first search over the doors, fewest doors first, doors in index order).
fn first_doors(map: &Map, reached: &[bool]) -> Vec<Option<usize>> {
    let n = map.rooms.len();
    let mut first: Vec<Option<usize>> = vec![None; n];
    let mut seen = reached.to_vec();
    let mut queue: VecDeque<usize> = (0..n).filter(|r| reached[*r]).collect();
    while let Some(r) = queue.pop_front() {
        for (d, door) in map.doors.iter().enumerate() {
            let other = match door.rooms {
                [a, b] if a == r => b,
                [a, b] if b == r => a,
                _ => continue,
            };
            if other < n && !seen[other] {
                seen[other] = true;
                first[other] = if reached[r] { Some(d) } else { first[r] };
                queue.push_back(other);
            }
        }
    }
    first
}

/// "start 0", "starts 0 and 3", "starts 0, 1 and 2".
fn starts_text(starts: &[usize]) -> String {
    match starts {
        [] => "no start".to_string(),
        [s] => format!("start {s}"),
        [init @ .., last] => format!(
            "starts {} and {last}",
            init.iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// One line for a person, naming `file`, for example `maps/x.yaml: door "d3": 0.90 m wide; a
/// vehicle of radius 0.30 m needs 1.00 m, so room "r4" cannot be reached from start 0`.
pub fn describe(map: &Map, file: &str, u: &Unreachable, cfg: &ReachConfig) -> String {
    let room = map
        .rooms
        .get(u.room)
        .map_or_else(|| format!("#{}", u.room), |r| r.id.clone());
    let from = starts_text(&u.starts);
    let door_id = |d: usize| map.doors.get(d).map_or("?", |d| d.id.as_str());
    match &u.cause {
        Cause::NarrowDoor {
            door,
            width_m,
            needed_m,
        } => format!(
            "{file}: door \"{}\": {width_m:.2} m wide; a vehicle of radius {:.2} m needs \
             {needed_m:.2} m, so room \"{room}\" cannot be reached from {from}",
            door_id(*door),
            cfg.body_radius_m
        ),
        Cause::NoClearance { door, clearance_m } => {
            let through = door.map_or(String::new(), |d| {
                let w = map
                    .doors
                    .get(d)
                    .map_or(0.0, |d| (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]));
                format!(" through door \"{}\" ({w:.2} m wide)", door_id(d))
            });
            format!(
                "{file}: room \"{room}\" cannot be reached from {from}: no path{through} keeps \
                 {clearance_m:.2} m (a vehicle of radius {:.2} m and the transit margin of \
                 {:.2} m) from every wall and obstacle",
                cfg.body_radius_m, cfg.transit_margin_m
            )
        }
        Cause::StartNotFree { clearance_m } => format!(
            "{file}: room \"{room}\" cannot be reached from {from}: no point within 1 m of the \
             start keeps {clearance_m:.2} m from every wall and obstacle"
        ),
    }
}

/// Every line of [`describe`] for `problems`, joined by newlines (empty when there are none).
pub fn describe_all(map: &Map, file: &str, problems: &[Unreachable], cfg: &ReachConfig) -> String {
    problems
        .iter()
        .map(|u| describe(map, file, u, cfg))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A map refused before flight: every line of [`describe`] for the rooms the starts flown
/// cannot reach.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{}\n(refused before flight: `scoutflow check-map {file}` says the same; \
     --allow-unreachable flies it anyway)",
    lines.join("\n")
)]
pub struct Refused {
    /// The map file, as named in the lines.
    pub file: String,
    /// One line per room and cause.
    pub lines: Vec<String>,
}

/// The check before a flight (`scoutflow run`, `launch`, `swarm`, `eval`): [`check_reachability`]
/// for a vehicle flown with `world` (its body radius and transit margin, the door margin of
/// SPEC.md), counting only the starts `flown` (`None`: every start). `Ok` with the lines to
/// print as warnings when every room is reached or `allow` is set; else [`Refused`].
pub fn preflight(
    map: &Map,
    file: &str,
    world: &WorldConfig,
    flown: Option<&[usize]>,
    allow: bool,
) -> Result<Vec<String>, Refused> {
    let cfg = ReachConfig::for_world(world);
    let mut problems = check_reachability(map, &cfg);
    if let Some(flown) = flown {
        for u in &mut problems {
            u.starts.retain(|s| flown.contains(s));
        }
        problems.retain(|u| !u.starts.is_empty());
    }
    let lines: Vec<String> = problems
        .iter()
        .map(|u| describe(map, file, u, &cfg))
        .collect();
    if lines.is_empty() || allow {
        Ok(lines)
    } else {
        Err(Refused {
            file: file.to_string(),
            lines,
        })
    }
}
