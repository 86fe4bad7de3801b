//! Building maps for Scoutflow: the data model of a map file, its loader and its validator.
//!
//! A map is a set of axis-aligned rectangular rooms (the paper's sub-maps), the walls that bound
//! them, obstacles (boxes or convex polygons), doors (openings in a shared wall that join two
//! rooms) and start poses. The file format is YAML, described in `maps/README.md` and by the JSON
//! schema `maps/map.schema.json`. Everything here is plain data: no geometry engine, no I/O
//! beyond reading the file in [`load_map`].
//!
//! Coordinates are world-frame metres (x right, y up), yaw in radians counter-clockwise from +x.

mod model;
pub use model::*;
