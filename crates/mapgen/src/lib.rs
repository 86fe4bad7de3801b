//! Generated buildings: random floor plans in Scoutflow's map format (`maps/README.md`), one
//! seed one map, on every machine.
//!
//! Five kinds ([`Kind`]):
//!
//! - `room`: one room of 3 to 10 m a side with 0 to 4 obstacles;
//! - `house`: a rectangle split (binary space partition) into rooms of 3 to 10 m, joined by a
//!   random spanning tree of doors and a few more; some joins are open (an L-shaped or longer
//!   room made of two sub-maps);
//! - `office`: a corridor (2 to 3 m wide, split into sub-maps of at most 10 m) with offices on one
//!   or both sides, each with a door to the corridor, some with a door to a neighbour;
//! - `hall`: an open hall of up to 30 m x 20 m split into sub-maps (full-width openings), often
//!   L-shaped, with pillars, clusters and side rooms behind doors;
//! - `warehouse`: a hall with rows of shelves and aisles.
//!
//! Doors are 1.0 to 2.0 m wide anywhere on a shared wall (beside a corner too). Obstacles are
//! boxes, rotated boxes, convex polygons, clusters and furniture along walls. Every obstacle keeps
//! [`GAP_M`] from walls, openings and other obstacles (furniture stands against its wall) and
//! [`DOOR_ZONE_M`] from every door, so every room stays one connected free space that a vehicle
//! of the default radius can reach through a door at least 1.0 m wide; a room's kind (`empty`,
//! `one-obstacle`, `general`) follows from its obstacles. 1 to 8 starts, in the first room and
//! spilling into its neighbours.
//!
//! Seeds: [`TRAINING_SEEDS`] for anything tuned or trained on generated maps, [`HELD_OUT_SEEDS`]
//! for evaluation only (the same blocks as the trial seeds of SPEC.md). [`generate`] gives the
//! [`MapSpec`]; [`generate_map`] also validates it.
//!
//! ```
//! use scoutflow_mapgen::{GenConfig, Kind, generate_map};
//! let map = generate_map(&GenConfig::new(7, Kind::Office).with_rooms(6)).unwrap();
//! assert!(map.rooms.len() >= 3);
//! ```

use std::ops::Range;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoutflow_map::geom::{box_corners, dist_point_segment};
use scoutflow_map::{
    DoorSpec, Map, MapError, MapSpec, ObstacleSpec, RoomKind, RoomSpec, ShapeSpec, StartPoseSpec,
    Vec2,
};

/// Seeds of generated maps that training, tuning and selection may use.
pub const TRAINING_SEEDS: Range<u64> = 0..1_000_000;
/// Seeds of generated maps held out for evaluation (no tuning step may see them).
pub const HELD_OUT_SEEDS: Range<u64> = 1_000_000..2_000_000;

/// Free space every obstacle keeps from walls, openings and other obstacles, metres: the
/// vehicle's diameter (0.6 m) plus 2 x 0.3 m, so a gap is flown with margin.
pub const GAP_M: f64 = 1.2;
/// Free space every obstacle keeps from a door's opening, metres (room to turn in and out).
pub const DOOR_ZONE_M: f64 = 1.6;
/// Narrowest and widest door, metres.
pub const DOOR_WIDTH_M: (f64, f64) = (1.0, 2.0);
/// Shortest and longest room side, metres.
pub const ROOM_SIDE_M: (f64, f64) = (3.0, 10.0);
/// Most starts a generated map has.
pub const MAX_GENERATED_STARTS: usize = 8;

const WALL_M: f64 = 0.1;
/// Least distance from a door's end to the end of its wall, metres.
const JAMB_M: f64 = 0.1;

/// What kind of building to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One room with obstacles.
    Room,
    /// Rooms from a split rectangle.
    House,
    /// A corridor with offices.
    Office,
    /// An open hall with pillars and side rooms.
    Hall,
    /// A hall with shelves.
    Warehouse,
}

impl Kind {
    /// Every kind, in a fixed order.
    pub const ALL: [Kind; 5] = [
        Kind::Room,
        Kind::House,
        Kind::Office,
        Kind::Hall,
        Kind::Warehouse,
    ];

    /// The name on the command line and in map names.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Room => "room",
            Kind::House => "house",
            Kind::Office => "office",
            Kind::Hall => "hall",
            Kind::Warehouse => "warehouse",
        }
    }
}

/// What [`generate`] draws.
#[derive(Debug, Clone, PartialEq)]
pub struct GenConfig {
    /// The seed: one seed, one map.
    pub seed: u64,
    /// The kind of building.
    pub kind: Kind,
    /// Rooms (sub-maps) wanted; `None` draws a count. The generator gets as close as the kind
    /// allows (a hall of 4 sub-maps cannot have 3 rooms without side rooms, and so on).
    pub rooms: Option<usize>,
    /// Starts wanted (1 to 8); `None` draws 1 to 8.
    pub starts: Option<usize>,
}

impl GenConfig {
    /// A map of `kind` from `seed`, room and start counts drawn.
    pub fn new(seed: u64, kind: Kind) -> Self {
        Self {
            seed,
            kind,
            rooms: None,
            starts: None,
        }
    }

    /// The same with `rooms` rooms wanted.
    pub fn with_rooms(mut self, rooms: usize) -> Self {
        self.rooms = Some(rooms);
        self
    }

    /// The same with `starts` starts.
    pub fn with_starts(mut self, starts: usize) -> Self {
        self.starts = Some(starts);
        self
    }
}

