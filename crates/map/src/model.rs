//! The data model of a map file (what `serde` reads) and the derived, validated [`Map`].

use serde::{Deserialize, Serialize};

/// A 2-D point or vector in the world frame, metres.
pub type Vec2 = [f64; 2];

/// The kind of a room: picks the search policy the local planner uses there.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum RoomKind {
    /// No obstacle inside the room.
    #[default]
    Empty,
    /// One obstacle inside the room.
    OneObstacle,
    /// Anything else: a general policy is used.
    General,
}

impl RoomKind {
    /// The name used in map files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            RoomKind::Empty => "empty",
            RoomKind::OneObstacle => "one-obstacle",
            RoomKind::General => "general",
        }
    }
}

/// One room (sub-map): an axis-aligned rectangle whose corners lie on the 0.5 m cell grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomSpec {
    /// Unique identifier, used by doors and in reports (for example `"r0"`, `"hall"`).
    pub id: String,
    /// Lower-left corner (minimum x and y), metres.
    pub min: Vec2,
    /// Upper-right corner (maximum x and y), metres.
    pub max: Vec2,
    /// What the room holds; picks the search policy. Defaults to `empty`.
    #[serde(default)]
    pub kind: RoomKind,
}

/// An extra wall segment (room boundaries are walls already, see [`MapSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Unique identifier, used in error messages.
    pub id: String,
    /// One end of the wall's centre line, metres.
    pub from: Vec2,
    /// The other end of the wall's centre line, metres.
    pub to: Vec2,
}

/// The shape of an obstacle.
///
/// In a file it is a mapping with exactly one key, `box` or `polygon`
/// (`shape: {box: {center: [5, 5], size: [2, 2]}}`), the same in YAML and JSON (serde's
/// derived YAML form would be a `!box` tag, which JSON-schema tools cannot read).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "crate::shape_repr::ShapeRepr",
    into = "crate::shape_repr::ShapeRepr"
)]
pub enum ShapeSpec {
    /// A rectangle of `size` (x, y) metres centred at `center`, rotated by `yaw_rad`.
    Box {
        /// Centre, metres.
        center: Vec2,
        /// Full side lengths along the box's own x and y, metres.
        size: Vec2,
        /// Rotation counter-clockwise, radians. Defaults to 0.
        #[serde(default)]
        yaw_rad: f64,
    },
    /// A convex polygon, vertices in counter-clockwise or clockwise order.
    Polygon {
        /// The vertices, metres; at least three.
        points: Vec<Vec2>,
    },
}

/// An obstacle: a solid the vehicle must not touch and whose cells are not explorable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Unique identifier, used in error messages.
    pub id: String,
    /// The solid's shape.
    pub shape: ShapeSpec,
}

/// A door: an opening in the wall two rooms share.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorSpec {
    /// Unique identifier, used in error messages.
    pub id: String,
    /// The two rooms the door joins, by room id.
    pub rooms: [String; 2],
    /// The middle of the opening; must lie on the shared wall, metres.
    pub center: Vec2,
    /// Width of the opening along the wall, metres. A width equal to the shared wall's length
    /// makes the two rooms one open space (a hall split into sub-maps).
    pub width_m: f64,
}

/// A start pose for one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartPoseSpec {
    /// Position, metres.
    pub position: Vec2,
    /// Heading, radians counter-clockwise from +x. Defaults to 0.
    #[serde(default)]
    pub yaw_rad: f64,
}

fn default_wall_thickness() -> f64 {
    0.1
}

fn default_max_room_size() -> f64 {
    10.0
}

/// A map file as written by a person. [`crate::Map`] is its validated form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// Short name, used in reports.
    pub name: String,
    /// What the map is and where it comes from.
    #[serde(default)]
    pub description: String,
    /// Thickness of every wall, metres, centred on the wall's line. Defaults to 0.1.
    #[serde(default = "default_wall_thickness")]
    pub wall_thickness_m: f64,
    /// The largest side a room may have, metres. Defaults to 10 (the paper's sub-map size).
    #[serde(default = "default_max_room_size")]
    pub max_room_size_m: f64,
    /// The rooms. Every room edge is a wall, except where a door opens it.
    pub rooms: Vec<RoomSpec>,
    /// Extra wall segments inside or between rooms.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Doors between adjoining rooms.
    #[serde(default)]
    pub doors: Vec<DoorSpec>,
    /// Start poses, one per vehicle, at most 64 (the largest swarm).
    pub starts: Vec<StartPoseSpec>,
}

/// A room of a validated map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Room {
    /// Position in [`Map::rooms`]; the room's number in the room graph and in observations.
    pub index: usize,
    /// The identifier from the file.
    pub id: String,
    /// Lower-left corner, metres.
    pub min: Vec2,
    /// Upper-right corner, metres.
    pub max: Vec2,
    /// What the room holds.
    pub kind: RoomKind,
}

