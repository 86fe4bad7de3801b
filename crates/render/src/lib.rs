//! Scoutflow's pictures, drawn with `tiny-skia` and written as PNG.
//!
//! - [`render_map`]: the paper's map-management view (Figures 2, 3, 10): unexplored cells green,
//!   explored white, transit cells, walls, obstacles, doors, each vehicle with its view circle,
//!   heading, exploration rays (grey) and hazard rays (red), and flown paths.
//! - [`render_chart`]: a line chart with axes, labels and a legend (step responses, coverage over
//!   time, learning curves).
//!
//! The inputs are plain data, so that any runner (in-process, launched graph, ground station)
//! can draw without depending on the world model.
//!
//! Text is DejaVu Sans, embedded (licence: `assets/DejaVuSans-LICENSE.txt`). The same scene
//! always gives the same bytes.

mod chart;
mod diagram;
mod draw;
mod legend;
mod map_view;
pub mod palette;
mod text;
mod ticks;
mod vehicle;

pub use diagram::{Cluster, Diagram, DiagramEdge, DiagramNode, EdgeStyle, render_diagram};
pub use map_view::{MARGIN_PX, MAX_SIDE_PX, TITLE_BAND_PX, map_size_px};
use scoutflow_map::{Map, Vec2};
use scoutflow_msg::Pose2;

/// The state of a drawn cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellState {
    /// Explorable and not yet explored (green).
    Unexplored,
    /// Explored (white).
    Explored,
    /// Not explorable: inside a wall or obstacle (not drawn as a cell).
    Blocked,
}

/// One cell to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellMark {
    /// Centre, metres.
    pub center: Vec2,
    /// Its state.
    pub state: CellState,
}

/// One vehicle to draw.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VehicleMark {
    /// Pose to draw it at.
    pub pose: Pose2,
    /// Body radius, metres.
    pub body_radius_m: f64,
    /// View radius, metres (drawn as a blue circle).
    pub view_radius_m: f64,
    /// End points (world frame) of the exploration rays, drawn grey from the vehicle.
    pub exploration_ray_ends: Vec<Vec2>,
    /// End points (world frame) of the hazard rays, drawn red from the vehicle.
    pub hazard_ray_ends: Vec<Vec2>,
    /// Label drawn beside the vehicle (for example its id).
    pub label: String,
}

/// A path to draw, with a colour index (paths of different vehicles get different colours).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathMark {
    /// Points in the world frame, metres.
    pub points: Vec<Vec2>,
    /// Colour index into the palette.
    pub color: usize,
}

/// Everything one map picture shows.
#[derive(Debug, Clone, PartialEq)]
pub struct MapScene<'a> {
    /// The map: rooms (with ids), walls, obstacles, doors.
    pub map: &'a Map,
    /// Room cells with their states.
    pub cells: Vec<CellMark>,
    /// Transit sub-map cells still to visit (drawn in their own colour).
    pub transit_cells: Vec<Vec2>,
    /// Vehicles.
    pub vehicles: Vec<VehicleMark>,
    /// Flown paths.
    pub paths: Vec<PathMark>,
    /// Title line drawn at the top (for example map name and coverage per room).
    pub title: String,
    /// Pixels per metre.
    pub px_per_m: f32,
}

/// One series of a line chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<[f64; 2]>,
    /// Draw dashed (for references such as a setpoint).
    pub dashed: bool,
}

/// A line chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The series, drawn in palette order.
    pub series: Vec<Series>,
    /// Size of the picture in pixels (width, height).
    pub size_px: (u32, u32),
}

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The picture would have no pixels or too many.
    #[error("picture size {0} x {1} px is not drawable")]
    BadSize(u32, u32),
    /// Encoding the PNG failed.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

fn encode(pixmap: &tiny_skia::Pixmap) -> Result<Vec<u8>, RenderError> {
    pixmap
        .encode_png()
        .map_err(|e| RenderError::Encode(e.to_string()))
}

/// Draws a map scene; returns the PNG bytes.
///
/// The picture is [`map_size_px`] big: the map's extent times `scene.px_per_m`, a margin, and a
/// title band when the title is not empty. World x runs right, world y up.
pub fn render_map(scene: &MapScene<'_>) -> Result<Vec<u8>, RenderError> {
    encode(&map_view::draw_map(scene)?)
}

/// Draws a line chart; returns the PNG bytes.
///
/// Ranges fit every finite point with a little padding; non-finite points are skipped (they
/// break the line), a lone point is drawn as a dot. Sides of 0 or over [`MAX_SIDE_PX`] are
/// refused with [`RenderError::BadSize`].
pub fn render_chart(chart: &Chart) -> Result<Vec<u8>, RenderError> {
    encode(&chart::draw_chart(chart)?)
}
