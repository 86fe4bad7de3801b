//! The swarm's off-board messages: map deltas, room claims, pose broadcasts, whole-map snapshots
//! and mission commands, with the checks a receiver runs after [`crate::wire::decode`].
//!
//! Decoding only proves a frame is well formed. What it says is then checked against what the
//! receiver knows: the sender named by the Zenoh key (`.../uav/<id>/...`, read back with
//! [`crate::MissionKeys::vehicle_of`]) must be the vehicle the payload names, the vehicle must be
//! in the swarm, every cell must be an explorable cell of the map ([`MapShape`]), a claim must
//! name a room of the map (or [`NO_ROOM`]), a pose must be finite. A message that fails any check
//! is refused whole, with a [`SwarmRejection`] that [`RejectionCounts`] counts.
//!
//! The shared map is a grow-only set of explored cells ([`SwarmMap`], one bitset per room):
//! deltas and snapshots merge by bitwise OR, so every order, a repeat or a late arrival gives one
//! map. Keys, fields and limits: `docs/transport.md`, "Swarm messages".

use scoutflow_msg::{CellId, MapDelta, RoomClaim};
use serde::{Deserialize, Serialize};

use crate::payload::MAX_ROOMS;
use crate::wire::WireMessage;

/// The room of a claim that withdraws (the vehicle holds nothing); the same value as
/// `scoutflow_global_planner::NO_ROOM`.
pub const NO_ROOM: u16 = u16::MAX;

/// Most cells one [`SwarmDelta`] may carry (a 2 Hz delta of one vehicle holds a few dozen).
pub const MAX_DELTA_CELLS: usize = 4096;

/// Most rooms a [`SwarmMap`] snapshot may carry: [`MAX_ROOMS`] (32), the most rooms a launched
/// graph's payloads carry, so a larger map could not fly anyway.
pub const MAX_SNAPSHOT_ROOMS: usize = MAX_ROOMS;

/// Key leaf of the map deltas: `scoutflow/<mission>/uav/<id>/delta`.
pub const LEAF_DELTA: &str = "delta";
/// Key leaf of the room claims: `scoutflow/<mission>/uav/<id>/claim`.
pub const LEAF_CLAIM: &str = "claim";
/// Key leaf of the pose broadcasts: `scoutflow/<mission>/uav/<id>/pose`.
pub const LEAF_POSE: &str = "pose";

/// One explored cell, as it travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct SwarmCell {
    /// Room index.
    pub room: u16,
    /// Cell index within the room.
    pub cell: u16,
}

impl From<CellId> for SwarmCell {
    fn from(c: CellId) -> Self {
        Self {
            room: c.room,
            cell: c.cell,
        }
    }
}

impl From<SwarmCell> for CellId {
    fn from(c: SwarmCell) -> Self {
        Self {
            room: c.room,
            cell: c.cell,
        }
    }
}

/// What one vehicle explored since its last delta, on `.../uav/<id>/delta` (the wire form of
/// [`MapDelta`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SwarmDelta {
    /// The vehicle that explored the cells.
    pub vehicle: u16,
    /// Its delta counter, from 0; a gap tells a receiver to ask for the whole map.
    pub seq: u32,
    /// The newly explored cells (at most [`MAX_DELTA_CELLS`]).
    pub cells: Vec<SwarmCell>,
}

impl WireMessage for SwarmDelta {
    const KIND: u8 = 25;
}

impl From<MapDelta> for SwarmDelta {
    fn from(d: MapDelta) -> Self {
        Self {
            vehicle: d.vehicle,
            seq: d.seq,
            cells: d.cells.into_iter().map(SwarmCell::from).collect(),
        }
    }
}

impl From<SwarmDelta> for MapDelta {
    fn from(d: SwarmDelta) -> Self {
        Self {
            vehicle: d.vehicle,
            seq: d.seq,
            cells: d.cells.into_iter().map(CellId::from).collect(),
        }
    }
}

/// A room claim (or a withdrawal, room [`NO_ROOM`]) on `.../uav/<id>/claim` (the wire form of
/// [`RoomClaim`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SwarmClaim {
    /// Mission tick at which the claim was made.
    pub stamp_tick: u64,
    /// The claimer's transit distance to the room, decimetres (0 for the room it is in).
    pub cost_dm: u32,
    /// The claiming vehicle.
    pub vehicle: u16,
    /// The room claimed, or [`NO_ROOM`].
    pub room: u16,
}

impl WireMessage for SwarmClaim {
    const KIND: u8 = 26;
}

impl From<RoomClaim> for SwarmClaim {
    fn from(c: RoomClaim) -> Self {
        Self {
            stamp_tick: c.stamp_tick,
            cost_dm: c.cost_dm,
            vehicle: c.vehicle,
            room: c.room,
        }
    }
}

impl From<SwarmClaim> for RoomClaim {
    fn from(c: SwarmClaim) -> Self {
        Self {
            stamp_tick: c.stamp_tick,
            cost_dm: c.cost_dm,
            vehicle: c.vehicle,
            room: c.room,
        }
    }
}

/// A vehicle's pose broadcast on `.../uav/<id>/pose`: where the others (and a ground station)
/// see it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwarmPose {
    /// The vehicle.
    pub vehicle: u16,
    /// Mission tick of the pose.
    pub tick: u64,
    /// Position x in the world frame, metres (its own estimate).
    pub x_m: f64,
    /// Position y in the world frame, metres.
    pub y_m: f64,
    /// Heading in the world frame, radians.
    pub yaw_rad: f64,
    /// What it is doing: [`Self::MODE_IDLE`], [`Self::MODE_SEARCH`] or [`Self::MODE_TRANSIT`].
    pub mode: u8,
}

impl SwarmPose {
    /// Mode: waiting for something to do.
    pub const MODE_IDLE: u8 = 0;
    /// Mode: searching a room.
    pub const MODE_SEARCH: u8 = 1;
    /// Mode: flying to a room.
    pub const MODE_TRANSIT: u8 = 2;
}

impl WireMessage for SwarmPose {
    const KIND: u8 = 27;
}

