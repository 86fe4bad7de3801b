use super::*;
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f64> {
    -1.0e6f64..1.0e6
}

fn pose() -> impl Strategy<Value = Pose2> {
    (finite(), finite(), -4.0f64..4.0).prop_map(|(x, y, yaw)| Pose2::new(x, y, yaw))
}

fn mode() -> impl Strategy<Value = VehicleMode> {
    prop_oneof![
        Just(VehicleMode::Idle),
        Just(VehicleMode::Searching),
        Just(VehicleMode::Transit),
        Just(VehicleMode::Done),
        Just(VehicleMode::Collided),
        Just(VehicleMode::Waiting),
        Just(VehicleMode::Aborted),
    ]
}

fn status() -> impl Strategy<Value = VehicleStatus> {
    let room = (any::<u32>(), finite(), finite()).prop_map(|(room, e, t)| RoomProgress {
        room,
        explored_m2: e,
        total_m2: t,
        searched: room.is_multiple_of(2),
    });
    (
        any::<u32>(),
        finite(),
        pose(),
        mode(),
        proptest::option::of(any::<u32>()),
        proptest::collection::vec(room, 0..20),
        proptest::collection::vec(0.0_f32..10.0, 0..37),
    )
        .prop_map(
            |(vehicle_id, time_s, pose, mode, room, rooms, rays_m)| VehicleStatus {
                vehicle_id,
                time_s,
                pose,
                mode,
                room,
                rooms,
                rays_m,
            },
        )
}

fn map_update() -> impl Strategy<Value = MapUpdate> {
    let cell = (any::<u32>(), any::<u16>(), any::<u16>()).prop_map(|(room, ix, iy)| CellIndex {
        room,
        ix,
        iy,
    });
    (
        any::<u32>(),
        finite(),
        any::<u32>(),
        proptest::collection::vec(any::<bool>(), 0..40),
        proptest::collection::vec(cell, 0..100),
    )
        .prop_map(
            |(vehicle_id, time_s, location, searched, newly_explored)| MapUpdate {
                vehicle_id,
                time_s,
                location,
                searched,
                newly_explored,
            },
        )
}

fn plan() -> impl Strategy<Value = GlobalPlan> {
    let action = prop_oneof![
        Just(PlanAction::Search),
        Just(PlanAction::MoveTo),
        Just(PlanAction::Finish)
    ];
    (any::<u32>(), any::<u64>(), action, any::<u32>()).prop_map(
        |(vehicle_id, seq, action, target_room)| GlobalPlan {
            vehicle_id,
            seq,
            action,
            target_room,
        },
    )
}

fn mission() -> impl Strategy<Value = MissionState> {
    let phase = prop_oneof![
        Just(MissionPhase::Starting),
        Just(MissionPhase::Running),
        Just(MissionPhase::Completed),
        Just(MissionPhase::Failed)
    ];
    (
        "[a-z0-9_-]{0,24}",
        finite(),
        phase,
        proptest::collection::vec(any::<bool>(), 0..40),
        proptest::collection::vec(any::<u32>(), 0..8),
    )
        .prop_map(
            |(mission, time_s, phase, searched, vehicles)| MissionState {
                mission,
                time_s,
                phase,
                searched,
                vehicles,
            },
        )
}

/// Round trip, then every strict prefix and one extra trailing byte must be refused.
fn check_round_trip<T: WireMessage + PartialEq + std::fmt::Debug>(msg: &T) {
    let frame = encode(msg).unwrap();
    assert_eq!(frame[0], WIRE_VERSION);
    assert_eq!(frame[1], T::KIND);
    assert_eq!(&decode::<T>(&frame).unwrap(), msg);
    for cut in 0..frame.len() {
        assert!(decode::<T>(&frame[..cut]).is_err(), "prefix {cut} accepted");
    }
    let mut longer = frame.clone();
    longer.push(0);
    assert_eq!(decode::<T>(&longer), Err(CodecError::Trailing(1)));
}

