//! On-board payloads: fixed-size `#[repr(C)]` `Copy` structs that travel through iceoryx2 shared
//! memory unchanged (zero-copy), with conversions to and from the `scoutflow-msg` types.
//!
//! Every field is a plain number or an array of numbers, so each struct is `ZeroCopySend` (no
//! pointers, no heap). Enumerations travel as `u8` codes and are checked when read back
//! ([`ObservationSample::view`]): shared memory is trusted for layout, not for meaning.
// The `ZeroCopySend` derive expands to an `unsafe impl`; its soundness is what `#[repr(C)]` and
// plain-number fields guarantee, which the derive itself checks field by field.
#![allow(unsafe_code)]

use crate::wire::WireMessage;
#[cfg(feature = "io")]
use iceoryx2::prelude::ZeroCopySend;
use scoutflow_map::RoomKind;
use scoutflow_msg::{
    BodyVelocity, GlobalObservation, LocalAction, Pose2, SearchObservation, TRANSIT_OBS_LEN,
    TransitObservation,
};
use serde::{Deserialize, Serialize};

/// Capacity of [`ObservationSample::values`] (the longer of the two observation vectors).
pub const OBSERVATION_CAPACITY: usize = TRANSIT_OBS_LEN;

/// What iceoryx2 needs of a payload to move it through shared memory untouched
/// (`ZeroCopySend`); without the `io` feature (the wire types alone, as the Python binding
/// decodes them) nothing.
#[cfg(feature = "io")]
pub trait ShmSafe: ZeroCopySend {}
#[cfg(feature = "io")]
impl<T: ZeroCopySend> ShmSafe for T {}
/// What iceoryx2 needs of a payload (nothing without the `io` feature).
#[cfg(not(feature = "io"))]
pub trait ShmSafe {}
#[cfg(not(feature = "io"))]
impl<T> ShmSafe for T {}

/// A type that can be sent over an on-board (iceoryx2) service.
pub trait OnboardPayload: ShmSafe + Copy + core::fmt::Debug + Send + 'static {
    /// The topic this payload uses by default (last part of the service name).
    const TOPIC: &'static str;
}

/// One pose sample: the pose estimate and the measured body velocity of a vehicle at a time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::PoseSample"))]
#[repr(C)]
pub struct PoseSample {
    /// Time of the sample (simulated or real), seconds.
    pub time_s: f64,
    /// Estimated position x in the world frame, metres.
    pub x_m: f64,
    /// Estimated position y in the world frame, metres.
    pub y_m: f64,
    /// Estimated heading, radians counter-clockwise from world +x.
    pub yaw_rad: f64,
    /// Measured forward speed in the body frame, metres per second.
    pub vx_mps: f64,
    /// Measured leftward speed in the body frame, metres per second.
    pub vy_mps: f64,
    /// Measured yaw rate, radians per second.
    pub yaw_rate_radps: f64,
    /// Sequence number, counting from 0 per publisher.
    pub seq: u64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// Explicit padding (keeps the layout free of hidden bytes); always 0.
    pub reserved: u32,
}

impl PoseSample {
    /// A sample from the message types.
    pub fn new(time_s: f64, vehicle_id: u32, seq: u64, pose: Pose2, vel: BodyVelocity) -> Self {
        Self {
            time_s,
            x_m: pose.x_m,
            y_m: pose.y_m,
            yaw_rad: pose.yaw_rad,
            vx_mps: vel.vx_mps,
            vy_mps: vel.vy_mps,
            yaw_rate_radps: vel.yaw_rate_radps,
            seq,
            vehicle_id,
            reserved: 0,
        }
    }

    /// The pose estimate.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x_m, self.y_m, self.yaw_rad)
    }

    /// The measured body velocity.
    pub fn velocity(&self) -> BodyVelocity {
        BodyVelocity::new(self.vx_mps, self.vy_mps, self.yaw_rate_radps)
    }
}

impl OnboardPayload for PoseSample {
    const TOPIC: &'static str = "pose";
}

/// What an [`ObservationSample`] holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ObservationMode {
    /// No task: hover (no values).
    Hover = 0,
    /// Search observation (47 values) for a room of a kind.
    Search = 1,
    /// Transit observation (48 values).
    Transit = 2,
}

/// The wire code of a room kind in [`ObservationSample::room_kind`].
pub fn room_kind_code(kind: RoomKind) -> u8 {
    match kind {
        RoomKind::Empty => 0,
        RoomKind::OneObstacle => 1,
        RoomKind::General => 2,
    }
}