/// The whole merged map, answered by the queryable on `scoutflow/<mission>/swarm/map` (a vehicle
/// that missed a delta, or one that restarts, asks for it).
///
/// Per room a bitset of explored cells, little-endian bit order: cell `i` is bit `i % 8` of byte
/// `i / 8`; a room of `n` cells has `n.div_ceil(8)` bytes and its padding bits are 0.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SwarmMap {
    /// Per room, the bitset of explored cells.
    pub explored: Vec<Vec<u8>>,
    /// Per room, whether it is searched.
    pub rooms_searched: Vec<bool>,
}

impl WireMessage for SwarmMap {
    const KIND: u8 = 28;
}

/// What a [`MissionCommand`] orders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MissionOrder {
    /// Take off and search.
    Start,
    /// Stop searching and hover.
    Abort,
}

/// A command from the ground station to every vehicle, on `scoutflow/<mission>/command`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MissionCommand {
    /// Command number, counting from 0; a vehicle acts on a number once.
    pub seq: u32,
    /// What to do.
    pub order: MissionOrder,
}

impl WireMessage for MissionCommand {
    const KIND: u8 = 29;
}

/// Why a decoded swarm message was refused (nothing of it was used).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SwarmRejection {
    /// A cell names a room or a cell index the receiver's map does not have.
    #[error(
        "cell {cell} of room {room} is outside the map (do both vehicles fly the same map file?)"
    )]
    CellOutsideMap {
        /// Room named.
        room: u16,
        /// Cell named.
        cell: u16,
    },
    /// A cell of the map that cannot be explored (inside an obstacle) was reported explored.
    #[error(
        "cell {cell} of room {room} is not explorable (do both vehicles fly the same map file?)"
    )]
    NotExplorable {
        /// Room named.
        room: u16,
        /// Cell named.
        cell: u16,
    },
    /// The payload names another vehicle than the key it came on.
    #[error("message on the key of vehicle {key_vehicle} claims to come from vehicle {claimed}")]
    ForgedSender {
        /// The vehicle id in the Zenoh key.
        key_vehicle: u32,
        /// The vehicle id in the payload.
        claimed: u16,
    },
    /// A delta carries more than [`MAX_DELTA_CELLS`] cells.
    #[error("delta of {cells} cells exceeds the {MAX_DELTA_CELLS}-cell limit")]
    TooManyCells {
        /// Cells in the delta.
        cells: usize,
    },
    /// A claim names a room the map does not have (and is not [`NO_ROOM`]).
    #[error("claim names room {room}; the map has {rooms} rooms")]
    NoSuchRoom {
        /// Room named.
        room: u16,
        /// Rooms in the map.
        rooms: usize,
    },
    /// The sender is not one of the swarm's vehicles.
    #[error(
        "vehicle {vehicle} is not in the swarm of {swarm_size} (is another mission using this name?)"
    )]
    NoSuchVehicle {
        /// Vehicle named.
        vehicle: u16,
        /// Vehicles in the swarm (ids `0..swarm_size`).
        swarm_size: u16,
    },
    /// A pose holds a NaN or an infinity.
    #[error("pose of vehicle {vehicle} has a non-finite {field}")]
    BadNumber {
        /// The vehicle.
        vehicle: u16,
        /// The field (`x_m`, `y_m` or `yaw_rad`).
        field: &'static str,
    },
    /// A pose's mode is not 0 (idle), 1 (search) or 2 (transit).
    #[error("pose of vehicle {vehicle} has mode {mode}; modes are 0 idle, 1 search, 2 transit")]
    BadMode {
        /// The vehicle.
        vehicle: u16,
        /// The mode byte.
        mode: u8,
    },
    /// A map snapshot does not fit the receiver's map.
    #[error("map snapshot refused: {reason}")]
    BadSnapshot {
        /// What does not fit.
        reason: String,
    },
}

/// What a receiver knows of the map to check cells against: per room, the cell count and which
/// cells are explorable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapShape {
    /// Cells per room.
    cells: Vec<usize>,
    /// Per room, a bitset (the [`SwarmMap`] layout) of the explorable cells.
    explorable: Vec<Vec<u8>>,
}

impl MapShape {
    /// The shape of a map from its explorable flags: `explorable[room][cell]`.
    pub fn new(explorable: Vec<Vec<bool>>) -> Self {
        let cells = explorable.iter().map(Vec::len).collect();
        let explorable = explorable
            .iter()
            .map(|room| {
                let mut bits = vec![0u8; room.len().div_ceil(8)];
                for (i, _) in room.iter().enumerate().filter(|(_, e)| **e) {
                    bits[i / 8] |= 1 << (i % 8);
                }
                bits
            })
            .collect();
        Self { cells, explorable }
    }

    /// Rooms in the map.
    pub fn rooms(&self) -> usize {
        self.cells.len()
    }

    /// Cells of a room (0 for a room the map does not have).
    pub fn cells(&self, room: usize) -> usize {
        self.cells.get(room).copied().unwrap_or(0)
    }

    /// Whether the cell is explorable; `None` when the map has no such cell.
    pub fn is_explorable(&self, room: u16, cell: u16) -> Option<bool> {
        let (r, c) = (usize::from(room), usize::from(cell));
        if c >= self.cells(r) {
            return None;
        }
        Some(test_bit(&self.explorable[r], c))
    }

    /// Explorable cells of the whole map.
    pub fn explorable_count(&self) -> usize {
        self.explorable.iter().map(|b| count_bits(b)).sum()
    }
}

fn test_bit(bits: &[u8], i: usize) -> bool {
    bits.get(i / 8).is_some_and(|b| b & (1 << (i % 8)) != 0)
}

fn count_bits(bits: &[u8]) -> usize {
    bits.iter().map(|b| b.count_ones() as usize).sum()
}