/// Why a map could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenError {
    /// The start count is outside 1 to 8.
    #[error("starts must be 1 to {MAX_GENERATED_STARTS}, not {0}")]
    Starts(usize),
    /// The room count is 0 or more than the generator draws.
    #[error("rooms must be 1 to 40, not {0}")]
    Rooms(usize),
    /// The generated map failed validation (a bug of the generator: please report the seed).
    #[error("generated map failed validation (a generator bug; seed and kind reproduce it): {0}")]
    Invalid(#[from] MapError),
}

/// The floor plan of `cfg`, validated.
pub fn generate_map(cfg: &GenConfig) -> Result<Map, GenError> {
    let spec = generate(cfg)?;
    let name = spec.name.clone();
    Ok(Map::from_spec(spec, &name)?)
}

/// The floor plan of `cfg` as a map file's data (write it with `serde_yaml_ng::to_string`).
pub fn generate(cfg: &GenConfig) -> Result<MapSpec, GenError> {
    if let Some(s) = cfg.starts
        && !(1..=MAX_GENERATED_STARTS).contains(&s)
    {
        return Err(GenError::Starts(s));
    }
    if let Some(r) = cfg.rooms
        && !(1..=40).contains(&r)
    {
        return Err(GenError::Rooms(r));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ kind_salt(cfg.kind));
    // Layouts are drawn until one has the room count wanted (or the closest of 64 draws).
    let mut best: Option<Plan> = None;
    for _ in 0..64 {
        let plan = match cfg.kind {
            Kind::Room => room_plan(&mut rng),
            Kind::House => house_plan(&mut rng, cfg.rooms),
            Kind::Office => office_plan(&mut rng, cfg.rooms),
            Kind::Hall => hall_plan(&mut rng, cfg.rooms, false),
            Kind::Warehouse => hall_plan(&mut rng, cfg.rooms, true),
        };
        let Some(plan) = plan else { continue };
        let miss = |p: &Plan| cfg.rooms.map_or(0, |k| p.rooms.len().abs_diff(k));
        if best.as_ref().is_none_or(|b| miss(&plan) < miss(b)) {
            best = Some(plan);
        }
        if best.as_ref().is_some_and(|b| miss(b) == 0) {
            break;
        }
    }
    // A single room always comes out, so `best` is set for every kind in practice; fall back to
    // one room otherwise.
    let mut plan = match best {
        Some(p) => p,
        None => room_plan(&mut rng).unwrap_or_else(|| Plan::one_room(10.0, 10.0)),
    };
    // Starts first, on the bare plan; every obstacle then keeps clear of them.
    let n_starts = cfg
        .starts
        .unwrap_or_else(|| rng.random_range(1..=MAX_GENERATED_STARTS));
    let starts = place_starts(&mut rng, &plan, n_starts);
    plan.keep_clear = starts.iter().map(|s| s.position).collect();
    match cfg.kind {
        Kind::Warehouse => {
            shelves(&mut rng, &mut plan);
            furnish(&mut rng, &mut plan, 0..2);
        }
        Kind::Hall => furnish(&mut rng, &mut plan, 0..4),
        Kind::Room => furnish(&mut rng, &mut plan, 0..5),
        Kind::House | Kind::Office => furnish(&mut rng, &mut plan, 0..3),
    }
    Ok(plan.into_spec(cfg, starts))
}

fn kind_salt(kind: Kind) -> u64 {
    match kind {
        Kind::Room => 0x5151_0001,
        Kind::House => 0x5151_0002,
        Kind::Office => 0x5151_0003,
        Kind::Hall => 0x5151_0004,
        Kind::Warehouse => 0x5151_0005,
    }
}

/// A room of the plan.
#[derive(Debug, Clone)]
struct PRoom {
    min: Vec2,
    max: Vec2,
    /// Corridors hold no obstacles.
    corridor: bool,
    prefix: &'static str,
}

/// A door: rooms `a`, `b`, the opening from `lo` to `hi` on the shared wall.
#[derive(Debug, Clone)]
struct PDoor {
    a: usize,
    b: usize,
    /// The wall: `vertical` means the line x = `c`, else y = `c`.
    vertical: bool,
    c: f64,
    lo: f64,
    hi: f64,
    /// A full-width opening (the two rooms are one space).
    open: bool,
}

impl PDoor {
    fn ends(&self) -> (Vec2, Vec2) {
        if self.vertical {
            ([self.c, self.lo], [self.c, self.hi])
        } else {
            ([self.lo, self.c], [self.hi, self.c])
        }
    }
}

#[derive(Debug, Clone)]
struct PObstacle {
    room: usize,
    points: Vec<Vec2>,
    shape: ShapeSpec,
}

#[derive(Debug, Clone, Default)]
struct Plan {
    rooms: Vec<PRoom>,
    doors: Vec<PDoor>,
    obstacles: Vec<PObstacle>,
    /// Points every obstacle keeps [`START_CLEAR_M`] from (the starts).
    keep_clear: Vec<Vec2>,
}

/// Distance every obstacle keeps from a start, metres.
const START_CLEAR_M: f64 = 1.0;

/// The wall two rectangles share: (vertical, line, lo, hi).
fn shared(a: &PRoom, b: &PRoom) -> Option<(bool, f64, f64, f64)> {
    const E: f64 = 1e-9;
    for vertical in [true, false] {
        let (across, along) = if vertical { (0, 1) } else { (1, 0) };
        let c = if (a.max[across] - b.min[across]).abs() < E {
            a.max[across]
        } else if (b.max[across] - a.min[across]).abs() < E {
            a.min[across]
        } else {
            continue;
        };
        let lo = a.min[along].max(b.min[along]);
        let hi = a.max[along].min(b.max[along]);
        if hi - lo > E {
            return Some((vertical, c, lo, hi));
        }
    }
    None
}

