//! The ground station's copy of the swarm's map: every vehicle's deltas merged into one
//! grow-only [`SwarmMap`], answered on `scoutflow/<mission>/swarm/map` to anyone who asks.
//!
//! A ground station that starts late or comes back after a crash gathers the whole map at once
//! from the vehicles' map queryables ([`GroundMap::recover`]), then follows the deltas. Deltas
//! and snapshots are checked like every swarm message (cells outside the map, forged senders,
//! oversized, truncated): refused ones are counted and change nothing.

use std::time::Duration;

use scoutflow_transport::swarm::{
    LEAF_DELTA, MapShape, RejectionCounts, SwarmDelta, SwarmMap, check_delta, check_snapshot,
};
use scoutflow_transport::{
    DropCounter, DropCounts, MissionKeys, OffboardError, StateQueryable, WireSubscriber, encode,
    query_all,
};
use scoutflow_world::World;
use zenoh::Session;

use crate::swarm_link::map_shape;

/// The merged map of the swarm, as the ground station holds it.
pub struct GroundMap {
    keys: MissionKeys,
    shape: MapShape,
    swarm_size: u16,
    map: SwarmMap,
    deltas: WireSubscriber<SwarmDelta>,
    queryable: StateQueryable<SwarmMap>,
    rejected: RejectionCounts,
    snapshot_drops: DropCounter,
    delta_bytes: usize,
}

impl GroundMap {
    /// An empty map of `world` for a swarm of `swarm_size`, following the deltas and answering
    /// map queries on `session`.
    pub fn open(
        session: &Session,
        keys: &MissionKeys,
        swarm_size: u16,
        world: &World,
    ) -> Result<Self, OffboardError> {
        let shape = map_shape(world);
        let map = SwarmMap::empty(&shape);
        Ok(Self {
            deltas: WireSubscriber::declare(session, &keys.every_vehicle(LEAF_DELTA))?,
            queryable: StateQueryable::declare(session, &keys.swarm_map(), map.clone())?,
            keys: keys.clone(),
            shape,
            swarm_size,
            map,
            rejected: RejectionCounts::default(),
            snapshot_drops: DropCounter::default(),
            delta_bytes: 0,
        })
    }

    /// Gathers every vehicle's whole map (waiting at most `timeout` for the answers) and merges
    /// it in; returns how many cells were new.
    pub fn recover(
        &mut self,
        session: &Session,
        timeout: Duration,
    ) -> Result<usize, OffboardError> {
        let key = self.keys.every_vehicle("swarm-map");
        let mut new = 0;
        for (_, snap) in query_all::<SwarmMap>(session, &key, timeout, &self.snapshot_drops)? {
            match check_snapshot(&snap, &self.shape) {
                Ok(()) => new += self.map.merge(&snap),
                Err(e) => self.rejected.count(&e),
            }
        }
        self.queryable.set(self.map.clone())?;
        Ok(new)
    }

    /// Merges the deltas that arrived; returns how many cells were new.
    pub fn poll(&mut self) -> Result<usize, OffboardError> {
        let mut new = 0;
        while let Some((key, d)) = self.deltas.recv_timeout(Duration::ZERO)? {
            let Some(kv) = self.keys.vehicle_of(&key) else {
                continue;
            };
            match check_delta(&d, kv, &self.shape, self.swarm_size) {
                Ok(()) => {
                    // The frame's size on the wire (the codec is deterministic).
                    self.delta_bytes += encode(&d).map_or(0, |f| f.len());
                    new += self.map.apply(&d);
                }
                Err(e) => self.rejected.count(&e),
            }
        }
        if new > 0 {
            self.queryable.set(self.map.clone())?;
        }
        Ok(new)
    }

    /// Bytes of the accepted delta frames so far (postcard frames with the codec's header;
    /// Zenoh's own message header comes on top).
    pub fn delta_bytes(&self) -> usize {
        self.delta_bytes
    }

    /// The merged map.
    pub fn map(&self) -> &SwarmMap {
        &self.map
    }

    /// Messages refused by the checks, by reason.
    pub fn rejections(&self) -> RejectionCounts {
        self.rejected
    }

    /// Frames that did not decode: deltas, then snapshots.
    pub fn decode_drops(&self) -> [DropCounts; 2] {
        [self.deltas.drops(), self.snapshot_drops.snapshot()]
    }

    /// Deltas dropped unread because the receive queue was full (the station fell behind).
    pub fn overflowed(&self) -> u64 {
        self.deltas.overflowed()
    }
}
