//! Reading the wire without knowing what to expect: every off-board frame names its type in
//! its second byte ([`WireMessage::KIND`]), so any frame on any key decodes to its message
//! (`scoutflow topic list|echo|hz`).

#[cfg(feature = "io")]
use std::sync::Arc;
#[cfg(feature = "io")]
use std::time::{Duration, Instant};

use serde::Serialize;
#[cfg(feature = "io")]
use zenoh::Session;
#[cfg(feature = "io")]
use zenoh::Wait;
#[cfg(feature = "io")]
use zenoh::pubsub::Subscriber;

use crate::fleet::{FleetReport, FleetTick, SwarmFrame};
#[cfg(feature = "io")]
use crate::offboard::{OffboardError, zerr};
use crate::payload::{
    ActionCommand, ClockTick, GlobalObsSample, MapStatusSample, ObservationWire, PlanSample,
    PoseSample, TickAck, VelocitySetpoint,
};
use crate::probe_msg::{ProbeCommand, ProbePose};
#[cfg(feature = "io")]
use crate::queue::BoundedQueue;
use crate::swarm::{MissionCommand, SwarmClaim, SwarmDelta, SwarmMap, SwarmPose};
use crate::wire::{
    CodecError, GlobalPlan, MapUpdate, MissionState, VehicleStatus, WireMessage, decode,
};

/// A frame decoded by its kind byte.
#[derive(Debug, Clone, PartialEq)]
pub struct AnyMessage {
    /// The kind byte.
    pub kind: u8,
    /// The message type's name (`VehicleStatus`).
    pub name: &'static str,
    /// The message, as JSON (its serde form).
    pub json: serde_json::Value,
}

fn as_json<T: WireMessage + Serialize>(
    frame: &[u8],
    name: &'static str,
) -> Result<AnyMessage, CodecError> {
    let msg = decode::<T>(frame)?;
    let json = serde_json::to_value(&msg).map_err(|e| CodecError::Malformed(e.to_string()))?;
    Ok(AnyMessage {
        kind: T::KIND,
        name,
        json,
    })
}

/// The name of the message type of a kind byte, if any.
pub fn kind_name(kind: u8) -> Option<&'static str> {
    KINDS.iter().find(|(k, _)| *k == kind).map(|(_, n)| *n)
}

/// Every kind byte and its type, in kind order.
pub const KINDS: [(u8, &str); 23] = [
    (VehicleStatus::KIND, "VehicleStatus"),
    (MapUpdate::KIND, "MapUpdate"),
    (GlobalPlan::KIND, "GlobalPlan"),
    (MissionState::KIND, "MissionState"),
    (PoseSample::KIND, "PoseSample"),
    (VelocitySetpoint::KIND, "VelocitySetpoint"),
    (ClockTick::KIND, "ClockTick"),
    (TickAck::KIND, "TickAck"),
    (ActionCommand::KIND, "ActionCommand"),
    (GlobalObsSample::KIND, "GlobalObsSample"),
    (PlanSample::KIND, "PlanSample"),
    (MapStatusSample::KIND, "MapStatusSample"),
    (ObservationWire::KIND, "Observation"),
    (FleetTick::KIND, "FleetTick"),
    (FleetReport::KIND, "FleetReport"),
    (SwarmFrame::KIND, "SwarmFrame"),
    (SwarmDelta::KIND, "SwarmDelta"),
    (SwarmClaim::KIND, "SwarmClaim"),
    (SwarmPose::KIND, "SwarmPose"),
    (SwarmMap::KIND, "SwarmMap"),
    (MissionCommand::KIND, "MissionCommand"),
    (ProbePose::KIND, "ProbePose"),
    (ProbeCommand::KIND, "ProbeCommand"),
];

