use super::*;
use crate::payload::{ClockTick, PoseSample, TickAck};
use scoutflow_msg::{BodyVelocity, Pose2};

fn scope(tag: &str) -> VehicleScope {
    VehicleScope::new(&format!("u{}{tag}", std::process::id()), 7).unwrap()
}

/// Removes the domain's files (the persistent global management segment stays after the
/// last node is dropped) and checks nothing is left.
fn clean(scope: &VehicleScope) {
    let report = crate::cleanup::clean_domain(scope).unwrap();
    assert_eq!(report.alive_nodes, 0);
    assert!(crate::cleanup::leftover_files(scope).unwrap().is_empty());
}

#[test]
fn names_follow_the_convention() {
    let s = VehicleScope::new("demo-1", 3).unwrap();
    assert_eq!(
        s.service_name("pose").unwrap(),
        "scoutflow/demo-1/uav3/pose"
    );
    assert_eq!(s.file_prefix(), "sf_demo-1_uav3_");
    assert!(VehicleScope::new("", 0).is_err());
    assert!(VehicleScope::new("a/b", 0).is_err());
    assert!(VehicleScope::new(&"x".repeat(33), 0).is_err());
    assert!(s.service_name("").is_err());
    assert!(s.service_name("a/b").is_err());
}

#[test]
fn samples_arrive_in_order_and_timeouts_are_bounded() {
    let scope = scope("order");
    let node = OnboardNode::create(&scope, "t").unwrap();
    let sub = node.subscriber::<PoseSample>().unwrap();
    let publ = node.publisher::<PoseSample>().unwrap();
    assert_eq!(sub.recv_timeout(Duration::from_millis(5)).unwrap(), None);
    for seq in 0..3 {
        let p = PoseSample::new(0.0, 7, seq, Pose2::default(), BodyVelocity::default());
        assert_eq!(publ.send(p).unwrap(), 1);
    }
    let got: Vec<u64> = (0..3)
        .map(|_| {
            sub.recv_timeout(Duration::from_secs(1))
                .unwrap()
                .unwrap()
                .seq
        })
        .collect();
    assert_eq!(got, vec![0, 1, 2]);
    assert_eq!(sub.try_recv().unwrap(), None);
    publ.send(PoseSample {
        seq: 10,
        ..PoseSample::default()
    })
    .unwrap();
    publ.send(PoseSample {
        seq: 11,
        ..PoseSample::default()
    })
    .unwrap();
    assert_eq!(sub.latest().unwrap().map(|p| p.seq), Some(11));
    drop((sub, publ, node));
    clean(&scope);
}

#[test]
fn a_wait_shorter_than_a_microsecond_still_ends() {
    // iceoryx2 0.10 turns a timeout into SO_RCVTIMEO truncated to microseconds, and zero
    // means "for ever": recv_timeout of 0.5 us once blocked until the next sample (a MAVLink
    // node so stalled in PX4 SITL). Each wait here must end at once, with nothing sent.
    let scope = scope("tiny");
    let (tx, rx) = std::sync::mpsc::channel();
    let s = scope.clone();
    let waiter = std::thread::spawn(move || {
        let node = OnboardNode::create(&s, "t").unwrap();
        let sub = node.subscriber::<PoseSample>().unwrap();
        for ns in [1, 500, 999, 1000, 1500] {
            let got = sub.recv_timeout(Duration::from_nanos(ns)).unwrap();
            tx.send((ns, got)).unwrap();
        }
    });
    for ns in [1, 500, 999, 1000, 1500] {
        let got = rx
            .recv_timeout(Duration::from_secs(5))
            .unwrap_or_else(|_| panic!("recv_timeout({ns} ns) did not return in 5 s"));
        assert_eq!(got, (ns, None));
    }
    waiter.join().unwrap();
    clean(&scope);
}

#[test]
fn waitset_wakes_on_the_input_that_arrived() {
    let scope = scope("waitset");
    waitset_body(&scope);
    clean(&scope);
}

fn waitset_body(scope: &VehicleScope) {
    let node = OnboardNode::create(scope, "t").unwrap();
    let ticks = node.subscriber::<ClockTick>().unwrap();
    let acks = node.subscriber::<TickAck>().unwrap();
    let tick_pub = node.publisher::<ClockTick>().unwrap();
    let _ack_pub = node.publisher::<TickAck>().unwrap();
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let tick_guard = waitset.attach_notification(ticks.listener()).unwrap();
    let ack_guard = waitset.attach_notification(acks.listener()).unwrap();
    tick_pub
        .send(ClockTick {
            tick: 4,
            sim_time_s: 0.2,
            dt_s: 0.05,
            ..ClockTick::default()
        })
        .unwrap();
    let mut woke = (false, false);
    waitset
        .wait_and_process_once_with_timeout(
            |id| {
                woke.0 |= id.has_event_from(&tick_guard);
                woke.1 |= id.has_event_from(&ack_guard);
                CallbackProgression::Continue
            },
            Duration::from_secs(1),
        )
        .unwrap();
    assert_eq!(woke, (true, false));
    ticks.drain_events().unwrap();
    assert_eq!(ticks.try_recv().unwrap().map(|t| t.tick), Some(4));
}
