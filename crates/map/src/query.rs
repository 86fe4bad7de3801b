//! Questions a validated map answers: clearance from hazards, the cells of a room.

use crate::geom::{dist_point_convex, dist_point_segment, in_convex_ccw};
use crate::model::{CELL_SIZE_M, Map, Room, Vec2};

impl Room {
    /// The centres of the room's 0.5 m cells, row by row from the lower-left corner (x varies
    /// fastest), metres.
    pub fn cell_centers(&self) -> Vec<Vec2> {
        let [w, h] = self.size();
        let (nx, ny) = (
            (w / CELL_SIZE_M).round() as usize,
            (h / CELL_SIZE_M).round() as usize,
        );
        let mut out = Vec::with_capacity(nx.saturating_mul(ny));
        for j in 0..ny {
            for i in 0..nx {
                out.push([
                    self.min[0] + (i as f64 + 0.5) * CELL_SIZE_M,
                    self.min[1] + (j as f64 + 0.5) * CELL_SIZE_M,
                ]);
            }
        }
        out
    }
}

impl Map {
    /// The distance from `p` to the nearest wall surface (the centre line less half the
    /// thickness) or obstacle, metres; 0 inside either. Infinite for a map with neither.
    pub fn hazard_clearance_m(&self, p: Vec2) -> f64 {
        let walls = self
            .walls
            .iter()
            .map(|w| (dist_point_segment(p, w.from, w.to) - 0.5 * self.wall_thickness_m).max(0.0));
        let obstacles = self
            .obstacles
            .iter()
            .map(|o| dist_point_convex(p, &o.polygon));
        walls.chain(obstacles).fold(f64::INFINITY, f64::min)
    }

    /// Whether a point is inside an obstacle or a wall (within half the thickness of a wall's
    /// centre line): what makes a cell unexplorable.
    pub fn is_blocked(&self, p: Vec2) -> bool {
        self.obstacles.iter().any(|o| in_convex_ccw(p, &o.polygon))
            || self
                .walls
                .iter()
                .any(|w| dist_point_segment(p, w.from, w.to) <= 0.5 * self.wall_thickness_m)
    }

    /// The centres of the explorable cells of room `room` (SPEC: a cell whose centre is not
    /// inside an obstacle or wall), in [`Room::cell_centers`] order; empty for an unknown index.
    pub fn explorable_cells(&self, room: usize) -> Vec<Vec2> {
        self.rooms.get(room).map_or_else(Vec::new, |r| {
            r.cell_centers()
                .into_iter()
                .filter(|c| !self.is_blocked(*c))
                .collect()
        })
    }
}