fn overlaps(a: &PRoom, b: &PRoom) -> bool {
    a.min[0] < b.max[0] - 1e-9
        && b.min[0] < a.max[0] - 1e-9
        && a.min[1] < b.max[1] - 1e-9
        && b.min[1] < a.max[1] - 1e-9
}

/// A multiple of 0.5 m from `lo` to `hi` (both multiples of 0.5).
fn half_steps(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let (a, b) = ((lo * 2.0).round() as i64, (hi * 2.0).round() as i64);
    if b <= a {
        return lo;
    }
    rng.random_range(a..=b) as f64 * 0.5
}

/// A uniform draw from `lo` to `hi`, or `lo` where the range is empty.
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

fn round_to(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

impl Plan {
    fn one_room(w: f64, h: f64) -> Self {
        Plan {
            rooms: vec![PRoom {
                min: [0.0, 0.0],
                max: [w, h],
                corridor: false,
                prefix: "r",
            }],
            ..Plan::default()
        }
    }

    fn has_door(&self, a: usize, b: usize) -> bool {
        self.doors
            .iter()
            .any(|d| (d.a == a && d.b == b) || (d.a == b && d.b == a))
    }

    /// A door between rooms `a` and `b` on their shared wall (1.0 to 2.0 m, anywhere on it),
    /// or a full-width opening; false if the wall is too short for a door.
    fn add_door(&mut self, rng: &mut ChaCha8Rng, a: usize, b: usize, open: bool) -> bool {
        let Some((vertical, c, lo, hi)) = shared(&self.rooms[a], &self.rooms[b]) else {
            return false;
        };
        if open {
            self.doors.push(PDoor {
                a,
                b,
                vertical,
                c,
                lo,
                hi,
                open: true,
            });
            return true;
        }
        let room_for = hi - lo - 2.0 * JAMB_M;
        if room_for < DOOR_WIDTH_M.0 {
            return false;
        }
        let widest = DOOR_WIDTH_M.1.min(room_for);
        let steps = ((widest - DOOR_WIDTH_M.0) / 0.1 + 1e-9).floor() as u32;
        let w = DOOR_WIDTH_M.0 + 0.1 * f64::from(rng.random_range(0..=steps));
        let (c_lo, c_hi) = (lo + JAMB_M + w / 2.0, hi - JAMB_M - w / 2.0);
        let centre = if c_hi - c_lo < 0.05 {
            0.5 * (c_lo + c_hi)
        } else {
            // Beside a corner one time in four, else anywhere.
            match rng.random_range(0..8u32) {
                0 => c_lo,
                1 => c_hi,
                _ => rng.random_range(c_lo..=c_hi),
            }
        };
        let centre = round_to(centre, 0.05).min(c_hi).max(c_lo);
        self.doors.push(PDoor {
            a,
            b,
            vertical,
            c,
            lo: centre - w / 2.0,
            hi: centre + w / 2.0,
            open: false,
        });
        true
    }

    /// Whether every room can be reached from room 0 through the doors.
    fn connected(&self) -> bool {
        let n = self.rooms.len();
        let mut seen = vec![false; n];
        let mut stack = vec![0usize];
        seen[0] = true;
        while let Some(r) = stack.pop() {
            for d in &self.doors {
                for (x, y) in [(d.a, d.b), (d.b, d.a)] {
                    if x == r && !seen[y] {
                        seen[y] = true;
                        stack.push(y);
                    }
                }
            }
        }
        seen.iter().all(|&s| s)
    }

    /// Doors joining every room: a random spanning tree of the walls long enough for a door
    /// (an opening where `open_p` says and the wall is a whole side of one room), and each
    /// other such wall with probability `extra_p`. False if the rooms cannot all be joined.
    fn join(&mut self, rng: &mut ChaCha8Rng, open_p: f64, extra_p: f64) -> bool {
        let n = self.rooms.len();
        let mut edges = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                if let Some((_, _, lo, hi)) = shared(&self.rooms[a], &self.rooms[b])
                    && hi - lo - 2.0 * JAMB_M >= DOOR_WIDTH_M.0
                {
                    edges.push((a, b, hi - lo));
                }
            }
        }
        // Shuffle (Fisher-Yates) for a random tree.
        for i in (1..edges.len()).rev() {
            let j = rng.random_range(0..=i);
            edges.swap(i, j);
        }
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], x: usize) -> usize {
            let mut x = x;
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let mut rest = Vec::new();
        for (a, b, len) in edges {
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra == rb {
                rest.push((a, b));
                continue;
            }
            parent[ra] = rb;
            let whole_side = |r: &PRoom| {
                let s = r.max[0] - r.min[0];
                let t = r.max[1] - r.min[1];
                (len - s).abs() < 1e-9 || (len - t).abs() < 1e-9
            };
            let open = !self.rooms[a].corridor
                && !self.rooms[b].corridor
                && (whole_side(&self.rooms[a]) || whole_side(&self.rooms[b]))
                && rng.random_bool(open_p);
            self.add_door(rng, a, b, open);
        }
        for (a, b) in rest {
            if rng.random_bool(extra_p) && !self.has_door(a, b) {
                self.add_door(rng, a, b, false);
            }
        }
        self.connected()
    }

    fn into_spec(self, cfg: &GenConfig, starts: Vec<StartPoseSpec>) -> MapSpec {
        let ids: Vec<String> = {
            let mut counts = std::collections::BTreeMap::<&str, usize>::new();
            self.rooms
                .iter()
                .map(|r| {
                    let k = counts.entry(r.prefix).or_insert(0);
                    *k += 1;
                    format!("{}{}", r.prefix, *k - 1)
                })
                .collect()
        };
        let rooms = self
            .rooms
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let n = self.obstacles.iter().filter(|o| o.room == i).count();
                RoomSpec {
                    id: ids[i].clone(),
                    min: r.min,
                    max: r.max,
                    kind: match n {
                        0 => RoomKind::Empty,
                        1 => RoomKind::OneObstacle,
                        _ => RoomKind::General,
                    },
                }
            })
            .collect();
        let doors = self
            .doors
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let mid = round_to(0.5 * (d.lo + d.hi), 0.01);
                DoorSpec {
                    id: format!("{}{i}", if d.open { "open" } else { "d" }),
                    rooms: [ids[d.a].clone(), ids[d.b].clone()],
                    center: if d.vertical { [d.c, mid] } else { [mid, d.c] },
                    width_m: round_to(d.hi - d.lo, 0.01),
                }
            })
            .collect();
        let obstacles = self
            .obstacles
            .into_iter()
            .enumerate()
            .map(|(i, o)| ObstacleSpec {
                id: format!("o{i}"),
                shape: o.shape,
            })
            .collect();
        MapSpec {
            name: format!("gen-{}-{}", cfg.kind.as_str(), cfg.seed),
            description: format!(
                "Generated: scoutflow map generate --kind {} --seed {}{}{} ({} block).",
                cfg.kind.as_str(),
                cfg.seed,
                cfg.rooms.map_or(String::new(), |r| format!(" --rooms {r}")),
                cfg.starts
                    .map_or(String::new(), |s| format!(" --starts {s}")),
                if HELD_OUT_SEEDS.contains(&cfg.seed) {
                    "held-out"
                } else if TRAINING_SEEDS.contains(&cfg.seed) {
                    "training"
                } else {
                    "outside both seed"
                }
            ),
            wall_thickness_m: WALL_M,
            max_room_size_m: ROOM_SIDE_M.1,
            rooms,
            walls: Vec::new(),
            obstacles,
            doors,
            starts,
        }
    }
}