/// The room kind of a wire code, if the code is known.
pub fn room_kind_from_code(code: u8) -> Option<RoomKind> {
    match code {
        0 => Some(RoomKind::Empty),
        1 => Some(RoomKind::OneObstacle),
        2 => Some(RoomKind::General),
        _ => None,
    }
}

/// The local planner's input: a search or transit observation vector, or hover.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::ObservationSample"))]
#[repr(C)]
pub struct ObservationSample {
    /// Time the observation was made, seconds.
    pub time_s: f64,
    /// Sequence number of the pose sample this observation was computed from.
    pub pose_seq: u64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// [`ObservationMode`] code.
    pub mode: u8,
    /// Room kind code ([`room_kind_code`]); meaningful in search mode only, else 0.
    pub room_kind: u8,
    /// Number of valid entries in `values` (47 search, 48 transit, 0 hover).
    pub len: u16,
    /// The observation vector in SPEC.md's order; entries from `len` on are 0.
    pub values: [f32; OBSERVATION_CAPACITY],
}

impl Default for ObservationSample {
    fn default() -> Self {
        Self::hover(0.0, 0, 0)
    }
}

/// A checked view of an [`ObservationSample`].
#[derive(Debug, Clone, PartialEq)]
pub enum ObservationView {
    /// Hover.
    Hover,
    /// Search a room of this kind.
    Search {
        /// Kind of the room being searched.
        kind: RoomKind,
        /// The 47-value observation.
        obs: SearchObservation,
    },
    /// Follow the transit sub-map.
    Transit {
        /// The 48-value observation.
        obs: TransitObservation,
    },
}

/// Why an on-board payload could not be read back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PayloadError {
    /// The mode code is unknown.
    #[error("unknown observation mode code {0}")]
    UnknownMode(u8),
    /// The room kind code is unknown.
    #[error("unknown room kind code {0}")]
    UnknownRoomKind(u8),
    /// A room index beyond the map's rooms.
    #[error("room {0} does not exist")]
    NoSuchRoom(u32),
    /// A room count of 0 or above the payload's capacity.
    #[error("room count {0} is not in 1..=32")]
    RoomCount(u32),
    /// An action or event code that is unknown.
    #[error("unknown action code {0}")]
    UnknownAction(u8),
    /// The length does not match the mode.
    #[error("observation length {len} does not fit mode {mode}")]
    BadLength {
        /// Mode code.
        mode: u8,
        /// Stated length.
        len: u16,
    },
}

impl ObservationSample {
    fn empty(time_s: f64, vehicle_id: u32, pose_seq: u64, mode: ObservationMode) -> Self {
        Self {
            time_s,
            pose_seq,
            vehicle_id,
            mode: mode as u8,
            room_kind: 0,
            len: 0,
            values: [0.0; OBSERVATION_CAPACITY],
        }
    }

    /// A hover sample (no values).
    pub fn hover(time_s: f64, vehicle_id: u32, pose_seq: u64) -> Self {
        Self::empty(time_s, vehicle_id, pose_seq, ObservationMode::Hover)
    }

    /// A search sample for a room of `kind`.
    pub fn search(
        time_s: f64,
        vehicle_id: u32,
        pose_seq: u64,
        kind: RoomKind,
        obs: &SearchObservation,
    ) -> Self {
        let mut s = Self::empty(time_s, vehicle_id, pose_seq, ObservationMode::Search);
        s.room_kind = room_kind_code(kind);
        s.len = obs.len() as u16;
        s.values[..obs.len()].copy_from_slice(obs);
        s
    }

    /// A transit sample.
    pub fn transit(time_s: f64, vehicle_id: u32, pose_seq: u64, obs: &TransitObservation) -> Self {
        let mut s = Self::empty(time_s, vehicle_id, pose_seq, ObservationMode::Transit);
        s.len = obs.len() as u16;
        s.values.copy_from_slice(obs);
        s
    }

