//! Off-board transport: Zenoh sessions, key expressions, typed publishers and subscribers of
//! [`crate::wire`] messages, a liveliness token per vehicle and a mission-state queryable.
//!
//! Everything here is synchronous (`zenoh::Wait`); zenoh runs its own runtime threads, so a
//! node needs no async code. Every receive is bounded by a timeout.

use std::marker::PhantomData;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Config, Session, Wait};

use crate::queue::BoundedQueue;
use crate::wire::{CodecError, DropCounter, DropCounts, MAX_FRAME_BYTES, WireMessage, encode};

/// Why an off-board operation failed.
#[derive(Debug, thiserror::Error)]
pub enum OffboardError {
    /// The Zenoh configuration was refused.
    #[error("invalid zenoh configuration {key}: {source}")]
    Config {
        /// The configuration key.
        key: String,
        /// Zenoh's reason.
        source: zenoh::Error,
    },
    /// A zenoh operation failed.
    #[error("zenoh {what} failed: {source}")]
    Zenoh {
        /// What was attempted.
        what: String,
        /// Zenoh's reason.
        source: zenoh::Error,
    },
    /// A message could not be encoded.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// The shared state lock was poisoned by a panicking thread.
    #[error("the mission state lock is poisoned")]
    Poisoned,
}

pub(crate) fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> OffboardError {
    let what = what.into();
    move |source| OffboardError::Zenoh { what, source }
}

/// The role of a Zenoh session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ZenohMode {
    /// A peer: talks to the peers and routers it connects to or is connected from.
    #[default]
    Peer,
    /// A client: talks only through the router it connects to.
    Client,
    /// A router: routes between the clients and peers connected to it (the launcher runs one).
    Router,
}

impl ZenohMode {
    fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// How a process joins the Zenoh network.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ZenohOptions {
    /// Session role.
    pub mode: ZenohMode,
    /// Endpoints to listen on, for example `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to, for example `tcp/HOST:7447`.
    pub connect: Vec<String>,
    /// Whether multicast scouting finds peers by itself (off for loopback tests).
    pub multicast_scouting: bool,
    /// Link lease, milliseconds: a peer silent this long is dropped, and its liveliness tokens
    /// with it (Zenoh's default, 10 s, when `None`). A closed socket (a process that dies on
    /// the same host) is noticed at once either way; the lease is for a host that vanishes.
    pub lease_ms: Option<u64>,
}

/// The link lease the swarm's sessions use, milliseconds: a vanished vehicle loses its claims
/// within this (the swarm's goal is 2 s).
pub const SWARM_LEASE_MS: u64 = 1500;

impl ZenohOptions {
    /// The Zenoh configuration of these options.
    pub fn to_config(&self) -> Result<Config, OffboardError> {
        let mut config = Config::default();
        let mut set = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|source| OffboardError::Config {
                    key: key.to_string(),
                    source,
                })
        };
        let list = |v: &[String]| {
            let quoted: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
            format!("[{}]", quoted.join(","))
        };
        set("mode", format!("{:?}", self.mode.as_str()))?;
        set("listen/endpoints", list(&self.listen))?;
        set("connect/endpoints", list(&self.connect))?;
        set(
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        if let Some(ms) = self.lease_ms {
            set("transport/link/tx/lease", ms.to_string())?;
        }
        Ok(config)
    }

    /// Opens a session with these options.
    pub fn open(&self) -> Result<Session, OffboardError> {
        zenoh::open(self.to_config()?)
            .wait()
            .map_err(zerr("open session"))
    }
}

/// The key expressions of one mission (STYLE point 12).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MissionKeys {
    mission: String,
}

impl MissionKeys {
    /// The keys of `mission` (1-32 characters of `[A-Za-z0-9_-]`, as for [`crate::VehicleScope`]).
    pub fn new(mission: &str) -> Result<Self, crate::OnboardError> {
        crate::VehicleScope::new(mission, 0)?;
        Ok(Self {
            mission: mission.to_string(),
        })
    }

    /// `scoutflow/<mission>/uav/<id>/status`.
    pub fn status(&self, vehicle_id: u32) -> String {
        format!("scoutflow/{}/uav/{vehicle_id}/status", self.mission)
    }

