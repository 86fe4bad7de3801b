//! The colours of every picture, in one place.

use tiny_skia::Color;

/// An 8-bit colour with straight (not premultiplied) alpha.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgba(pub [u8; 4]);

impl Rgba {
    /// An opaque colour.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self([r, g, b, 255])
    }

    /// The same colour with another alpha.
    pub const fn with_alpha(self, a: u8) -> Self {
        let [r, g, b, _] = self.0;
        Self([r, g, b, a])
    }

    /// As a `tiny-skia` colour.
    pub fn color(self) -> Color {
        let [r, g, b, a] = self.0;
        Color::from_rgba8(r, g, b, a)
    }
}

/// Behind everything (outside the rooms).
pub const BACKGROUND: Rgba = Rgba::rgb(214, 214, 214);
/// A room's floor; shows between the inset cells as a faint grid.
pub const FLOOR: Rgba = Rgba::rgb(196, 214, 196);
/// An unexplored cell (the paper's green).
pub const UNEXPLORED: Rgba = Rgba::rgb(84, 186, 84);
/// An explored cell (the paper's white).
pub const EXPLORED: Rgba = Rgba::rgb(255, 255, 255);
/// A transit sub-map cell still to visit.
pub const TRANSIT: Rgba = Rgba::rgb(245, 170, 30);
/// An obstacle's fill.
pub const OBSTACLE: Rgba = Rgba::rgb(72, 72, 76);
/// An obstacle's outline.
pub const OBSTACLE_EDGE: Rgba = Rgba::rgb(40, 40, 44);
/// A wall.
pub const WALL: Rgba = Rgba::rgb(28, 28, 32);
/// A door opening's mark.
pub const DOOR: Rgba = Rgba::rgb(150, 105, 60);
/// Text on the light background.
pub const TEXT: Rgba = Rgba::rgb(20, 20, 24);
/// Muted text (tick labels).
pub const TEXT_MUTED: Rgba = Rgba::rgb(70, 70, 78);
/// The vehicle's body disc (the paper's grey circle).
pub const BODY: Rgba = Rgba::rgb(140, 140, 146);
/// The body disc's outline and the heading arrow.
pub const BODY_EDGE: Rgba = Rgba::rgb(60, 60, 66);
/// The heading arrow (the paper's grey arrow).
pub const HEADING: Rgba = Rgba::rgb(88, 88, 96);
/// The view circle (the paper's blue circle).
pub const VIEW: Rgba = Rgba::rgb(30, 100, 235);
/// Exploration observation rays (the paper's grey lines).
pub const EXPLORATION_RAY: Rgba = Rgba::rgb(92, 92, 100);
/// Hazard observation rays (the paper's red lines).
pub const HAZARD_RAY: Rgba = Rgba::rgb(225, 30, 30);
/// Chart grid lines.
pub const GRID: Rgba = Rgba::rgb(226, 226, 230);
/// Chart axes and frame.
pub const AXIS: Rgba = Rgba::rgb(60, 60, 66);
/// Chart plot area and picture background.
pub const PAPER: Rgba = Rgba::rgb(255, 255, 255);

/// The Okabe-Ito colour-blind-friendly palette, reordered so that neighbours differ most.
pub const SERIES: [Rgba; 8] = [
    Rgba::rgb(0, 114, 178),   // blue
    Rgba::rgb(213, 94, 0),    // vermillion
    Rgba::rgb(0, 158, 115),   // bluish green
    Rgba::rgb(204, 121, 167), // reddish purple
    Rgba::rgb(230, 159, 0),   // orange
    Rgba::rgb(86, 180, 233),  // sky blue
    Rgba::rgb(0, 0, 0),       // black
    Rgba::rgb(240, 228, 66),  // yellow
];

/// Colours for flown paths: they must stand out on green and white cells, so no green or yellow.
pub const PATHS: [Rgba; 6] = [
    Rgba::rgb(0, 90, 181),    // deep blue
    Rgba::rgb(213, 94, 0),    // vermillion
    Rgba::rgb(150, 50, 150),  // purple
    Rgba::rgb(0, 0, 0),       // black
    Rgba::rgb(86, 180, 233),  // sky blue
    Rgba::rgb(204, 121, 167), // reddish purple
];

/// The colour of chart series `index` (cycles).
pub fn series_color(index: usize) -> Rgba {
    SERIES[index % SERIES.len()]
}

/// The colour of path colour index `index` (cycles).
pub fn path_color(index: usize) -> Rgba {
    PATHS[index % PATHS.len()]
}
