//! Off-board frames (`scoutflow_transport::decode`): what every decoded frame must satisfy.

use std::any::type_name;
use std::fmt::Debug;

use scoutflow_transport::wire::{HEADER_BYTES, MAX_FRAME_BYTES, WIRE_VERSION};
use scoutflow_transport::{CodecError, DropCounter, WireMessage, decode, encode};

/// Decodes `frame` as `T` and checks the codec's promises; the message when it decoded.
///
/// - A refusal names the first rule broken, in the documented order: size, header, version,
///   kind, then the body (malformed or trailing bytes); a frame of another kind never decodes.
/// - [`DropCounter::decode`] agrees with [`decode`] and counts exactly the refusals.
/// - A decoded message re-encodes (never over the size limit), to a frame no longer than the
///   one received (postcard's canonical form is its shortest); a re-encoding of the same length
///   is the received frame byte for byte; the re-encoded frame decodes to the same message
///   (compared as bytes of a third encoding, so NaN payloads compare too).
pub fn round_trip<T: WireMessage + Debug>(frame: &[u8]) -> Option<T> {
    let result = decode::<T>(frame);
    check_refusal::<T>(frame, &result);
    let counter = DropCounter::default();
    assert_eq!(
        counter.decode::<T>(frame).is_some(),
        result.is_ok(),
        "DropCounter::decode and decode disagree"
    );
    assert_eq!(counter.snapshot().total(), u64::from(result.is_err()));
    let msg = result.ok()?;
    let name = type_name::<T>();
    let again = encode(&msg).unwrap_or_else(|e| panic!("a decoded {name} does not re-encode: {e}"));
    assert!(
        again.len() <= frame.len(),
        "{name}: re-encoding grew the frame from {} to {} bytes",
        frame.len(),
        again.len()
    );
    if again.len() == frame.len() {
        assert_eq!(
            again, frame,
            "{name}: same length, other bytes after a round trip"
        );
    }
    let back: T = decode(&again)
        .unwrap_or_else(|e| panic!("{name}: the re-encoded frame does not decode: {e}"));
    let third = encode(&back).unwrap_or_else(|e| panic!("{name}: cannot encode again: {e}"));
    assert_eq!(
        third, again,
        "{name}: decode(encode(m)) is not m: {msg:?} vs {back:?}"
    );
    Some(msg)
}

/// The refusal `decode::<T>` must give for `frame` before it looks at the body, if any.
fn header_refusal<T: WireMessage>(frame: &[u8]) -> Option<CodecError> {
    if frame.len() > MAX_FRAME_BYTES {
        Some(CodecError::Oversize(frame.len()))
    } else if frame.len() < HEADER_BYTES {
        Some(CodecError::Truncated(frame.len()))
    } else if frame[0] != WIRE_VERSION {
        Some(CodecError::Version(frame[0]))
    } else if frame[1] != T::KIND {
        Some(CodecError::Kind {
            found: frame[1],
            expected: T::KIND,
        })
    } else {
        None
    }
}

fn check_refusal<T: WireMessage>(frame: &[u8], result: &Result<T, CodecError>) {
    let name = type_name::<T>();
    match (header_refusal::<T>(frame), result) {
        (Some(want), Err(got)) => assert_eq!(&want, got, "{name}: wrong refusal"),
        (Some(want), Ok(_)) => panic!("{name}: decoded a frame that must be refused ({want})"),
        (None, Err(got)) => assert!(
            matches!(got, CodecError::Malformed(_) | CodecError::Trailing(_)),
            "{name}: a body refused as {got:?}"
        ),
        (None, Ok(_)) => {}
    }
}

/// Checks once that a frame over the limit is refused before anything else is looked at (the
/// fuzzer's inputs stay below 64 KiB) and that every message kind byte is distinct.
pub fn static_checks(kinds: &[(&str, u8)]) {
    let mut big = vec![0u8; MAX_FRAME_BYTES + 1];
    big[0] = WIRE_VERSION;
    assert_eq!(
        decode::<scoutflow_transport::GlobalPlan>(&big),
        Err(CodecError::Oversize(MAX_FRAME_BYTES + 1))
    );
    for (i, (a, ka)) in kinds.iter().enumerate() {
        for (b, kb) in &kinds[..i] {
            assert_ne!(ka, kb, "{a} and {b} share kind byte {ka}");
        }
    }
}

