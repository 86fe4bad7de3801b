//! The authenticated off-board link on loopback: real Zenoh sessions over mutual TLS
//! (`quic/127.0.0.1:<port>`, TLS 1.3 inside QUIC) through a router that enforces the mission's access policy.
//!
//! Each test makes a throwaway CA and certificates (rcgen), starts its own router and checks
//! one promise of docs/security.md. Every "nothing arrived" is paired with a control message
//! on an allowed key, sent after the refused one by the same session, that does arrive: the
//! router forwards a session's messages in order, so the refused one had its chance first.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use scoutflow_transport::secure::{ROUTER_CN, vehicle_cn};
use scoutflow_transport::wire::PlanAction;
use scoutflow_transport::{
    AccessPolicy, DropCounter, GlobalPlan, LinkRole, MissionCommand, MissionKeys, MissionOrder,
    Presence, SecureLink, SecureLinkError, StateQueryable, SwarmCell, SwarmClaim, SwarmDelta,
    SwarmMap, SwarmPose, VehicleWatcher, WirePublisher, WireSubscriber, ZenohMode, ZenohOptions,
    declare_alive, query_all,
};
use zenoh::{Session, Wait};

const MISSION: &str = "sec";
const VEHICLES: u32 = 2;
/// How long a refused message is waited for after the control message arrived.
const GENEROUS: Duration = Duration::from_millis(1500);
/// The longest wait for anything that should arrive.
const ARRIVE: Duration = Duration::from_secs(15);

/// A CA that signs certificates into a folder, the folder removed when dropped.
struct Pki {
    dir: PathBuf,
    issuer: Issuer<'static, KeyPair>,
}

impl Pki {
    fn new(dir: PathBuf, ca_name: &str) -> Self {
        std::fs::create_dir_all(&dir).unwrap();
        let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params.distinguished_name.push(DnType::CommonName, ca_name);
        params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let key = KeyPair::generate().unwrap();
        let cert = params.self_signed(&key).unwrap();
        std::fs::write(dir.join("ca.pem"), cert.pem()).unwrap();
        Self {
            dir,
            issuer: Issuer::new(params, key),
        }
    }

    /// Signs `<cn>.pem` / `<cn>.key`: a server certificate for 127.0.0.1 when `server`, else a
    /// client certificate.
    fn issue(&self, cn: &str, server: bool) {
        let sans = if server {
            vec!["127.0.0.1".to_string(), "localhost".to_string()]
        } else {
            Vec::new()
        };
        let mut params = CertificateParams::new(sans).unwrap();
        params.distinguished_name.push(DnType::CommonName, cn);
        params.use_authority_key_identifier_extension = true;
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![if server {
            ExtendedKeyUsagePurpose::ServerAuth
        } else {
            ExtendedKeyUsagePurpose::ClientAuth
        }];
        let key = KeyPair::generate().unwrap();
        let cert = params.signed_by(&key, &self.issuer).unwrap();
        std::fs::write(self.dir.join(format!("{cn}.pem")), cert.pem()).unwrap();
        std::fs::write(self.dir.join(format!("{cn}.key")), key.serialize_pem()).unwrap();
    }
}

/// The mission's PKI and a second, unrelated one, both in one scratch folder.
struct World {
    root: PathBuf,
    pki: PathBuf,
    rogue: PathBuf,
    port: u16,
    _router: Session,
}