    /// Reads the sample back, checking mode, kind and length.
    pub fn view(&self) -> Result<ObservationView, PayloadError> {
        let bad_len = PayloadError::BadLength {
            mode: self.mode,
            len: self.len,
        };
        match self.mode {
            0 if self.len == 0 => Ok(ObservationView::Hover),
            1 => {
                let kind = room_kind_from_code(self.room_kind)
                    .ok_or(PayloadError::UnknownRoomKind(self.room_kind))?;
                let mut obs: SearchObservation = [0.0; scoutflow_msg::SEARCH_OBS_LEN];
                if usize::from(self.len) != obs.len() {
                    return Err(bad_len);
                }
                obs.copy_from_slice(&self.values[..scoutflow_msg::SEARCH_OBS_LEN]);
                Ok(ObservationView::Search { kind, obs })
            }
            2 if usize::from(self.len) == TRANSIT_OBS_LEN => {
                Ok(ObservationView::Transit { obs: self.values })
            }
            0..=2 => Err(bad_len),
            m => Err(PayloadError::UnknownMode(m)),
        }
    }
}

impl OnboardPayload for ObservationSample {
    const TOPIC: &'static str = "observation";
}

/// The local planner's command: the change of the velocity setpoint (SPEC.md's action).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::ActionCommand"))]
#[repr(C)]
pub struct ActionCommand {
    /// Time the command was made, seconds.
    pub time_s: f64,
    /// Sequence number of the pose sample this command answers.
    pub pose_seq: u64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// Change of the body-x setpoint, metres per second.
    pub dvx_mps: f32,
    /// Change of the body-y setpoint, metres per second.
    pub dvy_mps: f32,
    /// Change of the yaw-rate setpoint, radians per second.
    pub dyaw_rate_radps: f32,
}

impl ActionCommand {
    /// A command from the message type.
    pub fn new(time_s: f64, vehicle_id: u32, pose_seq: u64, action: LocalAction) -> Self {
        Self {
            time_s,
            pose_seq,
            vehicle_id,
            dvx_mps: action.dvx_mps,
            dvy_mps: action.dvy_mps,
            dyaw_rate_radps: action.dyaw_rate_radps,
        }
    }

    /// The action as the message type.
    pub fn action(&self) -> LocalAction {
        LocalAction {
            dvx_mps: self.dvx_mps,
            dvy_mps: self.dvy_mps,
            dyaw_rate_radps: self.dyaw_rate_radps,
        }
    }
}

impl OnboardPayload for ActionCommand {
    const TOPIC: &'static str = "command";
}

/// The absolute velocity setpoint that low-level control flies (body frame).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::VelocitySetpoint"))]
#[repr(C)]
pub struct VelocitySetpoint {
    /// Time the setpoint was set, seconds.
    pub time_s: f64,
    /// Forward speed, metres per second.
    pub vx_mps: f64,
    /// Leftward speed, metres per second.
    pub vy_mps: f64,
    /// Yaw rate, radians per second.
    pub yaw_rate_radps: f64,
    /// Sequence number of the pose sample this setpoint answers.
    pub pose_seq: u64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// 1 when the local planner computed this setpoint on this tick (it acts every second
    /// tick), 0 when it repeats the previous one.
    pub fresh: u32,
    /// Steps so far on which the local planner's policy could not act (inference errors),
    /// carried on by low-level control so that the simulator's summary counts them.
    pub inference_errors: u32,
    /// Explicit padding; always 0.
    pub reserved: u32,
}

impl VelocitySetpoint {
    /// A setpoint from the message type (marked fresh).
    pub fn new(time_s: f64, vehicle_id: u32, pose_seq: u64, vel: BodyVelocity) -> Self {
        Self {
            time_s,
            vx_mps: vel.vx_mps,
            vy_mps: vel.vy_mps,
            yaw_rate_radps: vel.yaw_rate_radps,
            pose_seq,
            vehicle_id,
            fresh: 1,
            inference_errors: 0,
            reserved: 0,
        }
    }

    /// The setpoint as the message type.
    pub fn velocity(&self) -> BodyVelocity {
        BodyVelocity::new(self.vx_mps, self.vy_mps, self.yaw_rate_radps)
    }
}

impl OnboardPayload for VelocitySetpoint {
    const TOPIC: &'static str = "setpoint";
}

/// The most neighbours one [`NeighbourSample`] carries (the nearest first).
pub const MAX_NEIGHBOURS: usize = 8;

/// The other vehicles a swarm vehicle's range sensor sees this tick, nearest first: the
/// simulator plays that sensor and sends it with each pose sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::NeighbourSample"))]
#[repr(C)]
pub struct NeighbourSample {
    /// Sequence number: the pose sample's it goes with.
    pub seq: u64,
    /// Their positions minus ours, world frame, metres (x).
    pub rel_x_m: [f64; MAX_NEIGHBOURS],
    /// Their positions minus ours, world frame, metres (y).
    pub rel_y_m: [f64; MAX_NEIGHBOURS],
    /// Their vehicle ids.
    pub ids: [u32; MAX_NEIGHBOURS],
    /// How many entries are in use.
    pub count: u32,
    /// Explicit padding; always 0.
    pub reserved: u32,
}