/// The key's vehicle must be the payload's, and one of `0..swarm_size`.
fn check_sender(claimed: u16, key_vehicle: u32, swarm_size: u16) -> Result<(), SwarmRejection> {
    if u32::from(claimed) != key_vehicle {
        return Err(SwarmRejection::ForgedSender {
            key_vehicle,
            claimed,
        });
    }
    if claimed >= swarm_size {
        return Err(SwarmRejection::NoSuchVehicle {
            vehicle: claimed,
            swarm_size,
        });
    }
    Ok(())
}

/// Checks a delta that came on the key of `key_vehicle`: its size, its sender, and that every
/// cell is an explorable cell of `shape`. One bad cell refuses the whole delta.
pub fn check_delta(
    delta: &SwarmDelta,
    key_vehicle: u32,
    shape: &MapShape,
    swarm_size: u16,
) -> Result<(), SwarmRejection> {
    if delta.cells.len() > MAX_DELTA_CELLS {
        return Err(SwarmRejection::TooManyCells {
            cells: delta.cells.len(),
        });
    }
    check_sender(delta.vehicle, key_vehicle, swarm_size)?;
    for c in &delta.cells {
        match shape.is_explorable(c.room, c.cell) {
            None => {
                return Err(SwarmRejection::CellOutsideMap {
                    room: c.room,
                    cell: c.cell,
                });
            }
            Some(false) => {
                return Err(SwarmRejection::NotExplorable {
                    room: c.room,
                    cell: c.cell,
                });
            }
            Some(true) => {}
        }
    }
    Ok(())
}

/// Checks a claim that came on the key of `key_vehicle`: its sender, and that it names one of
/// the map's `rooms` rooms or [`NO_ROOM`]. (Whether it is older than one already held is the
/// claim board's business.)
pub fn check_claim(
    claim: &SwarmClaim,
    key_vehicle: u32,
    rooms: usize,
    swarm_size: u16,
) -> Result<(), SwarmRejection> {
    check_sender(claim.vehicle, key_vehicle, swarm_size)?;
    if claim.room != NO_ROOM && usize::from(claim.room) >= rooms {
        return Err(SwarmRejection::NoSuchRoom {
            room: claim.room,
            rooms,
        });
    }
    Ok(())
}

/// Checks a pose that came on the key of `key_vehicle`: its sender, finite numbers and a known
/// mode.
pub fn check_pose(
    pose: &SwarmPose,
    key_vehicle: u32,
    swarm_size: u16,
) -> Result<(), SwarmRejection> {
    check_sender(pose.vehicle, key_vehicle, swarm_size)?;
    for (field, v) in [
        ("x_m", pose.x_m),
        ("y_m", pose.y_m),
        ("yaw_rad", pose.yaw_rad),
    ] {
        if !v.is_finite() {
            return Err(SwarmRejection::BadNumber {
                vehicle: pose.vehicle,
                field,
            });
        }
    }
    if pose.mode > SwarmPose::MODE_TRANSIT {
        return Err(SwarmRejection::BadMode {
            vehicle: pose.vehicle,
            mode: pose.mode,
        });
    }
    Ok(())
}

/// Checks a map snapshot against `shape`: at most [`MAX_SNAPSHOT_ROOMS`] rooms, one bitset and
/// one searched flag per room of the map, each bitset `cells.div_ceil(8)` bytes long, no bit set
/// for a non-explorable cell or past the room's last cell.
pub fn check_snapshot(map: &SwarmMap, shape: &MapShape) -> Result<(), SwarmRejection> {
    let bad = |reason: String| Err(SwarmRejection::BadSnapshot { reason });
    let rooms = map.explored.len().max(map.rooms_searched.len());
    if rooms > MAX_SNAPSHOT_ROOMS {
        return bad(format!(
            "{rooms} rooms exceed the {MAX_SNAPSHOT_ROOMS}-room limit"
        ));
    }
    if map.explored.len() != shape.rooms() {
        return bad(format!(
            "{} room bitsets for a map of {} rooms",
            map.explored.len(),
            shape.rooms()
        ));
    }
    if map.rooms_searched.len() != shape.rooms() {
        return bad(format!(
            "{} searched flags for a map of {} rooms",
            map.rooms_searched.len(),
            shape.rooms()
        ));
    }
    for (r, (bits, mask)) in map.explored.iter().zip(&shape.explorable).enumerate() {
        if bits.len() != mask.len() {
            return bad(format!(
                "room {r}: bitset of {} bytes, its {} cells need {}",
                bits.len(),
                shape.cells(r),
                mask.len()
            ));
        }
        if let Some((byte, b)) = bits.iter().zip(mask).enumerate().find_map(|(i, (b, m))| {
            let stray = b & !m;
            (stray != 0).then_some((i, stray))
        }) {
            let cell = byte * 8 + b.trailing_zeros() as usize;
            return bad(format!(
                "room {r}: cell {cell} marked explored but it is not an explorable cell"
            ));
        }
    }
    Ok(())
}

impl SwarmMap {
    /// A map of `shape` with nothing explored and no room searched.
    pub fn empty(shape: &MapShape) -> Self {
        Self {
            explored: shape.explorable.iter().map(|m| vec![0; m.len()]).collect(),
            rooms_searched: vec![false; shape.rooms()],
        }
    }

    /// Rooms in the map.
    pub fn rooms(&self) -> usize {
        self.explored.len()
    }

    /// Whether the cell is marked explored.
    pub fn contains(&self, room: u16, cell: u16) -> bool {
        self.explored
            .get(usize::from(room))
            .is_some_and(|bits| test_bit(bits, usize::from(cell)))
    }

    /// Marks a cell explored; `true` when it was not yet. A cell outside the bitsets changes
    /// nothing and gives `false` (check deltas with [`check_delta`] first).
    pub fn insert(&mut self, room: u16, cell: u16) -> bool {
        let c = usize::from(cell);
        let Some(byte) = self
            .explored
            .get_mut(usize::from(room))
            .and_then(|bits| bits.get_mut(c / 8))
        else {
            return false;
        };
        let bit = 1 << (c % 8);
        let new = *byte & bit == 0;
        *byte |= bit;
        new
    }

