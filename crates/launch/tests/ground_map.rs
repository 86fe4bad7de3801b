//! The ground station's map over real Zenoh sessions: it follows the deltas, and when it is
//! killed and restarted the map comes back whole from the vehicles; a vehicle that joins late
//! gathers the whole map at once.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use scoutflow_launch::ground_map::GroundMap;
use scoutflow_launch::swarm_link::{SwarmLink, map_shape, snapshot};
use scoutflow_map_manager::{MapManager, MapManagerConfig};
use scoutflow_msg::{BodyVelocity, MapDelta, Pose2};
use scoutflow_runner::SwarmMessage;
use scoutflow_transport::swarm::SwarmMap;
use scoutflow_transport::{MissionKeys, ZenohMode, ZenohOptions};
use scoutflow_world::{World, WorldConfig};
use zenoh::{Session, Wait};

fn world() -> Arc<World> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../maps/case3-four-rooms.yaml"
    );
    let map = scoutflow_map::load_map(std::path::Path::new(path)).unwrap();
    Arc::new(World::new(map, WorldConfig::default()))
}

fn session(listen: Option<&str>, connect: Option<&str>) -> Session {
    ZenohOptions {
        // The hub routes, as the launcher's router does; the others are its clients, as the
        // launched nodes are.
        mode: if listen.is_some() {
            ZenohMode::Router
        } else {
            ZenohMode::Client
        },
        listen: listen.map(|l| vec![l.to_string()]).unwrap_or_default(),
        connect: connect.map(|c| vec![c.to_string()]).unwrap_or_default(),
        ..ZenohOptions::default()
    }
    .open()
    .unwrap()
}

/// A vehicle's map manager that flew through `points`.
fn explored(world: &Arc<World>, points: &[[f64; 2]]) -> MapManager {
    let mut mm = MapManager::new(world.clone(), MapManagerConfig::default(), 0);
    mm.share_explored();
    for p in points {
        mm.on_pose(&Pose2::new(p[0], p[1], 0.0), &BodyVelocity::default(), &[]);
    }
    mm
}

fn wait_until(secs: u64, what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(secs);
    while !done() {
        assert!(Instant::now() < deadline, "{what} within {secs} s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_map_comes_back_whole_after_the_ground_station_restarts() {
    let world = world();
    let shape = map_shape(&world);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let hub_ep = format!("tcp/127.0.0.1:{port}");
    let _hub = session(Some(&hub_ep), None);
    let keys = MissionKeys::new(&format!("gmap{}", std::process::id())).unwrap();

    // Three vehicles, each having explored a different room, serving their maps.
    let tracks: [&[[f64; 2]]; 3] = [
        &[[2.0, 12.0], [4.0, 12.0], [6.0, 12.0]],
        &[[12.0, 18.0], [14.0, 18.0]],
        &[[3.0, 3.0], [3.0, 5.0], [3.0, 7.0], [5.0, 7.0]],
    ];
    let sessions: Vec<Session> = (0..3).map(|_| session(None, Some(&hub_ep))).collect();
    let mut mms: Vec<MapManager> = tracks.iter().map(|t| explored(&world, t)).collect();
    let links: Vec<SwarmLink> = sessions
        .iter()
        .enumerate()
        .map(|(v, s)| SwarmLink::open(s, &keys, u16::try_from(v).unwrap(), 4, &world).unwrap())
        .collect();
    for (link, mm) in links.iter().zip(&mms) {
        link.publish_map(mm).unwrap();
    }
    let union = |mms: &[MapManager]| {
        let mut u = SwarmMap::empty(&shape);
        for mm in mms {
            u.merge(&snapshot(&shape, mm));
        }
        u
    };
    let expected = union(&mms);
    assert!(expected.count() > 40);

    // A ground station starts: it gathers the whole map from the vehicles.
    let g1_session = session(None, Some(&hub_ep));
    let mut g1 = GroundMap::open(&g1_session, &keys, 4, &world).unwrap();
    wait_until(10, "the ground station gathers every vehicle's map", || {
        g1.recover(&g1_session, Duration::from_millis(300)).unwrap();
        g1.map().count() == expected.count()
    });
    assert_eq!(g1.map(), &expected);

    // Vehicle 0 explores more and sends the delta; the ground station follows it.
    mms[0].take_fresh();
    mms[0].on_pose(&Pose2::new(8.0, 18.0, 0.0), &BodyVelocity::default(), &[]);
    let fresh = mms[0].take_fresh();
    assert!(!fresh.is_empty());
    links[0].publish_map(&mms[0]).unwrap();
    let delta = SwarmMessage::Delta(MapDelta {
        vehicle: 0,
        seq: 1,
        cells: fresh,
    });
    let expected = union(&mms);
    wait_until(10, "the ground station follows the delta", || {
        links[0].send(&delta, 1).unwrap();
        g1.poll().unwrap();
        g1.map().count() == expected.count()
    });

    // Kill the ground station (its session goes) and start another: the map comes back whole.
    drop(g1);
    g1_session.close().wait().unwrap();
    let g2_session = session(None, Some(&hub_ep));
    let mut g2 = GroundMap::open(&g2_session, &keys, 4, &world).unwrap();
    wait_until(10, "the restarted ground station gathers the map", || {
        g2.recover(&g2_session, Duration::from_millis(300)).unwrap();
        g2.map().count() == expected.count()
    });
    assert_eq!(g2.map(), &expected);

    // A vehicle that joins late gathers the whole map at once and merges it.
    let late_session = session(None, Some(&hub_ep));
    let mut late = SwarmLink::open(&late_session, &keys, 3, 4, &world).unwrap();
    let mut mm3 = MapManager::new(world.clone(), MapManagerConfig::default(), 0);
    let mut cells = Vec::new();
    wait_until(10, "the late vehicle gathers the map", || {
        cells = late
            .gather(&late_session, Duration::from_millis(300))
            .unwrap();
        cells.len() == expected.count()
    });
    assert_eq!(mm3.merge(&cells).unwrap(), expected.count());
    assert_eq!(snapshot(&shape, &mm3).count(), expected.count());
    assert_eq!(late.rejections().total(), 0);
}