proptest! {
    #[test]
    fn status_round_trip(m in status()) { check_round_trip(&m); }

    #[test]
    fn map_round_trip(m in map_update()) { check_round_trip(&m); }

    #[test]
    fn plan_round_trip(m in plan()) { check_round_trip(&m); }

    #[test]
    fn mission_round_trip(m in mission()) { check_round_trip(&m); }

    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = decode::<VehicleStatus>(&bytes);
        let _ = decode::<MapUpdate>(&bytes);
        let _ = decode::<GlobalPlan>(&bytes);
        let _ = decode::<MissionState>(&bytes);
    }

    #[test]
    fn garbage_after_a_valid_header_never_panics(
        kind in 1u8..=4,
        body in proptest::collection::vec(any::<u8>(), 0..256),
    ) {
        let mut frame = vec![WIRE_VERSION, kind];
        frame.extend_from_slice(&body);
        let _ = decode::<VehicleStatus>(&frame);
        let _ = decode::<MapUpdate>(&frame);
        let _ = decode::<GlobalPlan>(&frame);
        let _ = decode::<MissionState>(&frame);
    }
}

fn sample_plan() -> GlobalPlan {
    GlobalPlan {
        vehicle_id: 2,
        seq: 9,
        action: PlanAction::MoveTo,
        target_room: 3,
    }
}

#[test]
fn header_is_checked() {
    let frame = encode(&sample_plan()).unwrap();
    assert_eq!(decode::<GlobalPlan>(&[]), Err(CodecError::Truncated(0)));
    assert_eq!(decode::<GlobalPlan>(&[1]), Err(CodecError::Truncated(1)));
    let mut wrong_version = frame.clone();
    wrong_version[0] = WIRE_VERSION + 1;
    assert_eq!(
        decode::<GlobalPlan>(&wrong_version),
        Err(CodecError::Version(WIRE_VERSION + 1))
    );
    assert_eq!(
        decode::<VehicleStatus>(&frame),
        Err(CodecError::Kind {
            found: GlobalPlan::KIND,
            expected: VehicleStatus::KIND
        })
    );
}

#[test]
fn plan_frame_is_hand_computed() {
    // postcard: varint 2, varint 9, enum index 1 (MoveTo), varint 3.
    assert_eq!(
        encode(&sample_plan()).unwrap(),
        vec![WIRE_VERSION, 3, 2, 9, 1, 3]
    );
}

#[test]
fn oversize_is_refused_before_decoding() {
    let mut frame = encode(&sample_plan()).unwrap();
    frame.resize(MAX_FRAME_BYTES + 1, 0);
    assert_eq!(
        decode::<GlobalPlan>(&frame),
        Err(CodecError::Oversize(MAX_FRAME_BYTES + 1))
    );
    let big = MapUpdate {
        vehicle_id: 0,
        time_s: 0.0,
        location: 0,
        searched: vec![],
        newly_explored: vec![
            CellIndex {
                room: 0,
                ix: 0,
                iy: 0
            };
            MAX_FRAME_BYTES
        ],
    };
    assert!(matches!(encode(&big), Err(CodecError::Encode(_))));
}

#[test]
fn huge_length_prefix_is_refused() {
    // A vector claiming u32::MAX elements in a tiny frame.
    // Empty name, time 0.0 (8 bytes), phase 0, then `searched` claims u32::MAX entries.
    let mut frame = vec![WIRE_VERSION, MissionState::KIND, 0];
    frame.extend_from_slice(&0.0f64.to_le_bytes());
    frame.extend_from_slice(&[0, 0xff, 0xff, 0xff, 0xff, 0x0f]);
    assert!(matches!(
        decode::<MissionState>(&frame),
        Err(CodecError::Malformed(_))
    ));
}

#[test]
fn drops_are_counted() {
    let counter = DropCounter::default();
    let good = encode(&sample_plan()).unwrap();
    assert_eq!(counter.decode::<GlobalPlan>(&good), Some(sample_plan()));
    assert_eq!(counter.decode::<GlobalPlan>(&[9, 9, 9]), None);
    assert_eq!(counter.decode::<GlobalPlan>(&[WIRE_VERSION]), None);
    assert_eq!(counter.decode::<VehicleStatus>(&good), None);
    let mut trailing = good.clone();
    trailing.push(1);
    assert_eq!(counter.decode::<GlobalPlan>(&trailing), None);
    let counts = counter.snapshot();
    assert_eq!(
        counts,
        DropCounts {
            version: 1,
            truncated: 1,
            kind: 1,
            trailing: 1,
            ..DropCounts::default()
        }
    );
    assert_eq!(counts.total(), 4);
}