    /// Marks every cell of a (checked) delta explored; returns how many were new.
    pub fn apply(&mut self, delta: &SwarmDelta) -> usize {
        delta
            .cells
            .iter()
            .filter(|c| self.insert(c.room, c.cell))
            .count()
    }

    /// Merges another map into this one: explored cells and searched rooms by bitwise OR (a
    /// grow-only set, so any order gives one map). Rooms or bytes past this map's shape are
    /// ignored (check snapshots with [`check_snapshot`] first). Returns how many cells were new.
    pub fn merge(&mut self, other: &SwarmMap) -> usize {
        let mut new = 0;
        for (mine, theirs) in self.explored.iter_mut().zip(&other.explored) {
            for (a, b) in mine.iter_mut().zip(theirs) {
                new += (b & !*a).count_ones() as usize;
                *a |= b;
            }
        }
        for (mine, theirs) in self.rooms_searched.iter_mut().zip(&other.rooms_searched) {
            *mine |= theirs;
        }
        new
    }

    /// Every explored cell as `(room, cell)`, in room then cell order.
    pub fn cells(&self) -> impl Iterator<Item = (u16, u16)> + '_ {
        self.explored.iter().enumerate().flat_map(|(r, bits)| {
            bits.iter().enumerate().flat_map(move |(i, b)| {
                (0..8)
                    .filter(move |k| b & (1 << k) != 0)
                    .filter_map(move |k| {
                        Some((u16::try_from(r).ok()?, u16::try_from(i * 8 + k).ok()?))
                    })
            })
        })
    }

    /// Explored cells of one room (0 for a room the map does not have).
    pub fn room_count(&self, room: usize) -> usize {
        self.explored.get(room).map_or(0, |b| count_bits(b))
    }

    /// Explored cells of the whole map.
    pub fn count(&self) -> usize {
        self.explored.iter().map(|b| count_bits(b)).sum()
    }
}

/// Swarm messages refused, by reason (the nodes log [`Self::summary`] and report the counts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RejectionCounts {
    /// [`SwarmRejection::CellOutsideMap`].
    pub cell_outside_map: u64,
    /// [`SwarmRejection::NotExplorable`].
    pub not_explorable: u64,
    /// [`SwarmRejection::ForgedSender`].
    pub forged_sender: u64,
    /// [`SwarmRejection::TooManyCells`].
    pub too_many_cells: u64,
    /// [`SwarmRejection::NoSuchRoom`].
    pub no_such_room: u64,
    /// [`SwarmRejection::NoSuchVehicle`].
    pub no_such_vehicle: u64,
    /// [`SwarmRejection::BadNumber`].
    pub bad_number: u64,
    /// [`SwarmRejection::BadMode`].
    pub bad_mode: u64,
    /// [`SwarmRejection::BadSnapshot`].
    pub bad_snapshot: u64,
}

impl RejectionCounts {
    /// Counts one refusal.
    pub fn count(&mut self, e: &SwarmRejection) {
        let c = match e {
            SwarmRejection::CellOutsideMap { .. } => &mut self.cell_outside_map,
            SwarmRejection::NotExplorable { .. } => &mut self.not_explorable,
            SwarmRejection::ForgedSender { .. } => &mut self.forged_sender,
            SwarmRejection::TooManyCells { .. } => &mut self.too_many_cells,
            SwarmRejection::NoSuchRoom { .. } => &mut self.no_such_room,
            SwarmRejection::NoSuchVehicle { .. } => &mut self.no_such_vehicle,
            SwarmRejection::BadNumber { .. } => &mut self.bad_number,
            SwarmRejection::BadMode { .. } => &mut self.bad_mode,
            SwarmRejection::BadSnapshot { .. } => &mut self.bad_snapshot,
        };
        *c += 1;
    }

