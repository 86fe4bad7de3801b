//! Off-board messages (Zenoh) and the one place that knows their codec.
//!
//! A frame is `[WIRE_VERSION, kind, postcard bytes...]`. [`decode`] is the only decoder: it
//! refuses a frame over [`MAX_FRAME_BYTES`] before looking inside, a wrong version or kind, bad
//! postcard, and trailing bytes; it never panics. [`DropCounter`] counts what a receiver refused.

use std::sync::atomic::{AtomicU64, Ordering};

use scoutflow_msg::Pose2;
use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// Version byte of every frame; bump it when a message changes shape.
pub const WIRE_VERSION: u8 = 2;
/// Largest frame accepted or produced, bytes (header included).
pub const MAX_FRAME_BYTES: usize = 64 * 1024;
/// Bytes before the postcard body: version and kind.
pub const HEADER_BYTES: usize = 2;

/// A message that travels off board.
pub trait WireMessage: Serialize + DeserializeOwned {
    /// The kind byte that names this message type in a frame.
    const KIND: u8;
}

/// What a vehicle is doing, as the ground station sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum VehicleMode {
    /// Waiting for a plan.
    Idle,
    /// Searching a room.
    Searching,
    /// Flying to a room.
    Transit,
    /// Mission done; hovering.
    Done,
    /// Collided and stopped.
    Collided,
    /// Hovering at its start until the ground station orders the start (`scoutflow swarm --hold`).
    Waiting,
    /// Stopped searching and hovering: the ground station ordered an abort.
    Aborted,
}

/// Search progress of one room.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoomProgress {
    /// Room index in the map.
    pub room: u32,
    /// Area explored so far, square metres.
    pub explored_m2: f64,
    /// Area of the room's free cells, square metres.
    pub total_m2: f64,
    /// Whether the room reached the search threshold (or was marked searched).
    pub searched: bool,
}

/// A vehicle's status, published on `.../uav/<id>/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleStatus {
    /// Vehicle id.
    pub vehicle_id: u32,
    /// Time of the status, seconds.
    pub time_s: f64,
    /// Pose estimate.
    pub pose: Pose2,
    /// What the vehicle is doing.
    pub mode: VehicleMode,
    /// The room it is in, if inside one.
    pub room: Option<u32>,
    /// Progress of every room it knows, by room index.
    pub rooms: Vec<RoomProgress>,
    /// The hazard rays its local planner saw last, metres, evenly spaced counter-clockwise from
    /// the heading (36 rays: 0, 10, ..., 350 degrees); empty while it hovers with no task.
    pub rays_m: Vec<f32>,
}

impl WireMessage for VehicleStatus {
    const KIND: u8 = 1;
}

/// One explored 0.5 m cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellIndex {
    /// Room index.
    pub room: u32,
    /// Cell column in the room.
    pub ix: u16,
    /// Cell row in the room.
    pub iy: u16,
}

/// Map traffic to the ground station, published on `.../uav/<id>/map`: the global observation
/// plus the cells explored since the last update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapUpdate {
    /// Vehicle id.
    pub vehicle_id: u32,
    /// Time of the update, seconds.
    pub time_s: f64,
    /// Room the vehicle is in.
    pub location: u32,
    /// Per room: searched (or claimed) or not.
    pub searched: Vec<bool>,
    /// Cells newly explored since the previous update.
    pub newly_explored: Vec<CellIndex>,
}

impl WireMessage for MapUpdate {
    const KIND: u8 = 2;
}

/// What the global planner asks a vehicle to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanAction {
    /// Search the target room (the vehicle is in it).
    Search,
    /// Fly to the target room.
    MoveTo,
    /// Nothing left: stop.
    Finish,
}

/// A global plan for one vehicle, published on `.../uav/<id>/plan`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GlobalPlan {
    /// Vehicle id.
    pub vehicle_id: u32,
    /// Plan number, counting from 0 per vehicle; a newer plan replaces an older one.
    pub seq: u64,
    /// The macro action.
    pub action: PlanAction,
    /// The target room index.
    pub target_room: u32,
}

impl WireMessage for GlobalPlan {
    const KIND: u8 = 3;
}

/// Phase of a mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MissionPhase {
    /// Vehicles are starting.
    Starting,
    /// Searching.
    Running,
    /// Every room searched.
    Completed,
    /// Gave up (collision, time limit or a node that stayed down).
    Failed,
}

/// The mission state, answered by the queryable on `scoutflow/<mission>/state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionState {
    /// Mission name.
    pub mission: String,
    /// Mission time, seconds.
    pub time_s: f64,
    /// Phase.
    pub phase: MissionPhase,
    /// Per room: searched or not.
    pub searched: Vec<bool>,
    /// Ids of the vehicles taking part.
    pub vehicles: Vec<u32>,
}

