//! Bad bytes into a real link over loopback UDP: random datagrams, empty and oversized ones,
//! runs of frame markers, valid frames buried in garbage and split across datagrams, floods.
//! The link must never panic or fail, must still decode every valid frame, and must read a
//! bounded number of messages per update. (The valid frames here are built with the `mavlink`
//! crate; the test against an independent implementation is `pymavlink_standin.rs`.)
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_mavlink::mavlink::dialects::common::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};
use scoutflow_mavlink::mavlink::{MavHeader, MavlinkVersion};
use scoutflow_mavlink::{LinkConfig, MAX_MESSAGES_PER_UPDATE, MavlinkLink, OpenError, State};
use std::net::UdpSocket;
use std::time::Duration;

/// A small deterministic generator (xorshift64*), so the bytes are the same every run.
struct Bytes(u64);

impl Bytes {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn fill(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

fn heartbeat_frame(seq: u8) -> Vec<u8> {
    let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 6 << 16,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        system_status: MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    });
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: seq,
    };
    let mut out = Vec::new();
    scoutflow_mavlink::mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, header, &msg)
        .unwrap();
    out
}

fn open() -> (MavlinkLink, UdpSocket) {
    let link = MavlinkLink::open("udpin:127.0.0.1:0", LinkConfig::default()).unwrap();
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    sender.connect(link.local_addr().unwrap()).unwrap();
    (link, sender)
}

fn drain(link: &mut MavlinkLink) {
    for _ in 0..200 {
        link.update().unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn garbage_never_panics_and_valid_frames_still_decode() {
    let (mut link, tx) = open();
    let mut rng = Bytes(0x5c0f_f10e);
    let mut valid = 0u64;
    for k in 0..600u32 {
        let garbage_len = (rng.next() % 600) as usize;
        let mut datagram = rng.fill(garbage_len);
        match k % 6 {
            // Pure garbage of random length.
            0 => {}
            // Markers everywhere: each announces a frame that is never there.
            1 => datagram.iter_mut().step_by(3).for_each(|b| *b = 0xFD),
            // A valid frame buried in garbage.
            2 => {
                let at = datagram.len() / 2;
                let f = heartbeat_frame(k as u8);
                datagram.splice(at..at, f);
                valid += 1;
            }
            // A valid frame split across two datagrams.
            3 => {
                let f = heartbeat_frame(k as u8);
                tx.send(&f[..7]).unwrap();
                datagram = f[7..].to_vec();
                valid += 1;
            }
            // An empty datagram.
            4 => datagram.clear(),
            // A frame that ends too soon, then nothing.
            _ => datagram = heartbeat_frame(k as u8)[..12].to_vec(),
        }
        tx.send(&datagram).unwrap();
        if k % 50 == 0 {
            link.update().unwrap();
        }
    }
    // The largest UDP datagram there is, full of markers.
    tx.send(&vec![0xFD; 65_507]).unwrap();
    tx.send(&heartbeat_frame(0)).unwrap();
    valid += 1;
    drain(&mut link);
    let stats = link.stats();
    assert!(
        stats.received >= valid - 2,
        "{} of {valid} valid frames decoded: {stats:?}",
        stats.received
    );
    assert!(
        stats.read_errors > 0,
        "the empty datagrams were seen: {stats:?}"
    );
    assert_eq!(
        link.state(),
        State::Standby,
        "the autopilot was heard through it all"
    );
    assert!(link.autopilot().unwrap().mode.is_offboard());
}

#[test]
fn a_flood_is_read_a_bounded_amount_at_a_time() {
    let (mut link, tx) = open();
    // 12 datagrams of 64 frames each (the kernel keeps only so many datagrams, not frames).
    let n = 3 * MAX_MESSAGES_PER_UPDATE;
    for chunk in 0..n / 64 {
        let datagram: Vec<u8> = (0..64)
            .flat_map(|k| heartbeat_frame((chunk * 64 + k) as u8))
            .collect();
        tx.send(&datagram).unwrap();
    }
    std::thread::sleep(Duration::from_millis(50));
    link.update().unwrap();
    assert_eq!(link.stats().received, MAX_MESSAGES_PER_UPDATE as u64);
    assert_eq!(link.stats().read_limit_hits, 1);
    drain(&mut link);
    let stats = link.stats();
    assert_eq!(
        stats.received, n as u64,
        "the rest on later updates: {stats:?}"
    );
}

#[test]
fn opening_says_what_is_wrong() {
    let e = MavlinkLink::open("tcp:1.2.3.4:5", LinkConfig::default())
        .err()
        .unwrap();
    assert!(matches!(e, OpenError::Address(_)), "{e}");
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = format!("udpin:{}", taken.local_addr().unwrap());
    let e = MavlinkLink::open(&addr, LinkConfig::default())
        .err()
        .unwrap();
    assert!(
        matches!(e, OpenError::Udp { .. }) && e.to_string().contains("cannot open the UDP socket"),
        "{e}"
    );
    let e = MavlinkLink::open(
        "serial:/dev/scoutflow-no-such-tty:57600",
        LinkConfig::default(),
    )
    .err()
    .unwrap();
    assert!(
        matches!(e, OpenError::Serial { .. }) && e.to_string().contains("no-such-tty"),
        "{e}"
    );
    let e = MavlinkLink::open("udpout:no-such-host.invalid:14550", LinkConfig::default())
        .err()
        .unwrap();
    assert!(matches!(e, OpenError::Resolve { .. }), "{e}");
}

#[test]
fn udpout_talks_to_a_listening_peer() {
    // A plain socket plays the peer: it sees our heartbeat, and its heartbeat reaches us.
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut link = MavlinkLink::open(
        &format!("udpout:{}", peer.local_addr().unwrap()),
        LinkConfig::default(),
    )
    .unwrap();
    link.update().unwrap();
    let mut buf = [0u8; 512];
    let (n, from) = peer.recv_from(&mut buf).unwrap();
    assert_eq!(buf[0], 0xFD, "MAVLink 2");
    assert!(n >= 12);
    peer.send_to(&heartbeat_frame(1), from).unwrap();
    assert!(
        link.wait_for(Duration::from_secs(2), |l| l.autopilot().is_some())
            .unwrap()
    );
}

#[test]
fn a_link_can_move_to_the_thread_that_runs_it() {
    fn send<T: Send + 'static>(_: &T) {}
    let (link, _tx) = open();
    send(&link);
    let handle = std::thread::spawn(move || {
        let mut link = link;
        link.update().map(|()| link.stats())
    });
    let stats = handle.join().unwrap().unwrap();
    assert_eq!(
        (stats.sent, stats.unsent_no_peer),
        (0, 1),
        "a udpin link says nothing until someone speaks to it"
    );
}