    fn named(&self) -> [(&'static str, u64); 9] {
        [
            ("cell outside map", self.cell_outside_map),
            ("not explorable", self.not_explorable),
            ("forged sender", self.forged_sender),
            ("too many cells", self.too_many_cells),
            ("no such room", self.no_such_room),
            ("no such vehicle", self.no_such_vehicle),
            ("bad number", self.bad_number),
            ("bad mode", self.bad_mode),
            ("bad snapshot", self.bad_snapshot),
        ]
    }

    /// All refusals together.
    pub fn total(&self) -> u64 {
        self.named().iter().map(|(_, n)| n).sum()
    }

    /// One line: `swarm messages refused: 3 (forged sender 2, not explorable 1)`, the reasons
    /// that occurred in a fixed order; `swarm messages refused: 0` when none was.
    pub fn summary(&self) -> String {
        let total = self.total();
        if total == 0 {
            return "swarm messages refused: 0".to_string();
        }
        let parts: Vec<String> = self
            .named()
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(name, n)| format!("{name} {n}"))
            .collect();
        format!("swarm messages refused: {total} ({})", parts.join(", "))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::wire::{CodecError, WIRE_VERSION, decode, encode};
    use proptest::prelude::*;

    /// Room 0: 20 cells, every fifth not explorable; room 1: 8 cells, all explorable; room 2:
    /// 13 cells, only the odd ones explorable.
    fn shape() -> MapShape {
        MapShape::new(vec![
            (0..20).map(|i| i % 5 != 4).collect(),
            vec![true; 8],
            (0..13).map(|i| i % 2 == 1).collect(),
        ])
    }

    fn explorable_cells(shape: &MapShape) -> Vec<SwarmCell> {
        let mut out = Vec::new();
        for r in 0..shape.rooms() {
            for c in 0..shape.cells(r) {
                let (room, cell) = (r as u16, c as u16);
                if shape.is_explorable(room, cell) == Some(true) {
                    out.push(SwarmCell { room, cell });
                }
            }
        }
        out
    }

    fn delta(vehicle: u16, cells: &[(u16, u16)]) -> SwarmDelta {
        SwarmDelta {
            vehicle,
            seq: 7,
            cells: cells
                .iter()
                .map(|&(room, cell)| SwarmCell { room, cell })
                .collect(),
        }
    }

    fn pose(vehicle: u16) -> SwarmPose {
        SwarmPose {
            vehicle,
            tick: 40,
            x_m: 1.5,
            y_m: -2.0,
            yaw_rad: 0.7,
            mode: SwarmPose::MODE_SEARCH,
        }
    }

    fn any_delta() -> impl Strategy<Value = SwarmDelta> {
        let cell = (any::<u16>(), any::<u16>()).prop_map(|(room, cell)| SwarmCell { room, cell });
        (
            any::<u16>(),
            any::<u32>(),
            proptest::collection::vec(cell, 0..64),
        )
            .prop_map(|(vehicle, seq, cells)| SwarmDelta {
                vehicle,
                seq,
                cells,
            })
    }

    fn any_claim() -> impl Strategy<Value = SwarmClaim> {
        (any::<u64>(), any::<u32>(), any::<u16>(), any::<u16>()).prop_map(
            |(stamp_tick, cost_dm, vehicle, room)| SwarmClaim {
                stamp_tick,
                cost_dm,
                vehicle,
                room,
            },
        )
    }

    fn any_pose() -> impl Strategy<Value = SwarmPose> {
        let f = -1.0e6f64..1.0e6;
        (
            any::<u16>(),
            any::<u64>(),
            f.clone(),
            f,
            -4.0f64..4.0,
            0u8..=2,
        )
            .prop_map(|(vehicle, tick, x_m, y_m, yaw_rad, mode)| SwarmPose {
                vehicle,
                tick,
                x_m,
                y_m,
                yaw_rad,
                mode,
            })
    }

    fn any_map() -> impl Strategy<Value = SwarmMap> {
        proptest::collection::vec(
            (proptest::collection::vec(any::<u8>(), 0..40), any::<bool>()),
            0..MAX_SNAPSHOT_ROOMS,
        )
        .prop_map(|rooms| SwarmMap {
            explored: rooms.iter().map(|(b, _)| b.clone()).collect(),
            rooms_searched: rooms.iter().map(|(_, s)| *s).collect(),
        })
    }

    fn any_command() -> impl Strategy<Value = MissionCommand> {
        (
            any::<u32>(),
            prop_oneof![Just(MissionOrder::Start), Just(MissionOrder::Abort)],
        )
            .prop_map(|(seq, order)| MissionCommand { seq, order })
    }

    /// Round trip, then every strict prefix refused and one extra byte refused.
    fn check_frame<T: WireMessage + PartialEq + std::fmt::Debug>(msg: &T) {
        let frame = encode(msg).unwrap();
        assert_eq!(frame[..2], [WIRE_VERSION, T::KIND]);
        assert_eq!(&decode::<T>(&frame).unwrap(), msg);
        for cut in 0..frame.len() {
            assert!(decode::<T>(&frame[..cut]).is_err(), "prefix {cut} accepted");
        }
        let mut longer = frame;
        longer.push(0);
        assert_eq!(decode::<T>(&longer), Err(CodecError::Trailing(1)));
    }

    /// Decodes a frame as every swarm type; none may panic and at most one may accept it.
    fn decode_all(frame: &[u8]) -> usize {
        [
            decode::<SwarmDelta>(frame).is_ok(),
            decode::<SwarmClaim>(frame).is_ok(),
            decode::<SwarmPose>(frame).is_ok(),
            decode::<SwarmMap>(frame).is_ok(),
            decode::<MissionCommand>(frame).is_ok(),
        ]
        .iter()
        .filter(|ok| **ok)
        .count()
    }

    proptest! {
        #[test]
        fn delta_round_trip(m in any_delta()) { check_frame(&m); }

        #[test]
        fn claim_round_trip(m in any_claim()) { check_frame(&m); }

        #[test]
        fn pose_round_trip(m in any_pose()) { check_frame(&m); }

        #[test]
        fn map_round_trip(m in any_map()) { check_frame(&m); }

        #[test]
        fn command_round_trip(m in any_command()) { check_frame(&m); }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
            let accepted = decode_all(&bytes);
            prop_assert!(accepted <= 1);
            if bytes.first() != Some(&WIRE_VERSION) {
                prop_assert_eq!(accepted, 0);
            }
        }

        #[test]
        fn random_body_behind_a_swarm_header_never_panics(
            kind in 25u8..=29,
            body in proptest::collection::vec(any::<u8>(), 0..512),
        ) {
            let mut frame = vec![WIRE_VERSION, kind];
            frame.extend_from_slice(&body);
            prop_assert!(decode_all(&frame) <= 1);
        }

        #[test]
        fn truncated_frames_are_errors(m in any_delta(), cut in 0usize..1000) {
            let frame = encode(&m).unwrap();
            let cut = cut % frame.len();
            prop_assert!(decode::<SwarmDelta>(&frame[..cut]).is_err());
        }
    }

    #[test]
    fn kinds_are_distinct_and_follow_the_payloads() {
        let kinds = [
            SwarmDelta::KIND,
            SwarmClaim::KIND,
            SwarmPose::KIND,
            SwarmMap::KIND,
            MissionCommand::KIND,
        ];
        assert_eq!(kinds, [25, 26, 27, 28, 29]);
        assert!(kinds.iter().all(|k| *k > crate::ObservationWire::KIND));
    }

    #[test]
    fn a_delta_frame_byte_by_byte() {
        // version (2), kind, vehicle 2, seq 300 = varint [0xac, 0x02], 2 cells: (1, 5), (0, 200).
        let d = SwarmDelta {
            vehicle: 2,
            seq: 300,
            cells: vec![
                SwarmCell { room: 1, cell: 5 },
                SwarmCell { room: 0, cell: 200 },
            ],
        };
        assert_eq!(
            encode(&d).unwrap(),
            [WIRE_VERSION, 25, 2, 0xac, 0x02, 2, 1, 5, 0, 0xc8, 0x01]
        );
    }