impl Drop for World {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// A UDP port free now (QUIC runs over UDP).
fn free_port() -> u16 {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.local_addr().unwrap().port()
}

fn router_options(port: u16) -> ZenohOptions {
    ZenohOptions {
        mode: ZenohMode::Router,
        listen: vec![format!("quic/127.0.0.1:{port}")],
        ..ZenohOptions::default()
    }
}

fn client_options(port: u16) -> ZenohOptions {
    ZenohOptions {
        mode: ZenohMode::Client,
        connect: vec![format!("quic/127.0.0.1:{port}")],
        ..ZenohOptions::default()
    }
}

impl World {
    /// Certificates for the router, the ground station, vehicles 0 and 1, an observer and an
    /// "intruder" (signed by the mission's CA, a name the policy does not know); a second CA
    /// signs a "ground" and a "router" of its own. Starts the mission's router.
    fn new(tag: &str) -> Self {
        let root =
            std::env::temp_dir().join(format!("scoutflow-secure-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let pki = Pki::new(root.join("pki"), "Scoutflow test CA");
        pki.issue(ROUTER_CN, true);
        for cn in ["ground", "uav0", "uav1", "observer", "intruder"] {
            pki.issue(cn, false);
        }
        let rogue = Pki::new(root.join("rogue"), "Scoutflow test CA");
        rogue.issue(ROUTER_CN, true);
        rogue.issue("ground", false);
        let port = free_port();
        let policy = AccessPolicy::new(MISSION, VEHICLES).unwrap();
        let router = SecureLink::in_dir(&pki.dir, LinkRole::Router(policy))
            .open(&router_options(port))
            .unwrap();
        Self {
            pki: pki.dir.clone(),
            rogue: rogue.dir.clone(),
            root,
            port,
            _router: router,
        }
    }

    fn open(&self, role: LinkRole) -> Session {
        SecureLink::in_dir(&self.pki, role)
            .open(&client_options(self.port))
            .unwrap()
    }

    /// A client of our CA with the certificate of `cn` (for names no role has).
    fn open_as(&self, cn: &str) -> Session {
        SecureLink::new(
            LinkRole::Observer,
            self.pki.join("ca.pem"),
            self.pki.join(format!("{cn}.pem")),
            self.pki.join(format!("{cn}.key")),
        )
        .open(&client_options(self.port))
        .unwrap()
    }
}

fn keys() -> MissionKeys {
    MissionKeys::new(MISSION).unwrap()
}

fn abort(seq: u32) -> MissionCommand {
    MissionCommand {
        seq,
        order: MissionOrder::Abort,
    }
}

fn delta(vehicle: u16, seq: u32) -> SwarmDelta {
    SwarmDelta {
        vehicle,
        seq,
        cells: vec![SwarmCell { room: 0, cell: 3 }],
    }
}

fn plan(vehicle_id: u32, seq: u64) -> GlobalPlan {
    GlobalPlan {
        vehicle_id,
        seq,
        action: PlanAction::MoveTo,
        target_room: 1,
    }
}

/// Calls `send` every 100 ms until `sub` yields a message, at most [`ARRIVE`]; returns it.
fn send_until<T: scoutflow_transport::WireMessage>(
    sub: &WireSubscriber<T>,
    mut send: impl FnMut(),
) -> (String, T) {
    let deadline = Instant::now() + ARRIVE;
    while Instant::now() < deadline {
        send();
        if let Some(got) = sub.recv_timeout(Duration::from_millis(100)).unwrap() {
            return got;
        }
    }
    panic!("nothing arrived within {ARRIVE:?}");
}

/// Everything `sub` receives within `wait`.
fn drain<T: scoutflow_transport::WireMessage>(
    sub: &WireSubscriber<T>,
    wait: Duration,
) -> Vec<(String, T)> {
    let deadline = Instant::now() + wait;
    let mut got = Vec::new();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match sub.recv_timeout(left).unwrap() {
            Some(m) => got.push(m),
            None => return got,
        }
    }
}

/// A hand-made client configuration (what an attacker could write).
fn raw_client(connect: &str, tls: &str) -> zenoh::Config {
    let text = format!(
        "{{ mode: \"client\", connect: {{ endpoints: [\"{connect}\"] }}, \
         scouting: {{ multicast: {{ enabled: false }} }}, \
         transport: {{ link: {{ tls: {{ {tls} }} }} }} }}"
    );
    zenoh::Config::from_json5(&text).unwrap()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

// (1) The ground station commands and plans the vehicles; the vehicles' deltas, liveliness
// and map answers reach the ground station.
#[test]
fn ground_commands_reach_vehicles_and_vehicle_deltas_reach_the_ground() {
    let w = World::new("allowed");
    let k = keys();
    let ground = w.open(LinkRole::GroundStation);
    let uav0 = w.open(LinkRole::Vehicle(0));

    let watcher = VehicleWatcher::declare(&ground, &k).unwrap();
    let _alive = declare_alive(&uav0, &k, 0).unwrap();
    let seen = watcher.recv_timeout(ARRIVE).unwrap();
    assert_eq!(
        seen,
        Some(Presence {
            vehicle_id: 0,
            alive: true
        })
    );

    let commands = WireSubscriber::<MissionCommand>::declare(&uav0, &k.command()).unwrap();
    let order = WirePublisher::<MissionCommand>::declare(&ground, &k.command()).unwrap();
    let (key, cmd) = send_until(&commands, || order.send(&abort(4)).unwrap());
    assert_eq!((key.as_str(), cmd), (k.command().as_str(), abort(4)));

    let plans = WireSubscriber::<GlobalPlan>::declare(&uav0, &k.plan(0)).unwrap();
    let plan_out = WirePublisher::<GlobalPlan>::declare(&ground, &k.plan(0)).unwrap();
    let (_, p) = send_until(&plans, || plan_out.send(&plan(0, 2)).unwrap());
    assert_eq!(p, plan(0, 2));

    let deltas = WireSubscriber::<SwarmDelta>::declare(&ground, &k.every_vehicle("delta")).unwrap();
    let delta_out = WirePublisher::<SwarmDelta>::declare(&uav0, &k.swarm_delta(0)).unwrap();
    let (key, d) = send_until(&deltas, || delta_out.send(&delta(0, 9)).unwrap());
    assert_eq!((key, d), (k.swarm_delta(0), delta(0, 9)));

    // Queries both ways: the vehicle's whole map to the ground station, the ground station's
    // merged map to the vehicle.
    let vmap = SwarmMap {
        explored: vec![vec![0b101]],
        rooms_searched: vec![false],
    };
    let _vq = StateQueryable::declare(&uav0, &k.vehicle_map(0), vmap.clone()).unwrap();
    let gmap = SwarmMap {
        explored: vec![vec![0b111]],
        rooms_searched: vec![true],
    };
    let _gq = StateQueryable::declare(&ground, &k.swarm_map(), gmap.clone()).unwrap();
    let drops = DropCounter::default();
    let deadline = Instant::now() + ARRIVE;
    let (mut from_vehicle, mut from_ground) = (Vec::new(), Vec::new());
    while Instant::now() < deadline && (from_vehicle.is_empty() || from_ground.is_empty()) {
        from_vehicle = query_all::<SwarmMap>(
            &ground,
            &k.every_vehicle("swarm-map"),
            Duration::from_millis(500),
            &drops,
        )
        .unwrap();
        from_ground =
            query_all::<SwarmMap>(&uav0, &k.swarm_map(), Duration::from_millis(500), &drops)
                .unwrap();
    }
    assert_eq!(from_vehicle, vec![(k.vehicle_map(0), vmap)]);
    assert_eq!(from_ground, vec![(k.swarm_map(), gmap)]);
}

// (2) A client without a certificate cannot connect, over TLS or plain TCP, so nothing it
// could send reaches anyone; the vehicle it would command keeps hearing the ground station.
#[test]
fn a_client_without_a_certificate_cannot_connect() {
    let w = World::new("nocert");
    let k = keys();
    let uav0 = w.open(LinkRole::Vehicle(0));
    let ground = w.open(LinkRole::GroundStation);
    let commands = WireSubscriber::<MissionCommand>::declare(&uav0, &k.command()).unwrap();
    let deltas = WireSubscriber::<SwarmDelta>::declare(&ground, &k.every_vehicle("delta")).unwrap();

    let endpoint = format!("quic/127.0.0.1:{}", w.port);
    let ca = w.pki.join("ca.pem");
    // It trusts the router (it has the public CA certificate) but has no certificate of its own.
    let no_cert = raw_client(
        &endpoint,
        &format!("root_ca_certificate: \"{}\", enable_mtls: false", path(&ca)),
    );
    let started = Instant::now();
    let refused = zenoh::open(no_cert).wait();
    assert!(refused.is_err(), "a client without a certificate connected");
    assert!(
        started.elapsed() < ARRIVE,
        "the refusal took {:?}",
        started.elapsed()
    );
    // Asking for mTLS without a certificate is refused before it connects.
    let half = raw_client(
        &endpoint,
        &format!("root_ca_certificate: \"{}\", enable_mtls: true", path(&ca)),
    );
    assert!(zenoh::open(half).wait().is_err());
    // Plain TCP to the TLS port is no way in either.
    let plain = raw_client(&format!("tcp/127.0.0.1:{}", w.port), "");
    assert!(zenoh::open(plain).wait().is_err());

    // Control: the router is up and the vehicle listens; what it hears is the ground station's.
    let order = WirePublisher::<MissionCommand>::declare(&ground, &k.command()).unwrap();
    let (_, cmd) = send_until(&commands, || order.send(&abort(1)).unwrap());
    assert_eq!(cmd, abort(1));
    assert!(
        drain(&commands, GENEROUS)
            .iter()
            .all(|(_, c)| *c == abort(1))
    );
    assert!(drain(&deltas, Duration::ZERO).is_empty());
}

// (3) A certificate signed by another CA is refused, even with the ground station's name; and
// a vehicle refuses a router whose certificate another CA signed.
#[test]
fn a_certificate_of_another_ca_is_refused() {
    let w = World::new("rogue");
    let k = keys();
    let uav0 = w.open(LinkRole::Vehicle(0));
    let commands = WireSubscriber::<MissionCommand>::declare(&uav0, &k.command()).unwrap();

    // CN "ground", the right CA to trust, a certificate of the wrong CA.
    let impostor = SecureLink::new(
        LinkRole::GroundStation,
        w.pki.join("ca.pem"),
        w.rogue.join("ground.pem"),
        w.rogue.join("ground.key"),
    );
    let e = impostor.open(&client_options(w.port)).unwrap_err();
    assert!(matches!(e, SecureLinkError::Open(_)), "{e}");
    // The same with the other CA as its root: refused by both sides.
    let impostor = SecureLink::in_dir(&w.rogue, LinkRole::GroundStation);
    assert!(impostor.open(&client_options(w.port)).is_err());

    // A router of the other CA: a genuine vehicle will not join it.
    let rogue_port = free_port();
    let policy = AccessPolicy::new(MISSION, VEHICLES).unwrap();
    let _rogue_router = SecureLink::in_dir(&w.rogue, LinkRole::Router(policy))
        .open(&router_options(rogue_port))
        .unwrap();
    let lured = SecureLink::in_dir(&w.pki, LinkRole::Vehicle(1)).open(&client_options(rogue_port));
    assert!(lured.is_err(), "a vehicle joined a router of another CA");
    // ... while the rogue's own client does (the rogue router works; it is the CA that differs).
    assert!(
        SecureLink::in_dir(&w.rogue, LinkRole::GroundStation)
            .open(&client_options(rogue_port))
            .is_ok()
    );

    // Control: the genuine ground station connects and its command arrives, and it is the only
    // command the vehicle heard.
    let ground = w.open(LinkRole::GroundStation);
    let order = WirePublisher::<MissionCommand>::declare(&ground, &k.command()).unwrap();
    let (_, cmd) = send_until(&commands, || order.send(&abort(2)).unwrap());
    assert_eq!(cmd, abort(2));
    assert!(
        drain(&commands, GENEROUS)
            .iter()
            .all(|(_, c)| *c == abort(2))
    );
}

// (4) An authenticated vehicle cannot command the swarm or plan for a vehicle: the router
// drops both while its own delta, sent after them, arrives.
#[test]
fn a_vehicle_cannot_command_or_plan() {
    let w = World::new("nocommand");
    let k = keys();
    let uav0 = w.open(LinkRole::Vehicle(0));
    let uav1 = w.open(LinkRole::Vehicle(1));
    let commands = WireSubscriber::<MissionCommand>::declare(&uav0, &k.command()).unwrap();
    let plans = WireSubscriber::<GlobalPlan>::declare(&uav0, &k.every_vehicle("plan")).unwrap();
    let deltas = WireSubscriber::<SwarmDelta>::declare(&uav0, &k.every_vehicle("delta")).unwrap();

    let forged_cmd = WirePublisher::<MissionCommand>::declare(&uav1, &k.command()).unwrap();
    let forged_plan0 = WirePublisher::<GlobalPlan>::declare(&uav1, &k.plan(0)).unwrap();
    let forged_plan1 = WirePublisher::<GlobalPlan>::declare(&uav1, &k.plan(1)).unwrap();
    let own = WirePublisher::<SwarmDelta>::declare(&uav1, &k.swarm_delta(1)).unwrap();
    let mut n = 0;
    let (key, d) = send_until(&deltas, || {
        forged_cmd.send(&abort(99)).unwrap();
        forged_plan0.send(&plan(0, 99)).unwrap();
        forged_plan1.send(&plan(1, 99)).unwrap();
        own.send(&delta(1, n)).unwrap();
        n += 1;
    });
    assert_eq!(key, k.swarm_delta(1));
    assert_eq!(d.vehicle, 1);
    for _ in 0..5 {
        forged_cmd.send(&abort(99)).unwrap();
        forged_plan0.send(&plan(0, 99)).unwrap();
    }
    assert_eq!(drain(&commands, GENEROUS), Vec::new());
    assert_eq!(drain(&plans, Duration::ZERO), Vec::new());

    // The same subscribers do hear the ground station: the first command and plan they get are
    // its, none of the vehicle's.
    let ground = w.open(LinkRole::GroundStation);
    let order = WirePublisher::<MissionCommand>::declare(&ground, &k.command()).unwrap();
    let (_, cmd) = send_until(&commands, || order.send(&abort(5)).unwrap());
    assert_eq!(cmd, abort(5));
    let plan_out = WirePublisher::<GlobalPlan>::declare(&ground, &k.plan(0)).unwrap();
    let (_, p) = send_until(&plans, || plan_out.send(&plan(0, 5)).unwrap());
    assert_eq!(p, plan(0, 5));
}

// (5) A vehicle cannot write under another vehicle's keys, even with a payload that names that
// vehicle (which the app-level `ForgedSender` check would pass): deltas, claims, poses, its
// liveliness token and its map answers are dropped by the router's per-CN rules.
#[test]
fn a_vehicle_cannot_write_another_vehicles_keys() {
    let w = World::new("impersonate");
    let k = keys();
    let ground = w.open(LinkRole::GroundStation);
    let uav1 = w.open(LinkRole::Vehicle(1));
    let deltas = WireSubscriber::<SwarmDelta>::declare(&ground, &k.every_vehicle("delta")).unwrap();
    let claims = WireSubscriber::<SwarmClaim>::declare(&ground, &k.every_vehicle("claim")).unwrap();
    let poses = WireSubscriber::<SwarmPose>::declare(&ground, &k.every_vehicle("pose")).unwrap();
    let watcher = VehicleWatcher::declare(&ground, &k).unwrap();

    // As vehicle 0, consistent payloads: only the key's owner check can stop these.
    let _fake_alive = declare_alive(&uav1, &k, 0).unwrap();
    let fake_map = SwarmMap {
        explored: vec![vec![0xff]],
        rooms_searched: vec![true],
    };
    let _fake_q = StateQueryable::declare(&uav1, &k.vehicle_map(0), fake_map).unwrap();
    let fake_delta = WirePublisher::<SwarmDelta>::declare(&uav1, &k.swarm_delta(0)).unwrap();
    let fake_claim = WirePublisher::<SwarmClaim>::declare(&uav1, &k.swarm_claim(0)).unwrap();
    let fake_pose = WirePublisher::<SwarmPose>::declare(&uav1, &k.swarm_pose(0)).unwrap();
    let claim = |vehicle| SwarmClaim {
        stamp_tick: 1,
        cost_dm: 0,
        vehicle,
        room: 0,
    };
    let pose = |vehicle| SwarmPose {
        vehicle,
        tick: 1,
        x_m: 1.0,
        y_m: 2.0,
        yaw_rad: 0.0,
        mode: SwarmPose::MODE_IDLE,
    };
    // Its own keys, the controls.
    let _alive = declare_alive(&uav1, &k, 1).unwrap();
    let own_map = SwarmMap {
        explored: vec![vec![0x01]],
        rooms_searched: vec![false],
    };
    let _own_q = StateQueryable::declare(&uav1, &k.vehicle_map(1), own_map.clone()).unwrap();
    let own_delta = WirePublisher::<SwarmDelta>::declare(&uav1, &k.swarm_delta(1)).unwrap();
    let own_claim = WirePublisher::<SwarmClaim>::declare(&uav1, &k.swarm_claim(1)).unwrap();
    let own_pose = WirePublisher::<SwarmPose>::declare(&uav1, &k.swarm_pose(1)).unwrap();

    let forge = || {
        fake_delta.send(&delta(0, 7)).unwrap();
        fake_claim.send(&claim(0)).unwrap();
        fake_pose.send(&pose(0)).unwrap();
    };
    let (key, _) = send_until(&deltas, || {
        forge();
        own_delta.send(&delta(1, 7)).unwrap();
    });
    assert_eq!(key, k.swarm_delta(1));
    let (key, _) = send_until(&claims, || {
        forge();
        own_claim.send(&claim(1)).unwrap();
    });
    assert_eq!(key, k.swarm_claim(1));
    let (key, _) = send_until(&poses, || {
        forge();
        own_pose.send(&pose(1)).unwrap();
    });
    assert_eq!(key, k.swarm_pose(1));
    let heard = |sub_keys: Vec<String>| sub_keys.iter().all(|s| *s != k.swarm_delta(0));
    assert!(heard(
        drain(&deltas, GENEROUS).into_iter().map(|m| m.0).collect()
    ));
    assert!(
        drain(&claims, Duration::ZERO)
            .iter()
            .all(|m| m.0 == k.swarm_claim(1))
    );
    assert!(
        drain(&poses, Duration::ZERO)
            .iter()
            .all(|m| m.0 == k.swarm_pose(1))
    );

    // Liveliness: vehicle 1 is seen, the token it declared for vehicle 0 is not.
    let mut presences = Vec::new();
    while let Some(p) = watcher.recv_timeout(Duration::from_millis(300)).unwrap() {
        presences.push(p);
    }
    assert_eq!(
        presences,
        vec![Presence {
            vehicle_id: 1,
            alive: true
        }]
    );
    // Map answers: only vehicle 1's own.
    let answers = query_all::<SwarmMap>(
        &ground,
        &k.every_vehicle("swarm-map"),
        Duration::from_secs(1),
        &DropCounter::default(),
    )
    .unwrap();
    assert_eq!(answers, vec![(k.vehicle_map(1), own_map)]);
}

// A certificate of the mission's CA with a name the policy does not know connects, but the
// router lets nothing of it through either way; an observer reads but cannot write.
#[test]
fn unknown_names_get_nothing_and_observers_only_read() {
    let w = World::new("unknown");
    let k = keys();
    let uav0 = w.open(LinkRole::Vehicle(0));
    let ground = w.open(LinkRole::GroundStation);
    let intruder = w.open_as("intruder");
    let spy = w.open_as("intruder");
    let observer = w.open(LinkRole::Observer);
    // A second observer reads (a session's own publications reach its own subscribers
    // without the router).
    let reader = w.open(LinkRole::Observer);
    assert_eq!(vehicle_cn(0), "uav0");

    let commands = WireSubscriber::<MissionCommand>::declare(&uav0, &k.command()).unwrap();
    let deltas = WireSubscriber::<SwarmDelta>::declare(&ground, &k.every_vehicle("delta")).unwrap();
    let spied = WireSubscriber::<MissionCommand>::declare(&spy, &k.command()).unwrap();
    let observed = WireSubscriber::<MissionCommand>::declare(&reader, &k.command()).unwrap();

    let pubs: Vec<_> = [&intruder, &observer]
        .into_iter()
        .map(|s| {
            (
                WirePublisher::<MissionCommand>::declare(s, &k.command()).unwrap(),
                WirePublisher::<SwarmDelta>::declare(s, &k.swarm_delta(0)).unwrap(),
            )
        })
        .collect();
    let order = WirePublisher::<MissionCommand>::declare(&ground, &k.command()).unwrap();
    // Control: the ground station's command reaches the vehicle and the observer.
    let (_, cmd) = send_until(&commands, || {
        for (c, d) in &pubs {
            c.send(&abort(66)).unwrap();
            d.send(&delta(0, 66)).unwrap();
        }
        order.send(&abort(3)).unwrap();
    });
    assert_eq!(cmd, abort(3));
    let (_, seen) = send_until(&observed, || order.send(&abort(3)).unwrap());
    assert_eq!(seen, abort(3));
    for (c, d) in &pubs {
        c.send(&abort(66)).unwrap();
        d.send(&delta(0, 66)).unwrap();
    }
    assert!(
        drain(&commands, GENEROUS)
            .iter()
            .all(|(_, c)| *c == abort(3))
    );
    assert!(drain(&deltas, Duration::ZERO).is_empty());
    // The intruder heard nothing of the mission (the ground station's commands went out all
    // along).
    assert!(drain(&spied, Duration::ZERO).is_empty());
}
