//! The swarm's Zenoh link between real sessions on loopback: checked messages reach a swarm
//! vehicle, bad ones of every kind are dropped and counted and change nothing, and a vehicle
//! whose session goes away is reported lost and loses its claims.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use scoutflow_launch::swarm_link::{Inbound, SwarmLink};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_msg::{CellId, MapDelta, RoomClaim};
use scoutflow_runner::{MissionConfig, SwarmMessage, SwarmVehicle, room_distances};
use scoutflow_transport::swarm::{MAX_DELTA_CELLS, SwarmCell, SwarmClaim, SwarmDelta, SwarmPose};
use scoutflow_transport::{MissionKeys, WirePublisher, ZenohOptions};
use scoutflow_world::World;
use zenoh::Wait;

fn world() -> (Arc<World>, MissionConfig) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../maps/case3-four-rooms.yaml"
    );
    let map = scoutflow_map::load_map(std::path::Path::new(path)).unwrap();
    let m = MissionConfig::new(map.clone());
    (Arc::new(World::new(map, m.world)), m)
}

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
}

/// Polls `link` until `done` says so or `secs` pass; returns everything that arrived.
fn collect(
    link: &mut SwarmLink,
    secs: u64,
    got: &mut Vec<Inbound>,
    done: &dyn Fn(&[Inbound], &SwarmLink) -> bool,
) -> bool {
    let deadline = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < deadline {
        link.poll(Duration::from_millis(50), got).unwrap();
        if done(got, link) {
            return true;
        }
    }
    false
}

