//! The swarm's frames (deltas, claims, poses, map snapshots, mission commands) through
//! `scoutflow_transport::decode::<T>` and then the checks a receiver runs against its map.
//!
//! Input: byte 0 picks the receiver's map (`scoutflow_fuzz::swarm::shapes`), byte 1 is the
//! vehicle id of the Zenoh key the frame came on, the rest is the frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scoutflow_fuzz::swarm::{claim, delta, pose, shapes, snapshot};
use scoutflow_fuzz::wire::round_trip;
use scoutflow_transport::{MissionCommand, SwarmClaim, SwarmDelta, SwarmMap, SwarmPose};

fuzz_target!(init: scoutflow_fuzz::seeds::write_if_asked("swarm_messages"), |data: &[u8]| {
    let [pick, key, frame @ ..] = data else {
        return;
    };
    let shapes = shapes();
    let shape = &shapes[usize::from(*pick) % shapes.len()];
    let key = u32::from(*key);
    if let Some(d) = round_trip::<SwarmDelta>(frame) {
        delta(&d, key, shape);
    }
    if let Some(c) = round_trip::<SwarmClaim>(frame) {
        claim(&c, key, shape.rooms());
    }
    if let Some(p) = round_trip::<SwarmPose>(frame) {
        pose(&p, key);
    }
    if let Some(m) = round_trip::<SwarmMap>(frame) {
        snapshot(&m, shape);
    }
    round_trip::<MissionCommand>(frame);
});