impl NeighbourSample {
    /// The sample for pose sample `seq` from `(id, rel)` pairs, nearest first, at most
    /// [`MAX_NEIGHBOURS`] kept.
    pub fn new(seq: u64, near: &[(u32, [f64; 2])]) -> Self {
        let mut sorted: Vec<(u32, [f64; 2])> = near.to_vec();
        sorted.sort_by(|a, b| {
            a.1[0]
                .hypot(a.1[1])
                .total_cmp(&b.1[0].hypot(b.1[1]))
                .then(a.0.cmp(&b.0))
        });
        let mut out = Self {
            seq,
            ..Self::default()
        };
        for (k, (id, rel)) in sorted.iter().take(MAX_NEIGHBOURS).enumerate() {
            out.ids[k] = *id;
            out.rel_x_m[k] = rel[0];
            out.rel_y_m[k] = rel[1];
            out.count += 1;
        }
        out
    }

    /// The entries in use, `(id, rel)`; a count above the capacity reads as the capacity.
    pub fn entries(&self) -> impl Iterator<Item = (u32, [f64; 2])> + '_ {
        let n = (self.count as usize).min(MAX_NEIGHBOURS);
        (0..n).map(|k| (self.ids[k], [self.rel_x_m[k], self.rel_y_m[k]]))
    }
}

impl OnboardPayload for NeighbourSample {
    const TOPIC: &'static str = "neighbours";
}

/// A tick of the clock: in lockstep mode the simulator advances only when every node has
/// answered the tick with a [`TickAck`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::ClockTick"))]
#[repr(C)]
pub struct ClockTick {
    /// Tick number, counting from 0.
    pub tick: u64,
    /// Simulated time at this tick, seconds.
    pub sim_time_s: f64,
    /// Simulated time step from this tick to the next, seconds.
    pub dt_s: f64,
    /// 1 when this is the last tick (nodes shut down after answering), else 0.
    pub last: u8,
    /// Explicit padding; always 0.
    pub reserved: [u8; 7],
}

impl OnboardPayload for ClockTick {
    const TOPIC: &'static str = "clock";
}

/// A node's answer to a [`ClockTick`]: it has consumed that tick's inputs and sent its outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::TickAck"))]
#[repr(C)]
pub struct TickAck {
    /// The tick answered.
    pub tick: u64,
    /// Index of the answering node in the graph (assigned by the launcher).
    pub node_index: u32,
    /// 0 when the node is fine, otherwise a node-specific failure code.
    pub status: u32,
}

impl OnboardPayload for TickAck {
    const TOPIC: &'static str = "clock_ack";
}

/// Most rooms a launched graph's payloads carry (the global observation's bitmask, the map
/// status's per-room counts).
pub const MAX_ROOMS: usize = 32;

/// The global planner's input (SPEC.md's global observation), sent when a macro action is due.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::GlobalObsSample"))]
#[repr(C)]
pub struct GlobalObsSample {
    /// Request number, counting from 1 per map manager; the plan answering it carries it back.
    pub seq: u64,
    /// Time of the request, seconds.
    pub time_s: f64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// The room the vehicle is in.
    pub location: u32,
    /// Number of rooms of the map (at most [`MAX_ROOMS`]).
    pub n_rooms: u32,
    /// Explicit padding; always 0.
    pub reserved: u32,
    /// Bit r set: room r is searched.
    pub searched_mask: u64,
}

impl GlobalObsSample {
    /// A request from the message type; `None` when the map has more than [`MAX_ROOMS`] rooms
    /// or the location is not one of them.
    pub fn new(seq: u64, time_s: f64, vehicle_id: u32, obs: &GlobalObservation) -> Option<Self> {
        let n = obs.searched.len();
        if n > MAX_ROOMS || obs.location >= n {
            return None;
        }
        let mask = obs
            .searched
            .iter()
            .enumerate()
            .filter(|(_, s)| **s)
            .fold(0u64, |m, (r, _)| m | (1 << r));
        Some(Self {
            seq,
            time_s,
            vehicle_id,
            location: obs.location as u32,
            n_rooms: n as u32,
            reserved: 0,
            searched_mask: mask,
        })
    }