    /// `scoutflow/<mission>/uav/<id>/map`.
    pub fn map(&self, vehicle_id: u32) -> String {
        format!("scoutflow/{}/uav/{vehicle_id}/map", self.mission)
    }

    /// `scoutflow/<mission>/uav/<id>/plan`.
    pub fn plan(&self, vehicle_id: u32) -> String {
        format!("scoutflow/{}/uav/{vehicle_id}/plan", self.mission)
    }

    /// `scoutflow/<mission>/uav/<id>/alive`: the vehicle's liveliness token.
    pub fn alive(&self, vehicle_id: u32) -> String {
        format!("scoutflow/{}/uav/{vehicle_id}/alive", self.mission)
    }

    /// `scoutflow/<mission>/uav/*/<leaf>`: one leaf of every vehicle.
    pub fn every_vehicle(&self, leaf: &str) -> String {
        format!("scoutflow/{}/uav/*/{leaf}", self.mission)
    }

    /// `scoutflow/<mission>/uav/<id>/delta`: the vehicle's map deltas ([`crate::SwarmDelta`]).
    pub fn swarm_delta(&self, vehicle_id: u32) -> String {
        format!(
            "scoutflow/{}/uav/{vehicle_id}/{}",
            self.mission,
            crate::swarm::LEAF_DELTA
        )
    }

    /// `scoutflow/<mission>/uav/<id>/claim`: the vehicle's room claims ([`crate::SwarmClaim`]).
    pub fn swarm_claim(&self, vehicle_id: u32) -> String {
        format!(
            "scoutflow/{}/uav/{vehicle_id}/{}",
            self.mission,
            crate::swarm::LEAF_CLAIM
        )
    }

    /// `scoutflow/<mission>/uav/<id>/pose`: the vehicle's pose broadcasts ([`crate::SwarmPose`]).
    pub fn swarm_pose(&self, vehicle_id: u32) -> String {
        format!(
            "scoutflow/{}/uav/{vehicle_id}/{}",
            self.mission,
            crate::swarm::LEAF_POSE
        )
    }

    /// `scoutflow/<mission>/uav/<id>/swarm-map`: the queryable of one vehicle's whole map (what
    /// a ground station that starts or comes back gathers the map from).
    pub fn vehicle_map(&self, vehicle_id: u32) -> String {
        format!("scoutflow/{}/uav/{vehicle_id}/swarm-map", self.mission)
    }

    /// `scoutflow/<mission>/swarm/map`: the queryable answering the whole merged map
    /// ([`crate::SwarmMap`]).
    pub fn swarm_map(&self) -> String {
        format!("scoutflow/{}/swarm/map", self.mission)
    }

    /// `scoutflow/<mission>/command`: the ground station's mission commands
    /// ([`crate::MissionCommand`]).
    pub fn command(&self) -> String {
        format!("scoutflow/{}/command", self.mission)
    }

    /// `scoutflow/<mission>/state`: the mission-state queryable.
    pub fn state(&self) -> String {
        format!("scoutflow/{}/state", self.mission)
    }

    /// The vehicle id in a key `scoutflow/<mission>/uav/<id>/...`, if it is one.
    pub fn vehicle_of(&self, key: &str) -> Option<u32> {
        let rest = key
            .strip_prefix("scoutflow/")?
            .strip_prefix(&self.mission)?;
        let rest = rest.strip_prefix("/uav/")?;
        // The id as the key builders write it: decimal digits, no sign, no leading zero (the
        // fuzzer found `uav/+1/...` and `uav/01/...` read as vehicle 1, a second name for
        // vehicle 1's keys that the router's access rules do not cover).
        let id = rest.split('/').next()?;
        let canonical = !id.is_empty()
            && id.bytes().all(|b| b.is_ascii_digit())
            && (id == "0" || !id.starts_with('0'));
        if !canonical {
            return None;
        }
        id.parse().ok()
    }
}

/// What a process does with each frame its [`WirePublisher`]s send, besides sending it: its
/// key and the frame (`launch --record` logs them). Set once per process.
pub type SendHook = fn(&str, &[u8]);

