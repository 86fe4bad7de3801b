//! Building maps for Scoutflow: the data model of a map file, its loader and its validator.
//!
//! A map is a set of axis-aligned rectangular rooms (the paper's sub-maps), the walls that bound
//! them, obstacles (boxes or convex polygons), doors (openings in a shared wall that join two
//! rooms) and start poses. The file format is YAML, described in `maps/README.md` and by the JSON
//! schema `maps/map.schema.json`. Everything here is plain data: no geometry engine, no I/O
//! beyond reading the file in [`load_map`].
//!
//! Coordinates are world-frame metres (x right, y up), yaw in radians counter-clockwise from +x.
//!
//! ```
//! let text = "
//! name: one room
//! rooms:
//!   - {id: r0, min: [0, 0], max: [10, 10]}
//! starts:
//!   - {position: [5, 5]}
//! ";
//! let map = scoutflow_map::parse_map(text, "example.yaml").unwrap();
//! assert_eq!(map.walls.len(), 4);
//! assert_eq!(map.explorable_cells(0).len(), 400);
//! ```

mod error;
pub mod geom;
mod load;
mod model;
mod query;
mod shape_repr;
mod validate;
mod walls;

pub use error::{MapError, Problem};
pub use load::{load_map, parse_map};
pub use model::*;
pub use validate::{
    MAX_ELEMENTS, MAX_ROOM_SIZE_LIMIT_M, MAX_STARTS, MAX_WALL_THICKNESS_M, START_CLEARANCE_M,
};