fn room_plan(rng: &mut ChaCha8Rng) -> Option<Plan> {
    let w = half_steps(rng, ROOM_SIDE_M.0, ROOM_SIDE_M.1);
    let h = half_steps(rng, ROOM_SIDE_M.0, ROOM_SIDE_M.1);
    Some(Plan::one_room(w, h))
}

/// A rectangle split in two along its longer side, both parts at least 3 m.
fn split(rng: &mut ChaCha8Rng, r: &PRoom) -> Option<(PRoom, PRoom)> {
    let (w, h) = (r.max[0] - r.min[0], r.max[1] - r.min[1]);
    let axis = if (w - h).abs() < 1e-9 {
        rng.random_range(0..2usize)
    } else if w > h {
        0
    } else {
        1
    };
    let len = if axis == 0 { w } else { h };
    if len < 2.0 * ROOM_SIDE_M.0 - 1e-9 {
        return None;
    }
    let at = r.min[axis] + half_steps(rng, ROOM_SIDE_M.0, len - ROOM_SIDE_M.0);
    let (mut a, mut b) = (r.clone(), r.clone());
    a.max[axis] = at;
    b.min[axis] = at;
    Some((a, b))
}

fn house_plan(rng: &mut ChaCha8Rng, rooms: Option<usize>) -> Option<Plan> {
    let k = rooms.unwrap_or_else(|| rng.random_range(3..=10));
    // About 20 to 45 square metres a room.
    let area = k as f64 * rng.random_range(20.0..45.0);
    let aspect: f64 = rng.random_range(0.6..1.6);
    let w = round_to((area * aspect).sqrt(), 0.5).clamp(3.0, 40.0);
    let h = round_to(area / w, 0.5).clamp(3.0, 40.0);
    let mut parts = vec![PRoom {
        min: [0.0, 0.0],
        max: [w, h],
        corridor: false,
        prefix: "r",
    }];
    loop {
        // Too large for a sub-map: must split; else split the largest while rooms are wanted.
        let too_big = parts.iter().position(|r| {
            r.max[0] - r.min[0] > ROOM_SIDE_M.1 + 1e-9 || r.max[1] - r.min[1] > ROOM_SIDE_M.1 + 1e-9
        });
        let pick = match too_big {
            Some(i) => i,
            None if parts.len() < k => {
                let mut order: Vec<usize> = (0..parts.len()).collect();
                order.sort_by(|&a, &b| {
                    let area = |r: &PRoom| (r.max[0] - r.min[0]) * (r.max[1] - r.min[1]);
                    area(&parts[b]).total_cmp(&area(&parts[a])).then(a.cmp(&b))
                });
                match order.into_iter().find(|&i| {
                    let r = &parts[i];
                    (r.max[0] - r.min[0]).max(r.max[1] - r.min[1]) >= 2.0 * ROOM_SIDE_M.0 - 1e-9
                }) {
                    Some(i) => i,
                    None => break,
                }
            }
            None => break,
        };
        let (a, b) = split(rng, &parts[pick])?;
        parts[pick] = a;
        parts.push(b);
    }
    let mut plan = Plan {
        rooms: parts,
        ..Plan::default()
    };
    plan.join(rng, 0.2, 0.25).then_some(plan)
}