static SEND_HOOK: std::sync::OnceLock<SendHook> = std::sync::OnceLock::new();

/// Sets this process's [`SendHook`]; false if one was set before.
pub fn set_send_hook(hook: SendHook) -> bool {
    SEND_HOOK.set(hook).is_ok()
}

/// Publishes `T` frames on one key.
#[derive(Debug)]
pub struct WirePublisher<T: WireMessage> {
    publisher: Publisher<'static>,
    /// Whether its frames go to the process's [`SendHook`].
    hooked: bool,
    _msg: PhantomData<T>,
}

impl<T: WireMessage> WirePublisher<T> {
    /// Declares a publisher on `key`.
    pub fn declare(session: &Session, key: &str) -> Result<Self, OffboardError> {
        let publisher = session
            .declare_publisher(key.to_string())
            .wait()
            .map_err(zerr(format!("declare publisher {key}")))?;
        Ok(Self {
            publisher,
            hooked: true,
            _msg: PhantomData,
        })
    }

    /// Declares a publisher on `key` whose puts wait for room in a full outgoing queue
    /// instead of being dropped (Zenoh's `CongestionControl::Block`): for messages a lockstep
    /// mission cannot lose (the fleet's ticks, reports and frames).
    pub fn declare_blocking(session: &Session, key: &str) -> Result<Self, OffboardError> {
        let publisher = session
            .declare_publisher(key.to_string())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(zerr(format!("declare publisher {key}")))?;
        Ok(Self {
            publisher,
            hooked: true,
            _msg: PhantomData,
        })
    }

    /// This publisher without the [`SendHook`] (its sends are seen elsewhere).
    pub fn unhooked(mut self) -> Self {
        self.hooked = false;
        self
    }

    /// Encodes and sends one message.
    pub fn send(&self, msg: &T) -> Result<(), OffboardError> {
        let frame = encode(msg)?;
        if self.hooked
            && let Some(hook) = SEND_HOOK.get()
        {
            hook(self.publisher.key_expr().as_str(), &frame);
        }
        self.publisher
            .put(frame)
            .wait()
            .map_err(zerr(format!("put on {}", self.publisher.key_expr())))
    }

    /// Whether at least one subscriber matches the key now.
    pub fn has_subscribers(&self) -> Result<bool, OffboardError> {
        self.publisher
            .matching_status()
            .wait()
            .map(|s| s.matching())
            .map_err(zerr("matching status"))
    }
}

/// Frames a [`WireSubscriber`] holds before the oldest is dropped: a flood on one key never
/// blocks the Zenoh session that carries the others.
pub const SUBSCRIBER_QUEUE: usize = 256;

/// Receives `T` frames on a key expression; garbage is dropped and counted. Its queue holds
/// [`SUBSCRIBER_QUEUE`] frames; when it is full the oldest goes and is counted
/// ([`Self::overflowed`]).
#[derive(Debug)]
pub struct WireSubscriber<T: WireMessage> {
    _subscriber: Subscriber<()>,
    queue: Arc<BoundedQueue<Sample>>,
    drops: Arc<DropCounter>,
    _msg: PhantomData<T>,
}

fn decode_payload<T: WireMessage>(drops: &DropCounter, sample: &Sample) -> Option<T> {
    let payload = sample.payload();
    if payload.len() > MAX_FRAME_BYTES {
        drops.count(&CodecError::Oversize(payload.len()));
        return None;
    }
    drops.decode::<T>(&payload.to_bytes())
}

impl<T: WireMessage> WireSubscriber<T> {
    /// Declares a subscriber on `key` (wildcards allowed).
    pub fn declare(session: &Session, key: &str) -> Result<Self, OffboardError> {
        Self::declare_with_capacity(session, key, SUBSCRIBER_QUEUE)
    }

    /// [`Self::declare`] with a queue of `capacity` frames (a fleet's vehicle hears every
    /// other vehicle each tick).
    pub fn declare_with_capacity(
        session: &Session,
        key: &str,
        capacity: usize,
    ) -> Result<Self, OffboardError> {
        let queue = Arc::new(BoundedQueue::new(capacity.max(1)));
        let q = Arc::clone(&queue);
        let subscriber = session
            .declare_subscriber(key.to_string())
            .callback(move |sample| q.push(sample))
            .wait()
            .map_err(zerr(format!("declare subscriber {key}")))?;
        Ok(Self {
            _subscriber: subscriber,
            queue,
            drops: Arc::new(DropCounter::default()),
            _msg: PhantomData,
        })
    }

