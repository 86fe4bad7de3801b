//! The swarm's messages over Zenoh: what one vehicle sends the others and takes from them.
//!
//! A [`SwarmLink`] publishes this vehicle's [`SwarmMessage`]s on its own keys
//! (`scoutflow/<mission>/uav/<v>/delta`, `claim`, `pose`), declares its liveliness token, and
//! takes every other vehicle's messages from the wildcard keys. Each message is decoded by the one
//! strict codec and then checked against the map and the swarm (`scoutflow_transport::swarm`):
//! a delta naming cells outside the map, a sender that is not the key's vehicle (forged), an
//! oversized or truncated frame, a claim for a room that does not exist, a pose that is not
//! finite: each is dropped and counted by reason, and nothing of it reaches the vehicle. A
//! vehicle whose liveliness token disappears is reported lost ([`Inbound::Lost`]), within the
//! Zenoh liveliness delay (well under the 2 s the swarm allows).

use std::time::{Duration, Instant};

/// How long [`SwarmLink::poll`] sleeps between two looks while it waits.
const POLL_STEP: Duration = Duration::from_millis(2);

use scoutflow_map_manager::MapManager;
use scoutflow_msg::CellId;
use scoutflow_runner::SwarmMessage;
use scoutflow_transport::fleet::SwarmItem;
use scoutflow_transport::swarm::{
    LEAF_CLAIM, LEAF_DELTA, LEAF_POSE, MapShape, RejectionCounts, SwarmClaim, SwarmDelta, SwarmMap,
    SwarmPose, check_claim, check_delta, check_pose, check_snapshot,
};
use scoutflow_transport::{
    DropCounter, DropCounts, MissionKeys, OffboardError, StateQueryable, VehicleWatcher,
    WirePublisher, WireSubscriber, declare_alive, query_all,
};
use scoutflow_world::World;
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;

/// What arrived for this vehicle.
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    /// A checked message of another vehicle.
    Message(SwarmMessage),
    /// A vehicle's liveliness token appeared.
    Joined(u16),
    /// A vehicle's liveliness token disappeared: drop its claims.
    Lost(u16),
}

/// One vehicle's end of the swarm's Zenoh traffic.
pub struct SwarmLink {
    me: u16,
    swarm_size: u16,
    rooms: usize,
    keys: MissionKeys,
    shape: MapShape,
    delta_out: WirePublisher<SwarmDelta>,
    claim_out: WirePublisher<SwarmClaim>,
    pose_out: WirePublisher<SwarmPose>,
    deltas: WireSubscriber<SwarmDelta>,
    claims: WireSubscriber<SwarmClaim>,
    poses: WireSubscriber<SwarmPose>,
    watcher: VehicleWatcher,
    map: StateQueryable<SwarmMap>,
    _alive: LivelinessToken,
    rejected: RejectionCounts,
}

/// A map manager's belief and searched rooms as a [`SwarmMap`] snapshot.
pub fn snapshot(shape: &MapShape, mm: &MapManager) -> SwarmMap {
    let mut map = SwarmMap::empty(shape);
    let belief = mm.belief();
    for room in 0..shape.rooms() {
        let Ok(r) = u16::try_from(room) else { break };
        for cell in 0..shape.cells(room) {
            if belief.is_explored(room, cell)
                && let Ok(c) = u16::try_from(cell)
            {
                map.insert(r, c);
            }
        }
    }
    for (mine, s) in map
        .rooms_searched
        .iter_mut()
        .zip(mm.global_observation().searched)
    {
        *mine = s;
    }
    map
}

/// The map's shape as the checks need it: per room, which cells are explorable.
pub fn map_shape(world: &World) -> MapShape {
    MapShape::new(
        (0..world.map().rooms.len())
            .map(|r| world.cells(r).iter().map(|c| c.explorable).collect())
            .collect(),
    )
}

impl SwarmLink {
    /// Vehicle `me` of a swarm of `swarm_size` on `session`, for the map of `world`.
    pub fn open(
        session: &Session,
        keys: &MissionKeys,
        me: u16,
        swarm_size: u16,
        world: &World,
    ) -> Result<Self, OffboardError> {
        let v = u32::from(me);
        Ok(Self {
            me,
            swarm_size,
            rooms: world.map().rooms.len(),
            shape: map_shape(world),
            delta_out: WirePublisher::declare(session, &keys.swarm_delta(v))?,
            claim_out: WirePublisher::declare(session, &keys.swarm_claim(v))?,
            pose_out: WirePublisher::declare(session, &keys.swarm_pose(v))?,
            deltas: WireSubscriber::declare(session, &keys.every_vehicle(LEAF_DELTA))?,
            claims: WireSubscriber::declare(session, &keys.every_vehicle(LEAF_CLAIM))?,
            poses: WireSubscriber::declare(session, &keys.every_vehicle(LEAF_POSE))?,
            watcher: VehicleWatcher::declare(session, keys)?,
            map: StateQueryable::declare(
                session,
                &keys.vehicle_map(v),
                SwarmMap::empty(&map_shape(world)),
            )?,
            _alive: declare_alive(session, keys, v)?,
            keys: keys.clone(),
            rejected: RejectionCounts::default(),
        })
    }

    /// Publishes one of this vehicle's messages (`tick`: the mission tick, for poses).
    pub fn send(&self, msg: &SwarmMessage, tick: u64) -> Result<(), OffboardError> {
        match item_of(msg, tick) {
            SwarmItem::Delta(d) => self.delta_out.send(&d),
            SwarmItem::Claim(c) => self.claim_out.send(&c),
            SwarmItem::Pose(p) => self.pose_out.send(&p),
        }
    }

