//! Per-room explored flags, R-trees of the unexplored explorable cells, and the same cells as
//! flat coordinate lists for the sector scan.

use crate::World;
use crate::geometry::Solids;
use crate::sectors::CellPoint;
use crate::tiles::OpenTiles;
use rstar::{AABB, RTree, SelectionFunction};
use scoutflow_map::Vec2;

/// The exploration state of one room.
#[derive(Debug, Clone)]
pub(crate) struct RoomExploration {
    pub explored: Vec<bool>,
    /// Centre of every cell (to find one in the tree).
    pub centres: Vec<Vec2>,
    pub explored_count: usize,
    pub explorable: usize,
    pub unexplored: RTree<CellPoint>,
    /// The cells of `unexplored` again, tile by tile: what the search observation's sectors
    /// scan, and what tells the marking whether the R-tree holds a cell within reach at all.
    pub open: OpenTiles,
}

impl RoomExploration {
    pub fn new(world: &World, room: usize) -> Self {
        let cells = world.cells(room);
        let points = cells
            .iter()
            .enumerate()
            .filter(|(_, c)| c.explorable)
            .map(|(i, c)| CellPoint::new(c.center, i))
            .collect::<Vec<_>>();
        let (nx, ny) = world.grid_size(room);
        let open = OpenTiles::new(cells, nx, ny);
        Self {
            explored: vec![false; cells.len()],
            centres: cells.iter().map(|c| c.center).collect(),
            explored_count: 0,
            explorable: points.len(),
            unexplored: RTree::bulk_load(points),
            open,
        }
    }

    /// Takes cells just flagged explored out of the tiles marked in `dirty`
    /// ([`OpenTiles::dirty_bit`]).
    pub fn forget_explored(&mut self, dirty: u64) {
        self.open.forget(&self.explored, dirty);
    }
}

/// Selects the cells within the view radius that no wall hides from the viewpoint.
struct Seen<'a> {
    center: Vec2,
    r2: f64,
    solids: &'a Solids,
    /// The walls to test, or `None` for every wall.
    walls: Option<&'a [usize]>,
}

impl SelectionFunction<CellPoint> for Seen<'_> {
    fn should_unpack_parent(&self, envelope: &AABB<[f64; 2]>) -> bool {
        envelope.distance_2(&self.center) <= self.r2
    }

    fn should_unpack_leaf(&self, leaf: &CellPoint) -> bool {
        let q = *leaf.geom();
        let (dx, dy) = (q[0] - self.center[0], q[1] - self.center[1]);
        if dx * dx + dy * dy > self.r2 {
            return false;
        }
        !match self.walls {
            Some(ws) => self.solids.wall_between(self.center, q, ws.iter().copied()),
            None => self
                .solids
                .wall_between(self.center, q, 0..self.solids.walls.len()),
        }
    }
}

/// Marks the cells of `room` seen from `position`; returns how many were new.
pub(crate) fn mark_seen_room(
    state: &mut RoomExploration,
    world: &World,
    room: usize,
    position: Vec2,
    r: f64,
    on_new: &mut dyn FnMut(usize),
) -> usize {
    let Some(rc) = world.room_cells(room) else {
        return 0;
    };
    if r.is_nan() || r < 0.0 {
        return 0;
    }
    let r2 = r * r;
    if r2.is_nan() || rc.centres.distance_2(position) > r2 || state.unexplored.size() == 0 {
        return 0;
    }
    // A vehicle inside the room sees its cells unless an interior wall is in the way; boundary
    // walls cannot hide a cell of the room from a point of the room.
    let inside = world
        .map()
        .rooms
        .get(room)
        .is_some_and(|rm| rm.contains(position));
    let walls = if inside {
        Some(rc.interior_walls.as_slice())
    } else {
        None
    };
    // Most ticks see no new cell; the tiles say so for far less than the R-tree's drain (which,
    // removing nothing, leaves the tree exactly as it was).
    if !state.open.any_within(position, r2) {
        return 0;
    }
    let selection = Seen {
        center: position,
        r2,
        solids: world.solids(),
        walls,
    };
    let mut newly = 0;
    let mut dirty = 0;
    for point in state.unexplored.drain_with_selection_function(selection) {
        if let Some(flag) = state.explored.get_mut(point.data)
            && !*flag
        {
            *flag = true;
            newly += 1;
            dirty |= state.open.dirty_bit(point.data);
            on_new(point.data);
        }
    }
    state.explored_count += newly;
    if newly > 0 {
        state.forget_explored(dirty);
    }
    newly
}