    /// The checked global observation.
    pub fn observation(&self) -> Result<GlobalObservation, PayloadError> {
        let n = self.n_rooms as usize;
        if n == 0 || n > MAX_ROOMS {
            return Err(PayloadError::RoomCount(self.n_rooms));
        }
        if self.location as usize >= n {
            return Err(PayloadError::NoSuchRoom(self.location));
        }
        if n < 64 && self.searched_mask >> n != 0 {
            return Err(PayloadError::NoSuchRoom(
                63 - self.searched_mask.leading_zeros(),
            ));
        }
        Ok(GlobalObservation {
            location: self.location as usize,
            searched: (0..n).map(|r| self.searched_mask & (1 << r) != 0).collect(),
        })
    }
}

impl OnboardPayload for GlobalObsSample {
    const TOPIC: &'static str = "global";
}

/// The global planner's answer to a [`GlobalObsSample`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::PlanSample"))]
#[repr(C)]
pub struct PlanSample {
    /// The request answered ([`GlobalObsSample::seq`]).
    pub seq: u64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// The room to search (when it is the vehicle's location) or fly to.
    pub room: u32,
    /// 0: go to (or search) `room`; 1: nothing left, finish.
    pub action: u8,
    /// Explicit padding; always 0.
    pub reserved: [u8; 7],
}

impl PlanSample {
    /// The answer to request `seq`: a room, or `None` for "finish".
    pub fn new(seq: u64, vehicle_id: u32, decision: Option<usize>) -> Self {
        Self {
            seq,
            vehicle_id,
            room: decision.map_or(0, |r| r as u32),
            action: u8::from(decision.is_none()),
            reserved: [0; 7],
        }
    }

    /// The checked decision: `Some(room)` or `None` (finish); `n_rooms` bounds the room.
    pub fn decision(&self, n_rooms: usize) -> Result<Option<usize>, PayloadError> {
        match self.action {
            0 if (self.room as usize) < n_rooms => Ok(Some(self.room as usize)),
            0 => Err(PayloadError::NoSuchRoom(self.room)),
            1 => Ok(None),
            a => Err(PayloadError::UnknownAction(a)),
        }
    }
}

impl OnboardPayload for PlanSample {
    const TOPIC: &'static str = "plan";
}

/// The map manager's answer to a tick, for the clock source: what completed, what was done
/// about the plan, the task in hand, and the believed explored cells per room.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "io", derive(ZeroCopySend))]
#[cfg_attr(feature = "io", type_name("scoutflow::MapStatusSample"))]
#[repr(C)]
pub struct MapStatusSample {
    /// Time of the tick, seconds.
    pub time_s: f64,
    /// The pose sample (tick) answered.
    pub pose_seq: u64,
    /// Vehicle id.
    pub vehicle_id: u32,
    /// Room of the task in hand (the location when idle).
    pub room: u32,
    /// Room of the completed macro action (when `completed` is not 0).
    pub completed_room: u32,
    /// Room of the action taken (search and move).
    pub action_room: u32,
    /// Task in hand: 0 idle, 1 search, 2 transit.
    pub mode: u8,
    /// Completed this tick: 0 nothing, 1 searched, 2 arrived.
    pub completed: u8,
    /// Done about the plan this tick: 0 nothing, 1 search, 2 move, 3 done, 4 partial (nothing it
    /// can do is left; `left` says why for each room given up).
    pub action: u8,
    /// Number of valid entries of `belief_explored`.
    pub n_rooms: u8,
    /// Explicit padding; always 0.
    pub reserved: u32,
    /// Cells the map manager believes explored, per room.
    pub belief_explored: [u32; MAX_ROOMS],
    /// Per room, why the map manager gave it up: 0 it did not, else the code of
    /// `scoutflow_runner::StuckReason` (1 to [`MAX_LEFT_CODE`]).
    pub left: [u8; MAX_ROOMS],
}

/// The largest reason code of [`MapStatusSample::left`].
pub const MAX_LEFT_CODE: u8 = 7;

impl Default for MapStatusSample {
    fn default() -> Self {
        Self {
            time_s: 0.0,
            pose_seq: 0,
            vehicle_id: 0,
            room: 0,
            completed_room: 0,
            action_room: 0,
            mode: 0,
            completed: 0,
            action: 0,
            n_rooms: 0,
            reserved: 0,
            belief_explored: [0; MAX_ROOMS],
            left: [0; MAX_ROOMS],
        }
    }
}