    /// Takes everything that arrived, waiting at most `wait` for the first item; checked
    /// messages and presence changes go to `out` (deltas, then claims, then poses, then
    /// presence). Own messages and refused ones are not passed on.
    pub fn poll(&mut self, wait: Duration, out: &mut Vec<Inbound>) -> Result<(), OffboardError> {
        let deadline = Instant::now() + wait;
        let before = out.len();
        loop {
            self.drain(out)?;
            if out.len() > before || Instant::now() >= deadline {
                return Ok(());
            }
            std::thread::sleep(POLL_STEP);
        }
    }

    fn drain(&mut self, out: &mut Vec<Inbound>) -> Result<(), OffboardError> {
        let me = u32::from(self.me);
        while let Some((key, d)) = self.deltas.recv_timeout(Duration::ZERO)? {
            match self.keys.vehicle_of(&key) {
                Some(kv) if kv != me => match check_delta(&d, kv, &self.shape, self.swarm_size) {
                    Ok(()) => out.push(Inbound::Message(SwarmMessage::Delta(d.into()))),
                    Err(e) => self.rejected.count(&e),
                },
                _ => {}
            }
        }
        while let Some((key, c)) = self.claims.recv_timeout(Duration::ZERO)? {
            match self.keys.vehicle_of(&key) {
                Some(kv) if kv != me => match check_claim(&c, kv, self.rooms, self.swarm_size) {
                    Ok(()) => out.push(Inbound::Message(SwarmMessage::Claim(c.into()))),
                    Err(e) => self.rejected.count(&e),
                },
                _ => {}
            }
        }
        while let Some((key, p)) = self.poses.recv_timeout(Duration::ZERO)? {
            match self.keys.vehicle_of(&key) {
                Some(kv) if kv != me => match check_pose(&p, kv, self.swarm_size) {
                    Ok(()) => out.push(Inbound::Message(message_of(SwarmItem::Pose(p)))),
                    Err(e) => self.rejected.count(&e),
                },
                _ => {}
            }
        }
        while let Some(p) = self.watcher.recv_timeout(Duration::ZERO)? {
            let Ok(v) = u16::try_from(p.vehicle_id) else {
                continue;
            };
            if v == self.me || v >= self.swarm_size {
                continue;
            }
            out.push(if p.alive {
                Inbound::Joined(v)
            } else {
                Inbound::Lost(v)
            });
        }
        Ok(())
    }

    /// Answers map queries (a ground station or vehicle that starts or comes back) with this
    /// vehicle's whole map from now on.
    pub fn publish_map(&self, mm: &MapManager) -> Result<(), OffboardError> {
        self.map.set(snapshot(&self.shape, mm))
    }

    /// Gathers the whole map from every vehicle's and the ground station's map queryables
    /// (waiting at most `timeout`), for a vehicle that joins late or comes back; returns the
    /// cells to merge. Snapshots that do not fit the map are refused and counted.
    pub fn gather(
        &mut self,
        session: &Session,
        timeout: Duration,
    ) -> Result<Vec<CellId>, OffboardError> {
        let drops = DropCounter::default();
        let mut merged = SwarmMap::empty(&self.shape);
        let keys = [self.keys.every_vehicle("swarm-map"), self.keys.swarm_map()];
        for key in keys {
            for (_, snap) in query_all::<SwarmMap>(session, &key, timeout, &drops)? {
                match check_snapshot(&snap, &self.shape) {
                    Ok(()) => {
                        merged.merge(&snap);
                    }
                    Err(e) => self.rejected.count(&e),
                }
            }
        }
        Ok(merged
            .cells()
            .map(|(room, cell)| CellId { room, cell })
            .collect())
    }

    /// Messages that decoded but were refused by the checks, by reason.
    pub fn rejections(&self) -> RejectionCounts {
        self.rejected
    }

    /// Frames that did not decode (truncated, oversized, wrong kind or version), per key class:
    /// deltas, claims, poses.
    pub fn decode_drops(&self) -> [DropCounts; 3] {
        [self.deltas.drops(), self.claims.drops(), self.poses.drops()]
    }

    /// Messages dropped unread because a receive queue was full (this vehicle fell behind):
    /// deltas, claims, poses, liveliness changes.
    pub fn overflowed(&self) -> [u64; 4] {
        [
            self.deltas.overflowed(),
            self.claims.overflowed(),
            self.poses.overflowed(),
            self.watcher.overflowed(),
        ]
    }
}

/// A vehicle's message in its wire form (`tick`: the mission tick, for poses).
pub fn item_of(msg: &SwarmMessage, tick: u64) -> SwarmItem {
    match msg {
        SwarmMessage::Delta(d) => SwarmItem::Delta(SwarmDelta::from(d.clone())),
        SwarmMessage::Claim(c) => SwarmItem::Claim(SwarmClaim::from(*c)),
        SwarmMessage::Pose {
            vehicle,
            position,
            yaw_rad,
            mode,
        } => SwarmItem::Pose(SwarmPose {
            vehicle: *vehicle,
            tick,
            x_m: position[0],
            y_m: position[1],
            yaw_rad: *yaw_rad,
            mode: *mode,
        }),
    }
}

/// The message of a wire item (checked by its caller).
pub fn message_of(item: SwarmItem) -> SwarmMessage {
    match item {
        SwarmItem::Delta(d) => SwarmMessage::Delta(d.into()),
        SwarmItem::Claim(c) => SwarmMessage::Claim(c.into()),
        SwarmItem::Pose(p) => SwarmMessage::Pose {
            vehicle: p.vehicle,
            position: [p.x_m, p.y_m],
            yaw_rad: p.yaw_rad,
            mode: p.mode,
        },
    }
}