/// Decodes any off-board frame by its kind byte, with the one strict decoder ([`decode`]).
pub fn decode_any(frame: &[u8]) -> Result<AnyMessage, CodecError> {
    let Some(&kind) = frame.get(1) else {
        return Err(CodecError::Truncated(frame.len()));
    };
    let name = kind_name(kind).unwrap_or("?");
    match kind {
        k if k == VehicleStatus::KIND => as_json::<VehicleStatus>(frame, name),
        k if k == MapUpdate::KIND => as_json::<MapUpdate>(frame, name),
        k if k == GlobalPlan::KIND => as_json::<GlobalPlan>(frame, name),
        k if k == MissionState::KIND => as_json::<MissionState>(frame, name),
        k if k == PoseSample::KIND => as_json::<PoseSample>(frame, name),
        k if k == VelocitySetpoint::KIND => as_json::<VelocitySetpoint>(frame, name),
        k if k == ClockTick::KIND => as_json::<ClockTick>(frame, name),
        k if k == TickAck::KIND => as_json::<TickAck>(frame, name),
        k if k == ActionCommand::KIND => as_json::<ActionCommand>(frame, name),
        k if k == GlobalObsSample::KIND => as_json::<GlobalObsSample>(frame, name),
        k if k == PlanSample::KIND => as_json::<PlanSample>(frame, name),
        k if k == MapStatusSample::KIND => as_json::<MapStatusSample>(frame, name),
        k if k == ObservationWire::KIND => as_json::<ObservationWire>(frame, name),
        k if k == FleetTick::KIND => as_json::<FleetTick>(frame, name),
        k if k == FleetReport::KIND => as_json::<FleetReport>(frame, name),
        k if k == SwarmFrame::KIND => as_json::<SwarmFrame>(frame, name),
        k if k == SwarmDelta::KIND => as_json::<SwarmDelta>(frame, name),
        k if k == SwarmClaim::KIND => as_json::<SwarmClaim>(frame, name),
        k if k == SwarmPose::KIND => as_json::<SwarmPose>(frame, name),
        k if k == SwarmMap::KIND => as_json::<SwarmMap>(frame, name),
        k if k == MissionCommand::KIND => as_json::<MissionCommand>(frame, name),
        k if k == ProbePose::KIND => as_json::<ProbePose>(frame, name),
        k if k == ProbeCommand::KIND => as_json::<ProbeCommand>(frame, name),
        other => Err(CodecError::Kind {
            found: other,
            expected: 0,
        }),
    }
}

/// One sample as it arrived: its key, its bytes, when.
#[cfg(feature = "io")]
#[derive(Debug, Clone)]
pub struct RawSample {
    /// The key it was put on.
    pub key: String,
    /// The frame.
    pub bytes: Vec<u8>,
    /// When it arrived here.
    pub at: Instant,
}

/// Frames a [`RawSubscriber`] holds before the oldest is dropped.
#[cfg(feature = "io")]
pub const RAW_QUEUE: usize = 4096;

/// Receives every sample on a key expression, undecoded.
#[cfg(feature = "io")]
#[derive(Debug)]
pub struct RawSubscriber {
    _subscriber: Subscriber<()>,
    queue: Arc<BoundedQueue<RawSample>>,
}

#[cfg(feature = "io")]
impl RawSubscriber {
    /// Declares a subscriber on `key` (wildcards allowed).
    pub fn declare(session: &Session, key: &str) -> Result<Self, OffboardError> {
        let queue = Arc::new(BoundedQueue::new(RAW_QUEUE));
        let q = Arc::clone(&queue);
        let subscriber = session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                q.push(RawSample {
                    key: sample.key_expr().to_string(),
                    bytes: sample.payload().to_bytes().into_owned(),
                    at: Instant::now(),
                })
            })
            .wait()
            .map_err(zerr(format!("declare subscriber {key}")))?;
        Ok(Self {
            _subscriber: subscriber,
            queue,
        })
    }

    /// The next sample, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<RawSample> {
        self.queue.pop_timeout(timeout)
    }
}

/// The keys of the liveliness tokens alive now under `key` (wildcards allowed).
#[cfg(feature = "io")]
pub fn alive_tokens(
    session: &Session,
    key: &str,
    timeout: Duration,
) -> Result<Vec<String>, OffboardError> {
    let replies = session
        .liveliness()
        .get(key.to_string())
        .timeout(timeout)
        .wait()
        .map_err(zerr(format!("liveliness get {key}")))?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            out.push(sample.key_expr().to_string());
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::encode;

    #[test]
    fn every_kind_decodes_by_its_byte_and_garbage_is_refused() {
        let status = VehicleStatus {
            vehicle_id: 3,
            time_s: 1.5,
            pose: scoutflow_msg::Pose2::new(1.0, 2.0, 0.5),
            mode: crate::wire::VehicleMode::Searching,
            room: Some(2),
            rooms: Vec::new(),
            rays_m: vec![1.0; 36],
        };
        let m = decode_any(&encode(&status).unwrap()).unwrap();
        assert_eq!((m.kind, m.name), (1, "VehicleStatus"));
        assert_eq!(m.json["vehicle_id"], 3);
        let pose = PoseSample::default();
        let m = decode_any(&encode(&pose).unwrap()).unwrap();
        assert_eq!(m.name, "PoseSample");
        // Kind bytes are unique and every one has a name.
        let mut kinds: Vec<u8> = KINDS.iter().map(|(k, _)| *k).collect();
        kinds.sort_unstable();
        kinds.dedup();
        assert_eq!(kinds.len(), KINDS.len());
        assert!(decode_any(&[]).is_err());
        assert!(decode_any(&[1]).is_err());
        assert!(decode_any(&[1, 200, 0, 0]).is_err());
        let mut frame = encode(&status).unwrap();
        frame.push(0);
        assert!(matches!(decode_any(&frame), Err(CodecError::Trailing(1))));
    }
}