    /// The next valid message and the key it came on, waiting at most `timeout`; frames that
    /// fail to decode are counted and skipped.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<(String, T)>, OffboardError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(sample) = self.queue.pop_timeout(left) else {
                return Ok(None);
            };
            if sample.kind() != SampleKind::Put {
                continue;
            }
            if let Some(msg) = decode_payload::<T>(&self.drops, &sample) {
                return Ok(Some((sample.key_expr().to_string(), msg)));
            }
            if deadline <= Instant::now() {
                return Ok(None);
            }
        }
    }

    /// Frames dropped so far, by reason.
    pub fn drops(&self) -> DropCounts {
        self.drops.snapshot()
    }

    /// Frames dropped unread because the queue was full (the receiver fell behind).
    pub fn overflowed(&self) -> u64 {
        self.queue.overflowed()
    }
}

/// Declares the liveliness token of a vehicle; it lives until dropped or the process dies.
pub fn declare_alive(
    session: &Session,
    keys: &MissionKeys,
    vehicle_id: u32,
) -> Result<LivelinessToken, OffboardError> {
    let key = keys.alive(vehicle_id);
    session
        .liveliness()
        .declare_token(key.clone())
        .wait()
        .map_err(zerr(format!("declare token {key}")))
}

/// A vehicle came or went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Presence {
    /// Vehicle id.
    pub vehicle_id: u32,
    /// `true` when it appeared, `false` when it left (or died).
    pub alive: bool,
}

/// Watches the liveliness tokens of every vehicle of a mission.
#[derive(Debug)]
pub struct VehicleWatcher {
    keys: MissionKeys,
    _subscriber: Subscriber<()>,
    queue: Arc<BoundedQueue<Sample>>,
}

impl VehicleWatcher {
    /// Starts watching; vehicles already alive are reported first.
    pub fn declare(session: &Session, keys: &MissionKeys) -> Result<Self, OffboardError> {
        let queue = Arc::new(BoundedQueue::new(SUBSCRIBER_QUEUE));
        let q = Arc::clone(&queue);
        let subscriber = session
            .liveliness()
            .declare_subscriber(keys.every_vehicle("alive"))
            .history(true)
            .callback(move |sample| q.push(sample))
            .wait()
            .map_err(zerr("declare liveliness subscriber"))?;
        Ok(Self {
            keys: keys.clone(),
            _subscriber: subscriber,
            queue,
        })
    }

    /// The next change, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<Presence>, OffboardError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(sample) = self.queue.pop_timeout(left) else {
                return Ok(None);
            };
            if let Some(vehicle_id) = self.keys.vehicle_of(sample.key_expr().as_str()) {
                let alive = sample.kind() == SampleKind::Put;
                return Ok(Some(Presence { vehicle_id, alive }));
            }
        }
    }

    /// Presence changes dropped unread because the queue was full (the receiver fell far
    /// behind; the vehicles' liveliness may then be out of date).
    pub fn overflowed(&self) -> u64 {
        self.queue.overflowed()
    }
}

/// Answers queries on a key with the current value of a shared message.
#[derive(Debug)]
pub struct StateQueryable<T: WireMessage + Send + 'static> {
    state: Arc<Mutex<T>>,
    _queryable: Queryable<()>,
}