/// `total` (a multiple of 0.5) cut into widths of 3 to 6 m.
fn widths(rng: &mut ChaCha8Rng, total: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut rest = total;
    while rest > 6.0 + 1e-9 {
        let hi = 6.0f64.min(rest - 3.0);
        let w = half_steps(rng, 3.0, hi);
        out.push(w);
        rest -= w;
    }
    if rest >= 3.0 - 1e-9 {
        out.push(rest);
    } else if let Some(last) = out.last_mut() {
        *last += rest;
    }
    out
}

fn office_plan(rng: &mut ChaCha8Rng, rooms: Option<usize>) -> Option<Plan> {
    let k = rooms.unwrap_or_else(|| rng.random_range(4..=12)).max(2);
    let both_sides = k >= 5 && rng.random_bool(0.7);
    let offices = k.saturating_sub(1).max(1);
    let per_side = if both_sides {
        offices.div_ceil(2)
    } else {
        offices
    };
    let length = round_to(per_side as f64 * rng.random_range(3.5..5.5), 0.5).max(3.0);
    let cw = [2.0, 2.5, 3.0][rng.random_range(0..3usize)];
    let mut plan = Plan::default();
    // Corridor sub-maps of at most 10 m, joined by full-width openings.
    let n_seg = (length / ROOM_SIDE_M.1).ceil().max(1.0) as usize;
    let mut x = 0.0;
    for s in 0..n_seg {
        let end = if s + 1 == n_seg {
            length
        } else {
            round_to(length * (s + 1) as f64 / n_seg as f64, 0.5)
        };
        plan.rooms.push(PRoom {
            min: [x, 0.0],
            max: [end, cw],
            corridor: true,
            prefix: "corridor",
        });
        if s > 0 {
            plan.add_door(rng, s - 1, s, true);
        }
        x = end;
    }
    let sides: &[bool] = if both_sides { &[true, false] } else { &[true] };
    for &top in sides {
        let mut x = 0.0;
        let row_start = plan.rooms.len();
        for w in widths(rng, length) {
            let depth = half_steps(rng, 3.0, 8.0);
            let (y0, y1) = if top { (cw, cw + depth) } else { (-depth, 0.0) };
            plan.rooms.push(PRoom {
                min: [x, y0],
                max: [x + w, y1],
                corridor: false,
                prefix: "office",
            });
            x += w;
        }
        // Each office's door to the corridor sub-map it shares most wall with.
        for o in row_start..plan.rooms.len() {
            let best = (0..n_seg)
                .filter_map(|s| {
                    shared(&plan.rooms[o], &plan.rooms[s]).map(|(_, _, lo, hi)| (s, hi - lo))
                })
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
            if let Some((s, _)) = best {
                plan.add_door(rng, o, s, false);
            }
            if o > row_start && rng.random_bool(0.2) {
                plan.add_door(rng, o - 1, o, false);
            }
        }
    }
    plan.connected().then_some(plan)
}

fn hall_plan(rng: &mut ChaCha8Rng, rooms: Option<usize>, warehouse: bool) -> Option<Plan> {
    let w = half_steps(rng, 12.0, 30.0);
    let h = half_steps(rng, 10.0, 20.0);
    let (nx, ny) = (
        (w / ROOM_SIDE_M.1).ceil() as usize,
        (h / ROOM_SIDE_M.1).ceil() as usize,
    );
    let cut = |n: usize, len: f64, i: usize| {
        if i == n {
            len
        } else {
            round_to(len * i as f64 / n as f64, 0.5)
        }
    };
    // One corner left out (an L-shaped hall) where the grid has one to spare.
    let skip = (!warehouse && nx * ny >= 3 && rng.random_bool(0.5))
        .then(|| [(0, 0), (nx - 1, 0), (0, ny - 1), (nx - 1, ny - 1)][rng.random_range(0..4usize)]);
    let mut plan = Plan::default();
    let mut index = vec![vec![None; ny]; nx];
    for (i, column) in index.iter_mut().enumerate() {
        for (j, slot) in column.iter_mut().enumerate() {
            if skip == Some((i, j)) {
                continue;
            }
            *slot = Some(plan.rooms.len());
            plan.rooms.push(PRoom {
                min: [cut(nx, w, i), cut(ny, h, j)],
                max: [cut(nx, w, i + 1), cut(ny, h, j + 1)],
                corridor: false,
                prefix: "hall",
            });
        }
    }
    for i in 0..nx {
        for j in 0..ny {
            let Some(a) = index[i][j] else { continue };
            if let Some(b) = index.get(i + 1).and_then(|c| c[j]) {
                plan.add_door(rng, a, b, true);
            }
            if let Some(b) = index[i].get(j + 1).copied().flatten() {
                plan.add_door(rng, a, b, true);
            }
        }
    }
    let hall = plan.rooms.len();
    // Side rooms behind doors, up to the rooms wanted (or 0 to 3).
    let side = match rooms {
        Some(k) => k.saturating_sub(hall),
        None => rng.random_range(0..=3),
    };
    let mut tries = 0;
    while plan.rooms.len() < hall + side && tries < 200 {
        tries += 1;
        let a = rng.random_range(0..hall);
        let r = plan.rooms[a].clone();
        let depth = half_steps(rng, 3.0, 8.0);
        let span = half_steps(rng, 3.0, 8.0);
        let cand = match rng.random_range(0..4u32) {
            0 => {
                let x0 = half_steps(rng, r.min[0] - span + 1.5, r.max[0] - 1.5);
                PRoom {
                    min: [x0, r.max[1]],
                    max: [x0 + span, r.max[1] + depth],
                    ..r.clone()
                }
            }
            1 => {
                let x0 = half_steps(rng, r.min[0] - span + 1.5, r.max[0] - 1.5);
                PRoom {
                    min: [x0, r.min[1] - depth],
                    max: [x0 + span, r.min[1]],
                    ..r.clone()
                }
            }
            2 => {
                let y0 = half_steps(rng, r.min[1] - span + 1.5, r.max[1] - 1.5);
                PRoom {
                    min: [r.max[0], y0],
                    max: [r.max[0] + depth, y0 + span],
                    ..r.clone()
                }
            }
            _ => {
                let y0 = half_steps(rng, r.min[1] - span + 1.5, r.max[1] - 1.5);
                PRoom {
                    min: [r.min[0] - depth, y0],
                    max: [r.min[0], y0 + span],
                    ..r.clone()
                }
            }
        };
        let cand = PRoom {
            prefix: "room",
            ..cand
        };
        if plan.rooms.iter().any(|o| overlaps(o, &cand)) {
            continue;
        }
        plan.rooms.push(cand);
        let new = plan.rooms.len() - 1;
        if !plan.add_door(rng, a, new, false) {
            plan.rooms.pop();
        }
    }
    plan.connected().then_some(plan)
}