    #[test]
    fn a_twelve_cell_delta_is_at_most_64_bytes() {
        // The largest numbers a real mission sends: vehicle 63, a delta counter past a day at
        // 2 Hz, room 31, cells up to 16383 (a 64 m x 64 m room of 0.5 m cells).
        let d = SwarmDelta {
            vehicle: 63,
            seq: 200_000,
            cells: (0..12)
                .map(|i| SwarmCell {
                    room: 31,
                    cell: 16_383 - i,
                })
                .collect(),
        };
        let frame = encode(&d).unwrap();
        assert!(
            frame.len() <= 64,
            "12-cell delta takes {} bytes",
            frame.len()
        );
        assert_eq!(frame.len(), 2 + 1 + 3 + 1 + 12 * 3);
    }

    #[test]
    fn msg_types_convert_both_ways() {
        let d = MapDelta {
            vehicle: 3,
            seq: 9,
            cells: vec![CellId { room: 1, cell: 4 }, CellId { room: 0, cell: 0 }],
        };
        let wire = SwarmDelta::from(d.clone());
        assert_eq!(wire.cells[0], SwarmCell { room: 1, cell: 4 });
        assert_eq!(MapDelta::from(wire), d);
        let c = RoomClaim {
            stamp_tick: 12,
            cost_dm: 34,
            vehicle: 5,
            room: NO_ROOM,
        };
        let wire = SwarmClaim::from(c);
        assert_eq!(
            (wire.stamp_tick, wire.cost_dm, wire.room),
            (12, 34, NO_ROOM)
        );
        assert_eq!(RoomClaim::from(wire), c);
    }

    #[test]
    fn valid_messages_pass() {
        let s = shape();
        let all = SwarmDelta {
            vehicle: 1,
            seq: 0,
            cells: explorable_cells(&s),
        };
        assert_eq!(check_delta(&all, 1, &s, 4), Ok(()));
        assert_eq!(check_delta(&delta(3, &[]), 3, &s, 4), Ok(()));
        let claim = SwarmClaim {
            stamp_tick: 5,
            cost_dm: 0,
            vehicle: 2,
            room: 2,
        };
        assert_eq!(check_claim(&claim, 2, 3, 4), Ok(()));
        let withdraw = SwarmClaim {
            room: NO_ROOM,
            ..claim
        };
        assert_eq!(check_claim(&withdraw, 2, 3, 4), Ok(()));
        for mode in 0..=2 {
            assert_eq!(check_pose(&SwarmPose { mode, ..pose(0) }, 0, 1), Ok(()));
        }
    }

    #[test]
    fn deltas_with_a_bad_cell_are_refused_whole() {
        let s = shape();
        let outside_room = delta(1, &[(1, 0), (3, 0)]);
        assert_eq!(
            check_delta(&outside_room, 1, &s, 2),
            Err(SwarmRejection::CellOutsideMap { room: 3, cell: 0 })
        );
        let outside_cell = delta(1, &[(2, 13)]);
        assert_eq!(
            check_delta(&outside_cell, 1, &s, 2),
            Err(SwarmRejection::CellOutsideMap { room: 2, cell: 13 })
        );
        let not_explorable = delta(1, &[(0, 0), (0, 1), (0, 9), (1, 2)]);
        assert_eq!(
            check_delta(&not_explorable, 1, &s, 2),
            Err(SwarmRejection::NotExplorable { room: 0, cell: 9 })
        );
    }

    #[test]
    fn forged_and_unknown_senders_are_refused() {
        let s = shape();
        let forged = SwarmRejection::ForgedSender {
            key_vehicle: 2,
            claimed: 1,
        };
        assert_eq!(check_delta(&delta(1, &[]), 2, &s, 4), Err(forged.clone()));
        let claim = SwarmClaim {
            stamp_tick: 1,
            cost_dm: 1,
            vehicle: 1,
            room: 0,
        };
        assert_eq!(check_claim(&claim, 2, 3, 4), Err(forged.clone()));
        assert_eq!(check_pose(&pose(1), 2, 4), Err(forged));
        // A key id that no u16 payload can match.
        assert_eq!(
            check_pose(&pose(1), 65_537, 4),
            Err(SwarmRejection::ForgedSender {
                key_vehicle: 65_537,
                claimed: 1
            })
        );
        let unknown = SwarmRejection::NoSuchVehicle {
            vehicle: 4,
            swarm_size: 4,
        };
        assert_eq!(check_delta(&delta(4, &[]), 4, &s, 4), Err(unknown.clone()));
        let claim4 = SwarmClaim {
            vehicle: 4,
            ..claim
        };
        assert_eq!(check_claim(&claim4, 4, 3, 4), Err(unknown.clone()));
        assert_eq!(check_pose(&pose(4), 4, 4), Err(unknown));
    }

    #[test]
    fn claims_on_missing_rooms_are_refused() {
        let claim = SwarmClaim {
            stamp_tick: 1,
            cost_dm: 1,
            vehicle: 0,
            room: 3,
        };
        assert_eq!(
            check_claim(&claim, 0, 3, 1),
            Err(SwarmRejection::NoSuchRoom { room: 3, rooms: 3 })
        );
        let just_below = SwarmClaim {
            room: NO_ROOM - 1,
            ..claim
        };
        assert_eq!(
            check_claim(&just_below, 0, 3, 1),
            Err(SwarmRejection::NoSuchRoom {
                room: NO_ROOM - 1,
                rooms: 3
            })
        );
    }

    #[test]
    fn bad_poses_are_refused() {
        let cases = [
            (
                SwarmPose {
                    x_m: f64::NAN,
                    ..pose(0)
                },
                "x_m",
            ),
            (
                SwarmPose {
                    y_m: f64::INFINITY,
                    ..pose(0)
                },
                "y_m",
            ),
            (
                SwarmPose {
                    yaw_rad: f64::NEG_INFINITY,
                    ..pose(0)
                },
                "yaw_rad",
            ),
        ];
        for (p, field) in cases {
            // Non-finite numbers survive the codec; the check catches them.
            let back: SwarmPose = decode(&encode(&p).unwrap()).unwrap();
            assert_eq!(
                check_pose(&back, 0, 1),
                Err(SwarmRejection::BadNumber { vehicle: 0, field })
            );
        }
        assert_eq!(
            check_pose(&SwarmPose { mode: 3, ..pose(0) }, 0, 1),
            Err(SwarmRejection::BadMode {
                vehicle: 0,
                mode: 3
            })
        );
    }