impl MapStatusSample {
    /// Checks the codes: mode, completed and action in range, `n_rooms` at most [`MAX_ROOMS`],
    /// rooms below `n_rooms`.
    pub fn check(&self) -> Result<(), PayloadError> {
        let n = usize::from(self.n_rooms);
        if n == 0 || n > MAX_ROOMS {
            return Err(PayloadError::RoomCount(u32::from(self.n_rooms)));
        }
        if self.mode > 2 {
            return Err(PayloadError::UnknownMode(self.mode));
        }
        if self.completed > 2 {
            return Err(PayloadError::UnknownAction(self.completed));
        }
        if self.action > 4 {
            return Err(PayloadError::UnknownAction(self.action));
        }
        for room in [self.room, self.completed_room, self.action_room] {
            if room as usize >= n {
                return Err(PayloadError::NoSuchRoom(room));
            }
        }
        if let Some(&code) = self.left.iter().find(|&&c| c > MAX_LEFT_CODE) {
            return Err(PayloadError::UnknownAction(code));
        }
        Ok(())
    }

    /// The believed explored cells of the valid rooms.
    pub fn belief(&self) -> Vec<usize> {
        self.belief_explored[..usize::from(self.n_rooms).min(MAX_ROOMS)]
            .iter()
            .map(|&c| c as usize)
            .collect()
    }
}

impl OnboardPayload for MapStatusSample {
    const TOPIC: &'static str = "status";
}

/// The Zenoh form of an [`ObservationSample`]: only the valid values travel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationWire {
    /// See [`ObservationSample::time_s`].
    pub time_s: f64,
    /// See [`ObservationSample::pose_seq`].
    pub pose_seq: u64,
    /// See [`ObservationSample::vehicle_id`].
    pub vehicle_id: u32,
    /// See [`ObservationSample::mode`].
    pub mode: u8,
    /// See [`ObservationSample::room_kind`].
    pub room_kind: u8,
    /// The valid values.
    pub values: Vec<f32>,
}

/// A payload that travels on either transport: as itself over iceoryx2, as [`Self::Wire`] over
/// Zenoh. Which one an edge uses follows from where its nodes live (`scoutflow-graph`).
pub trait PortPayload: OnboardPayload {
    /// The off-board form.
    type Wire: WireMessage;
    /// The off-board form of this sample.
    fn to_wire(&self) -> Self::Wire;
    /// A sample from its off-board form, checked.
    fn from_wire(wire: Self::Wire) -> Result<Self, PayloadError>;
}

macro_rules! same_on_the_wire {
    ($($t:ty = $kind:expr),* $(,)?) => {$(
        impl WireMessage for $t {
            const KIND: u8 = $kind;
        }
        impl PortPayload for $t {
            type Wire = $t;
            fn to_wire(&self) -> $t {
                *self
            }
            fn from_wire(wire: $t) -> Result<Self, PayloadError> {
                Ok(wire)
            }
        }
    )*};
}

same_on_the_wire!(
    PoseSample = 16,
    VelocitySetpoint = 17,
    ClockTick = 18,
    TickAck = 19,
    ActionCommand = 20,
    GlobalObsSample = 21,
    PlanSample = 22,
    MapStatusSample = 23,
);

impl WireMessage for ObservationWire {
    const KIND: u8 = 24;
}

impl PortPayload for ObservationSample {
    type Wire = ObservationWire;

    fn to_wire(&self) -> ObservationWire {
        let n = usize::from(self.len).min(OBSERVATION_CAPACITY);
        ObservationWire {
            time_s: self.time_s,
            pose_seq: self.pose_seq,
            vehicle_id: self.vehicle_id,
            mode: self.mode,
            room_kind: self.room_kind,
            values: self.values[..n].to_vec(),
        }
    }

    fn from_wire(wire: ObservationWire) -> Result<Self, PayloadError> {
        let n = wire.values.len();
        if n > OBSERVATION_CAPACITY {
            return Err(PayloadError::BadLength {
                mode: wire.mode,
                len: u16::try_from(n).unwrap_or(u16::MAX),
            });
        }
        let mut values = [0.0; OBSERVATION_CAPACITY];
        values[..n].copy_from_slice(&wire.values);
        let sample = Self {
            time_s: wire.time_s,
            pose_seq: wire.pose_seq,
            vehicle_id: wire.vehicle_id,
            mode: wire.mode,
            room_kind: wire.room_kind,
            len: n as u16,
            values,
        };
        sample.view()?;
        Ok(sample)
    }
}

#[cfg(test)]
#[path = "payload_tests.rs"]
mod tests;