/// Every off-board message type and its kind byte (wire, payload, probe and swarm messages).
pub fn all_kinds() -> Vec<(&'static str, u8)> {
    use scoutflow_transport::probe::{ProbeCommand, ProbePose};
    use scoutflow_transport::*;
    fn k<T: WireMessage>() -> (&'static str, u8) {
        (type_name::<T>(), T::KIND)
    }
    vec![
        k::<VehicleStatus>(),
        k::<MapUpdate>(),
        k::<GlobalPlan>(),
        k::<MissionState>(),
        k::<PoseSample>(),
        k::<VelocitySetpoint>(),
        k::<ClockTick>(),
        k::<TickAck>(),
        k::<ActionCommand>(),
        k::<GlobalObsSample>(),
        k::<PlanSample>(),
        k::<MapStatusSample>(),
        k::<ObservationWire>(),
        k::<SwarmDelta>(),
        k::<SwarmClaim>(),
        k::<SwarmPose>(),
        k::<SwarmMap>(),
        k::<MissionCommand>(),
        k::<ProbePose>(),
        k::<ProbeCommand>(),
    ]
}

/// A global observation read back from its payload names a room of the map, and rebuilding the
/// payload from it gives the same payload (its padding aside).
pub fn global_obs(s: &scoutflow_transport::GlobalObsSample) {
    use scoutflow_transport::{GlobalObsSample, MAX_ROOMS};
    let Ok(obs) = s.observation() else { return };
    let n = obs.searched.len();
    assert!((1..=MAX_ROOMS).contains(&n), "{n} rooms accepted");
    assert!(obs.location < n, "location {} of {n} rooms", obs.location);
    let rebuilt = GlobalObsSample::new(s.seq, s.time_s, s.vehicle_id, &obs)
        .expect("an accepted observation rebuilds its payload");
    let mut padded = rebuilt;
    padded.reserved = s.reserved;
    assert_eq!(
        encode(&padded).ok(),
        encode(s).ok(),
        "observation() then GlobalObsSample::new changed the payload"
    );
}

/// A plan's decision names one of the rooms it is checked against, and rebuilding the plan from
/// the decision gives the same decision.
pub fn plan(s: &scoutflow_transport::PlanSample) {
    use scoutflow_transport::PlanSample;
    for n_rooms in [0, 1, 4, 32, usize::MAX] {
        let Ok(decision) = s.decision(n_rooms) else {
            continue;
        };
        if let Some(room) = decision {
            assert!(room < n_rooms, "room {room} accepted of {n_rooms}");
        }
        let rebuilt = PlanSample::new(s.seq, s.vehicle_id, decision);
        assert_eq!(rebuilt.decision(n_rooms), Ok(decision));
    }
}

/// A map status that passes its check names rooms below its room count and reports one belief
/// per room.
pub fn map_status(s: &scoutflow_transport::MapStatusSample) {
    if s.check().is_err() {
        return;
    }
    let n = usize::from(s.n_rooms);
    assert!((1..=scoutflow_transport::MAX_ROOMS).contains(&n));
    for room in [s.room, s.completed_room, s.action_room] {
        assert!((room as usize) < n, "room {room} of {n} accepted");
    }
    assert!(s.mode <= 2 && s.completed <= 2 && s.action <= 4);
    assert_eq!(s.belief().len(), n);
}

/// An observation accepted from the wire has a checked view of the length its mode needs, and
/// goes back to the wire unchanged.
pub fn observation(w: &scoutflow_transport::ObservationWire) {
    use scoutflow_transport::{ObservationSample, ObservationView, PortPayload};
    let Ok(sample) = ObservationSample::from_wire(w.clone()) else {
        return;
    };
    let view = sample
        .view()
        .expect("from_wire accepted a sample whose view is refused");
    let len = match view {
        ObservationView::Hover => 0,
        ObservationView::Search { obs, .. } => obs.len(),
        ObservationView::Transit { obs } => obs.len(),
    };
    assert_eq!(len, w.values.len(), "view length differs from the wire's");
    assert_eq!(
        encode(&sample.to_wire()).ok(),
        encode(w).ok(),
        "from_wire then to_wire changed the observation"
    );
}