    #[test]
    fn an_oversized_delta_decodes_but_is_refused() {
        let s = shape();
        let cells = |n: usize| SwarmDelta {
            vehicle: 0,
            seq: 0,
            cells: vec![SwarmCell { room: 1, cell: 3 }; n],
        };
        let over: SwarmDelta = decode(&encode(&cells(MAX_DELTA_CELLS + 1)).unwrap()).unwrap();
        assert_eq!(
            check_delta(&over, 0, &s, 1),
            Err(SwarmRejection::TooManyCells {
                cells: MAX_DELTA_CELLS + 1
            })
        );
        // The size check comes first: a forged oversized delta is refused for its size.
        assert_eq!(
            check_delta(&over, 5, &s, 1),
            Err(SwarmRejection::TooManyCells {
                cells: MAX_DELTA_CELLS + 1
            })
        );
        let at_limit: SwarmDelta = decode(&encode(&cells(MAX_DELTA_CELLS)).unwrap()).unwrap();
        assert_eq!(check_delta(&at_limit, 0, &s, 1), Ok(()));
    }

    fn is_bad_snapshot(r: Result<(), SwarmRejection>, words: &str) {
        match r {
            Err(SwarmRejection::BadSnapshot { reason }) => {
                assert!(reason.contains(words), "{reason:?} lacks {words:?}");
            }
            other => panic!("expected BadSnapshot, got {other:?}"),
        }
    }

    #[test]
    fn snapshots_that_do_not_fit_are_refused() {
        let s = shape();
        let good = SwarmMap::empty(&s);
        assert_eq!(
            good.explored.iter().map(Vec::len).collect::<Vec<_>>(),
            [3, 1, 2]
        );
        assert_eq!(check_snapshot(&good, &s), Ok(()));
        let mut full = good.clone();
        for c in explorable_cells(&s) {
            assert!(full.insert(c.room, c.cell));
        }
        full.rooms_searched = vec![true; 3];
        assert_eq!(check_snapshot(&full, &s), Ok(()));

        let mut fewer = good.clone();
        fewer.explored.pop();
        is_bad_snapshot(check_snapshot(&fewer, &s), "2 room bitsets");
        let mut flags = good.clone();
        flags.rooms_searched.push(false);
        is_bad_snapshot(check_snapshot(&flags, &s), "4 searched flags");
        let mut short = good.clone();
        short.explored[2].pop();
        is_bad_snapshot(check_snapshot(&short, &s), "room 2: bitset of 1 bytes");
        let mut long = good.clone();
        long.explored[1].push(0);
        is_bad_snapshot(check_snapshot(&long, &s), "room 1: bitset of 2 bytes");
        let mut obstacle = full.clone();
        obstacle.explored[0][1] |= 1 << 1; // cell 9
        is_bad_snapshot(check_snapshot(&obstacle, &s), "room 0: cell 9");
        let mut padding = full.clone();
        padding.explored[2][1] |= 1 << 5; // cell 13, past the room's 13 cells
        is_bad_snapshot(check_snapshot(&padding, &s), "room 2: cell 13");

        let big = MapShape::new(vec![vec![true; 8]; MAX_SNAPSHOT_ROOMS + 1]);
        is_bad_snapshot(
            check_snapshot(&SwarmMap::empty(&big), &big),
            "33 rooms exceed",
        );
    }

    #[test]
    fn bitsets_are_little_endian() {
        let s = shape();
        let mut m = SwarmMap::empty(&s);
        assert!(m.insert(0, 9));
        assert!(!m.insert(0, 9));
        assert!(m.insert(2, 12));
        assert_eq!(m.explored[0], [0, 0b0000_0010, 0]);
        assert_eq!(m.explored[2], [0, 0b0001_0000]);
        assert!(m.contains(0, 9) && !m.contains(0, 8));
        assert_eq!(m.cells().collect::<Vec<_>>(), [(0, 9), (2, 12)]);
        assert_eq!((m.count(), m.room_count(0), m.room_count(1)), (2, 1, 0));
        // Outside the bitsets: nothing changes, no panic.
        assert!(!m.insert(3, 0));
        assert!(!m.insert(1, 8));
        assert!(!m.contains(7, 7));
        assert_eq!(m.count(), 2);
        assert_eq!(s.explorable_count(), 16 + 8 + 6);
    }

    #[test]
    fn merge_counts_new_cells_and_ors_searched_rooms() {
        let s = shape();
        let mut a = SwarmMap::empty(&s);
        a.apply(&delta(0, &[(0, 0), (1, 1)]));
        let mut b = SwarmMap::empty(&s);
        b.apply(&delta(1, &[(1, 1), (2, 3), (2, 5)]));
        b.rooms_searched[2] = true;
        assert_eq!(a.merge(&b), 2);
        assert_eq!(a.merge(&b), 0);
        assert_eq!(a.count(), 4);
        assert_eq!(a.rooms_searched, [false, false, true]);
    }

    fn deltas_and_shuffle() -> impl Strategy<Value = (Vec<SwarmDelta>, Vec<SwarmDelta>)> {
        let cells = explorable_cells(&shape());
        let one = (
            0u16..4,
            proptest::collection::vec(proptest::sample::select(cells), 0..12),
        )
            .prop_map(|(vehicle, cells)| SwarmDelta {
                vehicle,
                seq: 0,
                cells,
            });
        proptest::collection::vec(one, 0..24)
            .prop_flat_map(|ds| (Just(ds.clone()), Just(ds).prop_shuffle()))
    }