impl Room {
    /// Side lengths (x, y), metres.
    pub fn size(&self) -> Vec2 {
        [self.max[0] - self.min[0], self.max[1] - self.min[1]]
    }

    /// Length of the diagonal, metres (the exploration observation of an empty sector).
    pub fn diagonal_m(&self) -> f64 {
        let [w, h] = self.size();
        w.hypot(h)
    }

    /// Whether `p` lies inside the rectangle or on its boundary.
    pub fn contains(&self, p: Vec2) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }

    /// Centre of the rectangle, metres.
    pub fn center(&self) -> Vec2 {
        [
            0.5 * (self.min[0] + self.max[0]),
            0.5 * (self.min[1] + self.max[1]),
        ]
    }
}

/// Where a wall segment of a validated map came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum WallSource {
    /// Part of the boundary of the room with this index (shared boundaries are listed once, under
    /// the lower index).
    RoomEdge(usize),
    /// An extra wall from the file, by id.
    Extra(String),
}

/// A wall segment of a validated map: the centre line of a wall of thickness
/// [`Map::wall_thickness_m`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Wall {
    /// One end, metres.
    pub from: Vec2,
    /// The other end, metres.
    pub to: Vec2,
    /// Where it came from.
    pub source: WallSource,
}

/// An obstacle of a validated map: a convex polygon.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Obstacle {
    /// The identifier from the file.
    pub id: String,
    /// Vertices in counter-clockwise order, metres (boxes are converted to four vertices).
    pub polygon: Vec<Vec2>,
}

/// A door of a validated map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Door {
    /// The identifier from the file.
    pub id: String,
    /// The two rooms it joins, by index, lower index first.
    pub rooms: [usize; 2],
    /// One end of the opening on the shared wall, metres.
    pub from: Vec2,
    /// The other end of the opening, metres.
    pub to: Vec2,
}

/// A start pose of a validated map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartPose {
    /// Position, metres.
    pub position: Vec2,
    /// Heading, radians.
    pub yaw_rad: f64,
}

/// A validated map: every invariant the loader checks holds (see `maps/README.md`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Map {
    /// Short name.
    pub name: String,
    /// Description from the file.
    pub description: String,
    /// Wall thickness, metres.
    pub wall_thickness_m: f64,
    /// Largest side a room may have, metres.
    pub max_room_size_m: f64,
    /// Rooms, in file order.
    pub rooms: Vec<Room>,
    /// Every wall segment: room boundaries with the door openings cut out, then extra walls.
    pub walls: Vec<Wall>,
    /// Obstacles, in file order.
    pub obstacles: Vec<Obstacle>,
    /// Doors, in file order.
    pub doors: Vec<Door>,
    /// For each room index, the sorted indices of the rooms a door joins it to.
    pub adjacency: Vec<Vec<usize>>,
    /// Start poses, in file order.
    pub starts: Vec<StartPose>,
}

impl Map {
    /// The smallest axis-aligned rectangle holding every room: (min, max), metres.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for r in &self.rooms {
            for k in 0..2 {
                min[k] = min[k].min(r.min[k]);
                max[k] = max[k].max(r.max[k]);
            }
        }
        (min, max)
    }

    /// The index of the first room whose rectangle contains `p`, if any.
    pub fn room_at(&self, p: Vec2) -> Option<usize> {
        self.rooms.iter().position(|r| r.contains(p))
    }

    /// The index of the room with this id, if any.
    pub fn room_index(&self, id: &str) -> Option<usize> {
        self.rooms.iter().position(|r| r.id == id)
    }
}

/// The edge length of a map cell, metres (the paper's 0.5 m).
pub const CELL_SIZE_M: f64 = 0.5;

impl MapSpec {
    /// A map of one room from (0, 0) to `size`, of `kind`, with these obstacles and one start
    /// position (generated rooms for training and data collection; validate with
    /// [`Map::from_spec`](crate::Map::from_spec)).
    pub fn single_room(
        name: String,
        size: Vec2,
        kind: RoomKind,
        obstacles: Vec<ObstacleSpec>,
        start: Vec2,
    ) -> Self {
        Self {
            name,
            description: String::new(),
            wall_thickness_m: default_wall_thickness(),
            max_room_size_m: default_max_room_size(),
            rooms: vec![RoomSpec {
                id: "room".into(),
                min: [0.0, 0.0],
                max: size,
                kind,
            }],
            walls: Vec::new(),
            obstacles,
            doors: Vec::new(),
            starts: vec![StartPoseSpec {
                position: start,
                yaw_rad: 0.0,
            }],
        }
    }
}
