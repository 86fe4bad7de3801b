use super::*;

#[test]
fn pose_round_trip() {
    let p = Pose2::new(1.5, -2.0, 0.3);
    let v = BodyVelocity::new(0.4, -0.1, 0.05);
    let s = PoseSample::new(12.5, 3, 77, p, v);
    assert_eq!(s.pose(), p);
    assert_eq!(s.velocity(), v);
    assert_eq!((s.vehicle_id, s.seq, s.time_s), (3, 77, 12.5));
}

#[test]
fn observation_views() {
    let mut search = [0.0f32; 47];
    search[46] = 0.25;
    let s = ObservationSample::search(1.0, 0, 5, RoomKind::OneObstacle, &search);
    assert_eq!(
        s.view(),
        Ok(ObservationView::Search {
            kind: RoomKind::OneObstacle,
            obs: search
        })
    );
    let transit = [0.5f32; 48];
    let t = ObservationSample::transit(1.0, 0, 6, &transit);
    assert_eq!(t.view(), Ok(ObservationView::Transit { obs: transit }));
    assert_eq!(
        ObservationSample::hover(0.0, 0, 0).view(),
        Ok(ObservationView::Hover)
    );
}

#[test]
fn observation_garbage_is_refused() {
    let mut s = ObservationSample::transit(0.0, 0, 0, &[0.0; 48]);
    s.len = 47;
    assert_eq!(s.view(), Err(PayloadError::BadLength { mode: 2, len: 47 }));
    s.mode = 9;
    assert_eq!(s.view(), Err(PayloadError::UnknownMode(9)));
    let mut k = ObservationSample::search(0.0, 0, 0, RoomKind::General, &[0.0; 47]);
    k.room_kind = 7;
    assert_eq!(k.view(), Err(PayloadError::UnknownRoomKind(7)));
    let mut h = ObservationSample::hover(0.0, 0, 0);
    h.len = 3;
    assert_eq!(h.view(), Err(PayloadError::BadLength { mode: 0, len: 3 }));
}

#[test]
fn action_and_setpoint_round_trip() {
    let a = LocalAction {
        dvx_mps: 0.25,
        dvy_mps: -0.1,
        dyaw_rate_radps: 0.0,
    };
    assert_eq!(ActionCommand::new(0.0, 1, 2, a).action(), a);
    let v = BodyVelocity::new(1.0, 0.0, -0.2);
    assert_eq!(VelocitySetpoint::new(0.0, 1, 2, v).velocity(), v);
}

#[test]
fn sizes_are_fixed() {
    assert_eq!(core::mem::size_of::<PoseSample>(), 72);
    assert_eq!(core::mem::size_of::<ObservationSample>(), 24 + 4 * 48);
    assert_eq!(core::mem::size_of::<ClockTick>(), 32);
    assert_eq!(core::mem::size_of::<TickAck>(), 16);
}