#[test]
fn checked_messages_arrive_bad_ones_are_counted_and_the_lost_lose_their_claims() {
    let (world, mission) = world();
    let endpoint = free_endpoint();
    let hub = ZenohOptions {
        listen: vec![endpoint.clone()],
        ..ZenohOptions::default()
    }
    .open()
    .unwrap();
    let join = |_: ()| {
        ZenohOptions {
            connect: vec![endpoint.clone()],
            ..ZenohOptions::default()
        }
        .open()
        .unwrap()
    };
    let other = join(());
    let attacker = join(());
    let keys = MissionKeys::new(&format!("link{}", std::process::id())).unwrap();
    let mut me = SwarmLink::open(&hub, &keys, 0, 3, &world).unwrap();
    let them = SwarmLink::open(&other, &keys, 1, 3, &world).unwrap();

    let mut got = Vec::new();
    assert!(
        collect(&mut me, 10, &mut got, &|g, _| g
            .contains(&Inbound::Joined(1))),
        "vehicle 1 never joined: {got:?}"
    );

    // Vehicle 1's real messages: a delta of explorable cells of room 1, a claim on room 2, a
    // pose. Sent until they arrive (routes settle).
    let cells: Vec<CellId> = world
        .cells(1)
        .iter()
        .enumerate()
        .filter(|(_, c)| c.explorable)
        .take(12)
        .map(|(i, _)| CellId {
            room: 1,
            cell: u16::try_from(i).unwrap(),
        })
        .collect();
    let delta = SwarmMessage::Delta(MapDelta {
        vehicle: 1,
        seq: 0,
        cells: cells.clone(),
    });
    let claim = SwarmMessage::Claim(RoomClaim {
        stamp_tick: 4,
        cost_dm: 120,
        vehicle: 1,
        room: 2,
    });
    let pose = SwarmMessage::Pose {
        vehicle: 1,
        position: [12.0, 15.0],
        yaw_rad: 0.5,
        mode: 2,
    };
    got.clear();
    let all_three = |g: &[Inbound]| {
        [&delta, &claim, &pose]
            .iter()
            .all(|m| g.contains(&Inbound::Message((*m).clone())))
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    while !all_three(&got) {
        assert!(Instant::now() < deadline, "vehicle 1's messages: {got:?}");
        for m in [&delta, &claim, &pose] {
            them.send(m, 4).unwrap();
        }
        me.poll(Duration::from_millis(100), &mut got).unwrap();
    }

    // Bad input from a peer that is none of the swarm's vehicles, on vehicle keys.
    let forged = WirePublisher::<SwarmDelta>::declare(&attacker, &keys.swarm_delta(2)).unwrap();
    let bad_delta = WirePublisher::<SwarmDelta>::declare(&attacker, &keys.swarm_delta(1)).unwrap();
    let bad_claim = WirePublisher::<SwarmClaim>::declare(&attacker, &keys.swarm_claim(1)).unwrap();
    let bad_pose = WirePublisher::<SwarmPose>::declare(&attacker, &keys.swarm_pose(1)).unwrap();
    let cell = |room, cell| SwarmCell { room, cell };
    let attacks = || {
        // A delta on vehicle 2's key that says it is vehicle 1.
        forged
            .send(&SwarmDelta {
                vehicle: 1,
                seq: 9,
                cells: vec![cell(3, 0)],
            })
            .unwrap();
        // Cells outside the map, and an oversized delta.
        bad_delta
            .send(&SwarmDelta {
                vehicle: 1,
                seq: 9,
                cells: vec![cell(3, 1), cell(9, 0)],
            })
            .unwrap();
        bad_delta
            .send(&SwarmDelta {
                vehicle: 1,
                seq: 10,
                cells: vec![cell(3, 2); MAX_DELTA_CELLS + 1],
            })
            .unwrap();
        // A claim for a room that does not exist, a pose that is not finite.
        bad_claim
            .send(&SwarmClaim {
                stamp_tick: 9,
                cost_dm: 0,
                vehicle: 1,
                room: 99,
            })
            .unwrap();
        bad_pose
            .send(&SwarmPose {
                vehicle: 1,
                tick: 9,
                x_m: f64::NAN,
                y_m: 1.0,
                yaw_rad: 0.0,
                mode: 0,
            })
            .unwrap();
        // A truncated frame and plain garbage.
        attacker
            .put(keys.swarm_delta(1), vec![1u8, 25, 2])
            .wait()
            .unwrap();
        attacker
            .put(keys.swarm_claim(1), b"not a frame".to_vec())
            .wait()
            .unwrap();
    };
    let before = got.len();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        attacks();
        me.poll(Duration::from_millis(100), &mut got).unwrap();
        let r = me.rejections();
        let drops = me.decode_drops();
        let undecodable: u64 = drops.iter().map(|d| d.total()).sum();
        if r.forged_sender > 0
            && r.cell_outside_map > 0
            && r.too_many_cells > 0
            && r.no_such_room > 0
            && r.bad_number > 0
            && undecodable >= 2
        {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "not every attack was counted: {} / {drops:?}",
            r.summary()
        );
    }
    // Vehicle 1's own messages were sent in rounds until all three had arrived, so copies of the
    // last round may still come in here; anything else came from the attacker.
    let genuine = [&delta, &claim, &pose].map(|m| Inbound::Message((*m).clone()));
    let through: Vec<&Inbound> = got[before..]
        .iter()
        .filter(|m| !genuine.contains(m))
        .collect();
    assert!(through.is_empty(), "an attack got through: {through:?}");

    // What got through changes a real swarm vehicle; nothing of room 3 (attacked) is in it.
    let dist = room_distances(&world);
    let starts = [[5.0, 15.0], [7.0, 17.0], [3.0, 17.0]];
    let mut v0 = SwarmVehicle::new(
        0,
        world.clone(),
        &mission,
        0,
        &starts,
        dist,
        LocalPlanner::scripted(mission.limits),
        10,
    )
    .unwrap();
    for item in &got {
        if let Inbound::Message(m) = item {
            v0.receive(m).unwrap();
        }
    }
    let belief = v0.map_manager().belief();
    assert_eq!(belief.explored_count(1), cells.len());
    assert_eq!(belief.explored_count(3), 0);
    assert_eq!(v0.board().holder(2), Some(1));

    // Vehicle 1 goes away: its token disappears, vehicle 0 hears of it within 2 s, and its
    // claim goes with it.
    drop(them);
    let gone = Instant::now();
    other.close().wait().unwrap();
    got.clear();
    assert!(
        collect(&mut me, 2, &mut got, &|g, _| g.contains(&Inbound::Lost(1))),
        "vehicle 1 not reported lost within 2 s: {got:?}"
    );
    let took = gone.elapsed();
    v0.lose(1, None);
    assert_eq!(v0.board().holder(2), None);
    eprintln!(
        "lost reported {:.0} ms after the session closed",
        took.as_secs_f64() * 1e3
    );
}