// ---- obstacles ----

fn cross(o: Vec2, a: Vec2, b: Vec2) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn segments_cross(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Whether `p` lies inside (or on) the convex polygon `poly`; false for fewer than three
/// vertices or a polygon of no area.
fn inside_convex(p: Vec2, poly: &[Vec2]) -> bool {
    let n = poly.len();
    if n < 3 {
        return false;
    }
    let mut sign = 0.0f64;
    for i in 0..n {
        let c = cross(poly[i], poly[(i + 1) % n], p);
        if c.abs() < 1e-12 {
            continue;
        }
        if sign == 0.0 {
            sign = c.signum();
        } else if c.signum() != sign {
            return false;
        }
    }
    sign != 0.0
}

/// Distance from `p` to the convex polygon `poly` (0 inside it).
fn point_poly_distance(p: Vec2, poly: &[Vec2]) -> f64 {
    if inside_convex(p, poly) {
        return 0.0;
    }
    (0..poly.len())
        .map(|i| dist_point_segment(p, poly[i], poly[(i + 1) % poly.len()]))
        .fold(f64::INFINITY, f64::min)
}

/// Distance between two convex polygons (0 where they touch or overlap).
fn poly_distance(a: &[Vec2], b: &[Vec2]) -> f64 {
    if a.iter().any(|&p| inside_convex(p, b)) || b.iter().any(|&p| inside_convex(p, a)) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for i in 0..a.len() {
        let (p, q) = (a[i], a[(i + 1) % a.len()]);
        for j in 0..b.len() {
            let (r, s) = (b[j], b[(j + 1) % b.len()]);
            if segments_cross(p, q, r, s) {
                return 0.0;
            }
            best = best
                .min(dist_point_segment(p, r, s))
                .min(dist_point_segment(r, p, q));
        }
    }
    best
}

fn poly_segment_distance(poly: &[Vec2], a: Vec2, b: Vec2) -> f64 {
    poly_distance(poly, &[a, b])
}

fn round_pt(p: Vec2) -> Vec2 {
    [round_to(p[0], 0.01), round_to(p[1], 0.01)]
}

impl Plan {
    /// Whether `points` (a convex obstacle in room `room`) keeps its distances: inside the room
    /// less `wall_gap` from its walls (less [`GAP_M`] from an opening, whatever `wall_gap`),
    /// [`DOOR_ZONE_M`] from every door and [`GAP_M`] from every other obstacle.
    fn fits(&self, room: usize, points: &[Vec2], wall_gap: f64) -> bool {
        let r = &self.rooms[room];
        let inner = WALL_M / 2.0 + wall_gap;
        if !points.iter().all(|p| {
            p[0] >= r.min[0] + inner - 1e-9
                && p[0] <= r.max[0] - inner + 1e-9
                && p[1] >= r.min[1] + inner - 1e-9
                && p[1] <= r.max[1] - inner + 1e-9
        }) {
            return false;
        }
        for d in &self.doors {
            let (a, b) = d.ends();
            let need = if d.open { GAP_M } else { DOOR_ZONE_M };
            if poly_segment_distance(points, a, b) < need {
                return false;
            }
        }
        if self
            .keep_clear
            .iter()
            .any(|&p| point_poly_distance(p, points) < START_CLEAR_M)
        {
            return false;
        }
        self.obstacles
            .iter()
            .all(|o| poly_distance(points, &o.points) >= GAP_M)
    }

    fn try_add(&mut self, room: usize, shape: ShapeSpec, wall_gap: f64) -> bool {
        let points = match &shape {
            ShapeSpec::Box {
                center,
                size,
                yaw_rad,
            } => box_corners(*center, *size, *yaw_rad),
            ShapeSpec::Polygon { points } => points.clone(),
        };
        if !self.fits(room, &points, wall_gap) {
            return false;
        }
        self.obstacles.push(PObstacle {
            room,
            points,
            shape,
        });
        true
    }
}

/// A random obstacle shape (box, rotated box or convex polygon) centred at `c`, at most
/// `max_extent` across.
fn random_shape(rng: &mut ChaCha8Rng, c: Vec2, max_extent: f64) -> ShapeSpec {
    let top = max_extent.clamp(0.4, 2.5);
    let c = round_pt(c);
    match rng.random_range(0..3u32) {
        0 => ShapeSpec::Box {
            center: c,
            size: [
                round_to(rng.random_range(0.4..=top), 0.05),
                round_to(rng.random_range(0.4..=top), 0.05),
            ],
            yaw_rad: 0.0,
        },
        1 => ShapeSpec::Box {
            center: c,
            size: [
                round_to(rng.random_range(0.4..=top), 0.05),
                round_to(rng.random_range(0.4..=top), 0.05),
            ],
            yaw_rad: round_to(rng.random_range(0.1..3.0), 0.01),
        },
        _ => {
            // Vertices on a circle, at least 0.4 rad apart: convex by construction.
            let n = rng.random_range(3..=7usize);
            let radius = rng.random_range(0.3..=(top / 2.0).max(0.31));
            let mut angles: Vec<f64> = Vec::with_capacity(n);
            let mut tries = 0;
            while angles.len() < n && tries < 200 {
                tries += 1;
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                let gap = |b: f64| {
                    let d = (a - b).rem_euclid(std::f64::consts::TAU);
                    d.min(std::f64::consts::TAU - d)
                };
                if angles.iter().all(|&b| gap(b) >= 0.4) {
                    angles.push(a);
                }
            }
            if angles.len() < 3 {
                angles = vec![0.0, 2.1, 4.2];
            }
            angles.sort_by(f64::total_cmp);
            ShapeSpec::Polygon {
                points: angles
                    .iter()
                    .map(|a| round_pt([c[0] + radius * a.cos(), c[1] + radius * a.sin()]))
                    .collect(),
            }
        }
    }
}

/// Obstacles in every room that is not a corridor: `per_room` of them each (free-standing
/// shapes, a cluster, furniture along a wall), each placed where it keeps its distances or left
/// out.
fn furnish(rng: &mut ChaCha8Rng, plan: &mut Plan, per_room: Range<usize>) {
    for room in 0..plan.rooms.len() {
        if plan.rooms[room].corridor {
            continue;
        }
        let count = rng.random_range(per_room.clone());
        for _ in 0..count {
            let r = plan.rooms[room].clone();
            let (w, h) = (r.max[0] - r.min[0], r.max[1] - r.min[1]);
            match rng.random_range(0..4u32) {
                // Furniture along a wall: a box against its inner surface.
                0 => {
                    let depth = round_to(rng.random_range(0.5..=0.8), 0.05);
                    let long = round_to(rng.random_range(1.0..=3.0), 0.05);
                    let s = WALL_M / 2.0 + 0.02;
                    let (center, size) = match rng.random_range(0..4u32) {
                        0 => (
                            [
                                uniform(rng, r.min[0] + long / 2.0 + s, r.max[0] - long / 2.0 - s),
                                r.min[1] + s + depth / 2.0,
                            ],
                            [long, depth],
                        ),
                        1 => (
                            [
                                uniform(rng, r.min[0] + long / 2.0 + s, r.max[0] - long / 2.0 - s),
                                r.max[1] - s - depth / 2.0,
                            ],
                            [long, depth],
                        ),
                        2 => (
                            [
                                r.min[0] + s + depth / 2.0,
                                uniform(rng, r.min[1] + long / 2.0 + s, r.max[1] - long / 2.0 - s),
                            ],
                            [depth, long],
                        ),
                        _ => (
                            [
                                r.max[0] - s - depth / 2.0,
                                uniform(rng, r.min[1] + long / 2.0 + s, r.max[1] - long / 2.0 - s),
                            ],
                            [depth, long],
                        ),
                    };
                    let shape = ShapeSpec::Box {
                        center: round_pt(center),
                        size,
                        yaw_rad: 0.0,
                    };
                    plan.try_add(room, shape, 0.0);
                }
                // A cluster: two or three shapes close together (gaps of GAP_M to 1.8 m).
                1 => {
                    let c = [
                        rng.random_range(r.min[0]..r.max[0]),
                        rng.random_range(r.min[1]..r.max[1]),
                    ];
                    let n = rng.random_range(2..=3u32);
                    for _ in 0..n {
                        let p = [
                            c[0] + rng.random_range(-2.0..2.0),
                            c[1] + rng.random_range(-2.0..2.0),
                        ];
                        let shape = random_shape(rng, p, 0.9);
                        plan.try_add(room, shape, GAP_M);
                    }
                }
                // A free-standing shape.
                _ => {
                    let room_for = (w.min(h) - 2.0 * GAP_M - WALL_M).max(0.4);
                    // A centre where a shape of its extent can keep its gaps; a few tries.
                    let keep = GAP_M + WALL_M / 2.0;
                    for _ in 0..8 {
                        let extent = uniform(rng, 0.4, room_for.min(2.5));
                        let c = [
                            uniform(
                                rng,
                                r.min[0] + keep + extent / 2.0,
                                r.max[0] - keep - extent / 2.0,
                            ),
                            uniform(
                                rng,
                                r.min[1] + keep + extent / 2.0,
                                r.max[1] - keep - extent / 2.0,
                            ),
                        ];
                        let shape = random_shape(rng, c, extent);
                        if plan.try_add(room, shape, GAP_M) {
                            break;
                        }
                    }
                }
            }
        }
    }
}

/// Rows of shelves (boxes 1 m deep, 2 to 4 m long, aisles of 2.0 to 2.6 m) in every hall sub-map.
fn shelves(rng: &mut ChaCha8Rng, plan: &mut Plan) {
    for room in 0..plan.rooms.len() {
        if plan.rooms[room].prefix != "hall" {
            continue;
        }
        let r = plan.rooms[room].clone();
        let along_x = rng.random_bool(0.5);
        let (a, b) = if along_x { (0, 1) } else { (1, 0) };
        let aisle = rng.random_range(2.0..=2.6);
        let depth = 1.0;
        let mut y = r.min[b] + WALL_M / 2.0 + GAP_M + depth / 2.0;
        while y + depth / 2.0 <= r.max[b] - WALL_M / 2.0 - GAP_M {
            let long = round_to(rng.random_range(2.0..=4.0), 0.5);
            let mut x = r.min[a] + WALL_M / 2.0 + GAP_M + long / 2.0;
            while x + long / 2.0 <= r.max[a] - WALL_M / 2.0 - GAP_M {
                let mut center = [0.0; 2];
                center[a] = x;
                center[b] = y;
                let mut size = [0.0; 2];
                size[a] = long;
                size[b] = depth;
                let shape = ShapeSpec::Box {
                    center: round_pt(center),
                    size,
                    yaw_rad: 0.0,
                };
                plan.try_add(room, shape, GAP_M);
                x += long + GAP_M + rng.random_range(0.0..1.0);
            }
            y += depth + aisle;
        }
    }
}

/// `n` starts: grid points of room 0 (then its neighbours, then any room) at least 0.9 m from
/// walls and obstacles and 1.2 m from each other, drawn in random order.
fn place_starts(rng: &mut ChaCha8Rng, plan: &Plan, n: usize) -> Vec<StartPoseSpec> {
    let mut order: Vec<usize> = vec![0];
    for d in &plan.doors {
        for (x, y) in [(d.a, d.b), (d.b, d.a)] {
            if x == 0 && !order.contains(&y) {
                order.push(y);
            }
        }
    }
    for r in 0..plan.rooms.len() {
        if !order.contains(&r) {
            order.push(r);
        }
    }
    let mut out: Vec<StartPoseSpec> = Vec::new();
    for room in order {
        let r = &plan.rooms[room];
        let mut cands = Vec::new();
        let m = 0.9 + WALL_M / 2.0;
        let mut x = (r.min[0] + m) * 2.0;
        x = x.ceil() / 2.0;
        while x <= r.max[0] - m + 1e-9 {
            let mut y = ((r.min[1] + m) * 2.0).ceil() / 2.0;
            while y <= r.max[1] - m + 1e-9 {
                let p = [x, y];
                let clear = plan
                    .obstacles
                    .iter()
                    .all(|o| point_poly_distance(p, &o.points) >= 0.9)
                    && plan.doors.iter().all(|d| {
                        let (a, b) = d.ends();
                        d.open || dist_point_segment(p, a, b) >= 0.9
                    });
                if clear {
                    cands.push(p);
                }
                y += 0.5;
            }
            x += 0.5;
        }
        for i in (1..cands.len()).rev() {
            let j = rng.random_range(0..=i);
            cands.swap(i, j);
        }
        for p in cands {
            if out.len() >= n {
                return out;
            }
            if out
                .iter()
                .all(|s| (s.position[0] - p[0]).hypot(s.position[1] - p[1]) >= 1.2)
            {
                out.push(StartPoseSpec {
                    position: p,
                    yaw_rad: round_to(
                        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                        0.01,
                    ),
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_seed_one_map() {
        for kind in Kind::ALL {
            let a = generate(&GenConfig::new(42, kind)).unwrap();
            let b = generate(&GenConfig::new(42, kind)).unwrap();
            assert_eq!(a, b, "{kind:?}");
            let c = generate(&GenConfig::new(43, kind)).unwrap();
            assert_ne!(a, c, "{kind:?}");
        }
    }

    #[test]
    fn polygon_distances() {
        let a = box_corners([0.0, 0.0], [2.0, 2.0], 0.0);
        let b = box_corners([4.0, 0.0], [2.0, 2.0], 0.0);
        assert!((poly_distance(&a, &b) - 2.0).abs() < 1e-12);
        // A plus sign: no vertex inside the other, the edges cross.
        let h = box_corners([0.0, 0.0], [4.0, 1.0], 0.0);
        let v = box_corners([0.0, 0.0], [1.0, 4.0], 0.0);
        assert_eq!(poly_distance(&h, &v), 0.0);
        assert!((poly_segment_distance(&a, [3.0, -5.0], [3.0, 5.0]) - 2.0).abs() < 1e-12);
        assert_eq!(point_poly_distance([0.5, 0.5], &a), 0.0);
        assert!((point_poly_distance([3.0, 0.0], &a) - 2.0).abs() < 1e-12);
        assert!(!inside_convex(
            [0.0, 0.0],
            &[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
        ));
    }

    #[test]
    fn bad_counts_are_refused() {
        assert!(matches!(
            generate(&GenConfig::new(1, Kind::House).with_starts(9)),
            Err(GenError::Starts(9))
        ));
        assert!(matches!(
            generate(&GenConfig::new(1, Kind::House).with_rooms(0)),
            Err(GenError::Rooms(0))
        ));
    }
}