    proptest! {
        #[test]
        fn merge_order_does_not_matter((ds, shuffled) in deltas_and_shuffle()) {
            let s = shape();
            let mut forward = SwarmMap::empty(&s);
            for d in &ds {
                prop_assert_eq!(check_delta(d, u32::from(d.vehicle), &s, 4), Ok(()));
                forward.apply(d);
            }
            let mut other = SwarmMap::empty(&s);
            for d in shuffled.iter().rev() {
                other.apply(d);
            }
            prop_assert_eq!(&forward, &other);

            // Per-vehicle maps merged in two orders, twice over, give the same map.
            let mut per_vehicle = vec![SwarmMap::empty(&s); 4];
            for d in &shuffled {
                per_vehicle[usize::from(d.vehicle)].apply(d);
            }
            let mut up = SwarmMap::empty(&s);
            for m in &per_vehicle {
                up.merge(m);
            }
            let mut down = SwarmMap::empty(&s);
            for m in per_vehicle.iter().rev().chain(&per_vehicle) {
                down.merge(m);
            }
            prop_assert_eq!(&up, &forward);
            prop_assert_eq!(&down, &forward);
            prop_assert_eq!(check_snapshot(&forward, &s), Ok(()));

            let mut distinct: Vec<SwarmCell> = ds.iter().flat_map(|d| d.cells.clone()).collect();
            distinct.sort();
            distinct.dedup();
            prop_assert_eq!(forward.count(), distinct.len());
            let listed: Vec<(u16, u16)> = distinct.iter().map(|c| (c.room, c.cell)).collect();
            prop_assert_eq!(forward.cells().collect::<Vec<_>>(), listed);
        }
    }

    #[test]
    fn rejection_counts_and_summary() {
        let mut counts = RejectionCounts::default();
        assert_eq!(counts.total(), 0);
        assert_eq!(counts.summary(), "swarm messages refused: 0");
        let s = shape();
        let refusals = [
            check_delta(&delta(1, &[]), 2, &s, 4),
            check_pose(&pose(1), 0, 4),
            check_delta(&delta(1, &[(0, 4)]), 1, &s, 4),
            check_snapshot(&SwarmMap::empty(&MapShape::new(vec![])), &s),
        ];
        for r in &refusals {
            counts.count(r.as_ref().unwrap_err());
        }
        assert_eq!(counts.forged_sender, 2);
        assert_eq!(counts.not_explorable, 1);
        assert_eq!(counts.bad_snapshot, 1);
        assert_eq!(counts.total(), 4);
        assert_eq!(
            counts.summary(),
            "swarm messages refused: 4 (not explorable 1, forged sender 2, bad snapshot 1)"
        );
    }

    #[test]
    #[cfg(feature = "io")]
    fn swarm_keys() {
        let keys = crate::MissionKeys::new("demo").unwrap();
        assert_eq!(keys.swarm_delta(3), "scoutflow/demo/uav/3/delta");
        assert_eq!(keys.swarm_claim(0), "scoutflow/demo/uav/0/claim");
        assert_eq!(keys.swarm_pose(12), "scoutflow/demo/uav/12/pose");
        assert_eq!(keys.swarm_map(), "scoutflow/demo/swarm/map");
        assert_eq!(keys.command(), "scoutflow/demo/command");
        assert_eq!(keys.every_vehicle(LEAF_DELTA), "scoutflow/demo/uav/*/delta");
        assert_eq!(keys.vehicle_of(&keys.swarm_delta(3)), Some(3));
        assert_eq!(keys.vehicle_of(&keys.swarm_claim(7)), Some(7));
        assert_eq!(keys.vehicle_of(&keys.swarm_pose(12)), Some(12));
        assert_eq!(keys.vehicle_of(&keys.swarm_map()), None);
        assert_eq!(keys.vehicle_of(&keys.command()), None);
    }

    /// Two Zenoh sessions on loopback: a delta on vehicle 2's key is taken, one that claims to
    /// be vehicle 1's on the same key is refused as forged.
    #[test]
    #[cfg(feature = "io")]
    fn deltas_over_zenoh_are_checked_by_key() {
        use std::time::{Duration, Instant};

        use crate::{MissionKeys, WirePublisher, WireSubscriber, ZenohOptions};

        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let listener = ZenohOptions {
            listen: vec![endpoint.clone()],
            ..ZenohOptions::default()
        }
        .open()
        .unwrap();
        let talker = ZenohOptions {
            connect: vec![endpoint],
            ..ZenohOptions::default()
        }
        .open()
        .unwrap();
        let keys = MissionKeys::new(&format!("swarm{}", std::process::id())).unwrap();
        let deltas =
            WireSubscriber::<SwarmDelta>::declare(&listener, &keys.every_vehicle(LEAF_DELTA))
                .unwrap();
        let out = WirePublisher::<SwarmDelta>::declare(&talker, &keys.swarm_delta(2)).unwrap();
        let s = shape();
        let good = delta(2, &[(1, 0), (2, 1)]);

        // Send until the route is up (bounded), then once more with a forged sender.
        let deadline = Instant::now() + Duration::from_secs(10);
        let (key, got) = loop {
            out.send(&good).unwrap();
            if let Some(r) = deltas.recv_timeout(Duration::from_millis(100)).unwrap() {
                break r;
            }
            assert!(Instant::now() < deadline, "no delta arrived within 10 s");
        };
        while deltas
            .recv_timeout(Duration::from_millis(100))
            .unwrap()
            .is_some()
        {}
        assert_eq!(got, good);
        let sender = keys.vehicle_of(&key).unwrap();
        assert_eq!(sender, 2);
        assert_eq!(check_delta(&got, sender, &s, 4), Ok(()));

        out.send(&delta(1, &[(1, 1)])).unwrap();
        let (key, forged) = deltas
            .recv_timeout(Duration::from_secs(5))
            .unwrap()
            .unwrap();
        let mut counts = RejectionCounts::default();
        let r = check_delta(&forged, keys.vehicle_of(&key).unwrap(), &s, 4);
        assert_eq!(
            r,
            Err(SwarmRejection::ForgedSender {
                key_vehicle: 2,
                claimed: 1
            })
        );
        counts.count(r.as_ref().unwrap_err());
        assert_eq!(
            counts.summary(),
            "swarm messages refused: 1 (forged sender 1)"
        );
    }
}
