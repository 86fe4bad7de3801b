//! The 0.5 m cells of the rooms and the global grid of transit paths.

use crate::Cell;
use crate::geometry::{Aabb2, Solids};
use scoutflow_map::{CELL_SIZE_M, Room, Vec2};

/// The cells of one room and what is known about its geometry.
#[derive(Debug, Clone)]
pub(crate) struct RoomCells {
    /// Columns (along x) and rows (along y).
    pub nx: usize,
    pub ny: usize,
    pub cells: Vec<Cell>,
    pub explorable: usize,
    /// The rectangle spanned by the cell centres.
    pub centres: Aabb2,
    /// Walls whose centre line enters the room's open interior (they can hide cells of the room
    /// from a vehicle inside it; boundary walls cannot).
    pub interior_walls: Vec<usize>,
}

/// Number of cells along a side of `len_m`.
pub(crate) fn cells_along(len_m: f64) -> usize {
    let n = (len_m / CELL_SIZE_M).round();
    if n.is_finite() && n > 0.0 {
        n as usize
    } else {
        0
    }
}

impl RoomCells {
    pub fn new(room: &Room, solids: &Solids) -> Self {
        let [w, h] = room.size();
        let (nx, ny) = (cells_along(w), cells_along(h));
        let mut cells = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let center = [
                    room.min[0] + (i as f64 + 0.5) * CELL_SIZE_M,
                    room.min[1] + (j as f64 + 0.5) * CELL_SIZE_M,
                ];
                let explorable = !solids.in_obstacle(center) && !solids.in_wall(center);
                cells.push(Cell { center, explorable });
            }
        }
        let explorable = cells.iter().filter(|c| c.explorable).count();
        let half = 0.5 * CELL_SIZE_M;
        let centres = Aabb2 {
            min: [room.min[0] + half, room.min[1] + half],
            max: [
                room.min[0] + (nx as f64 - 0.5) * CELL_SIZE_M,
                room.min[1] + (ny as f64 - 0.5) * CELL_SIZE_M,
            ],
        };
        let interior_walls = solids
            .walls
            .iter()
            .enumerate()
            .filter(|(_, w)| enters_interior(room, w.from, w.to))
            .map(|(i, _)| i)
            .collect();
        Self {
            nx,
            ny,
            cells,
            explorable,
            centres,
            interior_walls,
        }
    }
}

/// Whether segment `a`-`b` has a point strictly inside the room's rectangle (Liang-Barsky clip
/// against the rectangle shrunk by a nanometre).
fn enters_interior(room: &Room, a: Vec2, b: Vec2) -> bool {
    let eps = 1e-9;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for k in 0..2 {
        let (lo, hi) = (room.min[k] + eps, room.max[k] - eps);
        let d = b[k] - a[k];
        if d == 0.0 {
            if a[k] <= lo || a[k] >= hi {
                return false;
            }
        } else {
            let (mut ta, mut tb) = ((lo - a[k]) / d, (hi - a[k]) / d);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
        }
    }
    t0 < t1
}