impl<T: WireMessage + Send + 'static> StateQueryable<T> {
    /// Declares a queryable on `key` answering with `initial` until [`Self::set`] changes it.
    pub fn declare(session: &Session, key: &str, initial: T) -> Result<Self, OffboardError> {
        let state = Arc::new(Mutex::new(initial));
        let shared = Arc::clone(&state);
        // Replies carry the queryable's own key: a query may use wildcards, a reply may not.
        let own_key = key.to_string();
        let queryable = session
            .declare_queryable(key.to_string())
            .callback(move |query: Query| {
                let frame = match shared.lock() {
                    Ok(guard) => encode(&*guard),
                    Err(_) => return,
                };
                match frame {
                    Ok(frame) => {
                        if let Err(e) = query.reply(own_key.clone(), frame).wait() {
                            tracing::debug!(error = %e, "could not answer a query");
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "could not encode the state"),
                }
            })
            .wait()
            .map_err(zerr(format!("declare queryable {key}")))?;
        Ok(Self {
            state,
            _queryable: queryable,
        })
    }

    /// Replaces the value answered from now on.
    pub fn set(&self, value: T) -> Result<(), OffboardError> {
        *self.state.lock().map_err(|_| OffboardError::Poisoned)? = value;
        Ok(())
    }
}

/// Asks the queryable on `key` for its value; `None` when no valid answer came within
/// `timeout` (invalid answers are counted in `drops`).
pub fn query_state<T: WireMessage>(
    session: &Session,
    key: &str,
    timeout: Duration,
    drops: &DropCounter,
) -> Result<Option<T>, OffboardError> {
    let replies = session
        .get(key.to_string())
        .timeout(timeout)
        .wait()
        .map_err(zerr(format!("get {key}")))?;
    let deadline = Instant::now() + timeout;
    loop {
        // `Err` means every reply is in (the channel closed): no valid answer.
        let Ok(Some(reply)) = replies.recv_deadline(deadline) else {
            return Ok(None);
        };
        if let Ok(sample) = reply.result()
            && let Some(msg) = decode_payload::<T>(drops, sample)
        {
            return Ok(Some(msg));
        }
    }
}

/// Asks every queryable matching `key` (a key expression, wildcards allowed) and returns every
/// valid answer with the key it came from, waiting at most `timeout` (invalid answers are counted
/// in `drops`).
pub fn query_all<T: WireMessage>(
    session: &Session,
    key: &str,
    timeout: Duration,
    drops: &DropCounter,
) -> Result<Vec<(String, T)>, OffboardError> {
    let replies = session
        .get(key.to_string())
        .timeout(timeout)
        .wait()
        .map_err(zerr(format!("get {key}")))?;
    let deadline = Instant::now() + timeout;
    let mut out = Vec::new();
    // `Err` means every reply is in (the channel closed).
    while let Ok(Some(reply)) = replies.recv_deadline(deadline) {
        if let Ok(sample) = reply.result()
            && let Some(msg) = decode_payload::<T>(drops, sample)
        {
            out.push((sample.key_expr().to_string(), msg));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn the_lease_reaches_the_zenoh_config_and_a_session_opens_with_it() {
        let opts = ZenohOptions {
            lease_ms: Some(SWARM_LEASE_MS),
            ..ZenohOptions::default()
        };
        let config = opts.to_config().unwrap();
        assert_eq!(
            config.get_json("transport/link/tx/lease").unwrap(),
            SWARM_LEASE_MS.to_string()
        );
        let default = ZenohOptions::default().to_config().unwrap();
        assert_eq!(
            default.get_json("transport/link/tx/lease").unwrap(),
            "10000",
            "Zenoh's own default when none is set"
        );
        let session = opts.open().unwrap();
        session.close().wait().unwrap();
    }

    #[test]
    fn a_vehicle_key_has_one_spelling() {
        let keys = MissionKeys::new("m").unwrap();
        for v in [0, 1, 7, 63, 4_000_000_000] {
            assert_eq!(keys.vehicle_of(&keys.status(v)), Some(v));
            assert_eq!(keys.vehicle_of(&keys.swarm_delta(v)), Some(v));
        }
        // Found by the offboard_keys fuzz target: other spellings of vehicle 1 (fuzz/artifacts-found).
        for key in [
            "scoutflow/m/uav/01/status",
            "scoutflow/m/uav/+1/status",
            "scoutflow/m/uav//status",
            "scoutflow/m/uav/1a/status",
            "scoutflow/m/uav/ 1/status",
            "scoutflow/m/uav/99999999999/status",
            "scoutflow/mm/uav/1/status",
        ] {
            assert_eq!(keys.vehicle_of(key), None, "{key}");
        }
    }
}