impl WireMessage for MissionState {
    const KIND: u8 = 4;
}

/// Why a frame was refused or could not be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// The frame is larger than [`MAX_FRAME_BYTES`].
    #[error("frame of {0} bytes exceeds the {MAX_FRAME_BYTES}-byte limit")]
    Oversize(usize),
    /// The frame is shorter than its header.
    #[error("frame of {0} bytes is shorter than the header")]
    Truncated(usize),
    /// The version byte is not [`WIRE_VERSION`].
    #[error("wire version {0}, expected {WIRE_VERSION}")]
    Version(u8),
    /// The kind byte names another message type.
    #[error("message kind {found}, expected {expected}")]
    Kind {
        /// Kind in the frame.
        found: u8,
        /// Kind of the requested type.
        expected: u8,
    },
    /// The body is not a valid postcard encoding of the type.
    #[error("malformed body: {0}")]
    Malformed(String),
    /// Bytes were left after the message.
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
    /// Encoding failed (a message too large to send).
    #[error("cannot encode: {0}")]
    Encode(String),
}

/// Encodes a message into a frame.
pub fn encode<T: WireMessage>(msg: &T) -> Result<Vec<u8>, CodecError> {
    let mut out = vec![WIRE_VERSION, T::KIND];
    let body = postcard::to_allocvec(msg).map_err(|e| CodecError::Encode(e.to_string()))?;
    if body.len() + HEADER_BYTES > MAX_FRAME_BYTES {
        return Err(CodecError::Encode(format!(
            "{} bytes exceed the {MAX_FRAME_BYTES}-byte limit",
            body.len() + HEADER_BYTES
        )));
    }
    out.extend_from_slice(&body);
    Ok(out)
}

/// The one strict decoder: size limit first, then version, kind, body, no trailing bytes.
pub fn decode<T: WireMessage>(frame: &[u8]) -> Result<T, CodecError> {
    if frame.len() > MAX_FRAME_BYTES {
        return Err(CodecError::Oversize(frame.len()));
    }
    let [version, kind, body @ ..] = frame else {
        return Err(CodecError::Truncated(frame.len()));
    };
    if *version != WIRE_VERSION {
        return Err(CodecError::Version(*version));
    }
    if *kind != T::KIND {
        return Err(CodecError::Kind {
            found: *kind,
            expected: T::KIND,
        });
    }
    let (msg, rest) =
        postcard::take_from_bytes::<T>(body).map_err(|e| CodecError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(CodecError::Trailing(rest.len()));
    }
    Ok(msg)
}

/// Counts of frames a receiver refused, by reason. Shared between threads.
#[derive(Debug, Default)]
pub struct DropCounter {
    oversize: AtomicU64,
    truncated: AtomicU64,
    version: AtomicU64,
    kind: AtomicU64,
    malformed: AtomicU64,
    trailing: AtomicU64,
}

/// A snapshot of a [`DropCounter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DropCounts {
    /// Frames over the size limit.
    pub oversize: u64,
    /// Frames shorter than the header.
    pub truncated: u64,
    /// Frames with another version.
    pub version: u64,
    /// Frames of another message kind.
    pub kind: u64,
    /// Frames whose body did not decode.
    pub malformed: u64,
    /// Frames with trailing bytes.
    pub trailing: u64,
}

impl DropCounts {
    /// All drops together.
    pub fn total(&self) -> u64 {
        self.oversize + self.truncated + self.version + self.kind + self.malformed + self.trailing
    }
}

impl DropCounter {
    /// Decodes a frame; on failure counts it, logs it at debug level and returns `None`.
    pub fn decode<T: WireMessage>(&self, frame: &[u8]) -> Option<T> {
        match decode::<T>(frame) {
            Ok(msg) => Some(msg),
            Err(e) => {
                self.count(&e);
                tracing::debug!(error = %e, "dropped a frame");
                None
            }
        }
    }

    /// Counts one refusal.
    pub fn count(&self, e: &CodecError) {
        let c = match e {
            CodecError::Oversize(_) => &self.oversize,
            CodecError::Truncated(_) => &self.truncated,
            CodecError::Version(_) => &self.version,
            CodecError::Kind { .. } => &self.kind,
            CodecError::Malformed(_) | CodecError::Encode(_) => &self.malformed,
            CodecError::Trailing(_) => &self.trailing,
        };
        c.fetch_add(1, Ordering::Relaxed);
    }

    /// The counts so far.
    pub fn snapshot(&self) -> DropCounts {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        DropCounts {
            oversize: get(&self.oversize),
            truncated: get(&self.truncated),
            version: get(&self.version),
            kind: get(&self.kind),
            malformed: get(&self.malformed),
            trailing: get(&self.trailing),
        }
    }
}

#[cfg(test)]
#[path = "wire_tests.rs"]
mod tests;
