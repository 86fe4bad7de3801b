//! Scoutflow's transports, in one home (STYLE points 2 and 12).
//!
//! - On board, between the operators of one vehicle: iceoryx2 shared-memory publish-subscribe of
//!   the fixed-size `#[repr(C)]` payloads in [`payload`], through the typed ports of
//!   [`onboard`] (event-based waiting, one iceoryx2 domain per vehicle), with [`cleanup`] to
//!   leave nothing in `/dev/shm`.
//! - Off board, to the ground station and between vehicles: Zenoh ([`offboard`]) carrying the
//!   serde messages of [`wire`], encoded with postcard behind one strict [`wire::decode`].
//! - [`swarm`]: the swarm's messages between vehicles (map deltas, room claims, poses, the whole
//!   map, mission commands) and the checks a receiver runs on them after decoding.
//! - [`probe`]: pose-to-command round trips over both, for the latency bench and health checks.
//!
//! Key expressions and service names, payload layouts and codec rules: `docs/transport.md`.
//!
//! Feature `io` (default): the transports themselves. Without it the crate is the message types,
//! their one strict codec and [`inspect::decode_any`] alone, with neither Zenoh nor iceoryx2 (the
//! Python binding's `scoutflow.wire` decodes the wire with it).

#[cfg(feature = "io")]
pub mod cleanup;
pub mod fleet;
pub mod inspect;
#[cfg(feature = "io")]
pub mod offboard;
#[cfg(feature = "io")]
pub mod onboard;
pub mod payload;
#[cfg(feature = "io")]
pub mod probe;
pub mod probe_msg;
pub mod queue;
#[cfg(feature = "io")]
pub mod secure;
pub mod swarm;
pub mod wire;

#[cfg(feature = "io")]
pub use cleanup::{CleanupError, CleanupReport, clean_domain, leftover_files};
#[cfg(feature = "io")]
pub use offboard::{
    MissionKeys, OffboardError, Presence, SWARM_LEASE_MS, SendHook, StateQueryable, VehicleWatcher,
    WirePublisher, WireSubscriber, ZenohMode, ZenohOptions, declare_alive, query_all, query_state,
    set_send_hook,
};
#[cfg(feature = "io")]
pub use onboard::{
    OnboardError, OnboardNode, OnboardPublisher, OnboardSubscriber, VehicleScope,
    init_iceoryx2_logging,
};
pub use payload::{
    ActionCommand, ClockTick, GlobalObsSample, MAX_LEFT_CODE, MAX_NEIGHBOURS, MAX_ROOMS,
    MapStatusSample, NeighbourSample, ObservationMode, ObservationSample, ObservationView,
    ObservationWire, OnboardPayload, PayloadError, PlanSample, PortPayload, PoseSample, TickAck,
    VelocitySetpoint,
};
pub use queue::BoundedQueue;
#[cfg(feature = "io")]
pub use secure::{AccessPolicy, LinkRole, SecureLink, SecureLinkError};
pub use swarm::{
    MAX_DELTA_CELLS, MAX_SNAPSHOT_ROOMS, MapShape, MissionCommand, MissionOrder, RejectionCounts,
    SwarmCell, SwarmClaim, SwarmDelta, SwarmMap, SwarmPose, SwarmRejection, check_claim,
    check_delta, check_pose, check_snapshot,
};
pub use wire::{
    CodecError, DropCounter, DropCounts, GlobalPlan, MapUpdate, MissionPhase, MissionState,
    RoomProgress, VehicleMode, VehicleStatus, WireMessage, decode, encode,
};
/// The Zenoh session type, for callers that open one through [`ZenohOptions::open`].
#[cfg(feature = "io")]
pub use zenoh::Session as ZenohSession;
