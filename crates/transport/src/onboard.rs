//! On-board transport: typed iceoryx2 publish-subscribe with event-based waiting.
//!
//! Each vehicle gets its own [`VehicleScope`]: service names `scoutflow/<mission>/uav<id>/<topic>`
//! and an iceoryx2 domain (file prefix `sf_<mission>_uav<id>_`), so simulated vehicles on one
//! machine never share resources and a launcher can clean up one vehicle's files
//! ([`crate::cleanup`]). Every publish-subscribe service has an Event service of the same name: a
//! publisher notifies after each send, so a subscriber blocks on the event instead of polling.
//! iceoryx2 `ipc::Service` ports are not `Send`: create them on the thread that uses them.

use std::time::{Duration, Instant};

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::payload::OnboardPayload;

/// How long [`OnboardSubscriber::recv_timeout`] polls, yielding between polls, before it waits
/// on the event.
const POLL_YIELD: Duration = Duration::from_micros(200);

/// The shortest wait handed to iceoryx2's timed wait (see [`OnboardSubscriber::recv_timeout`]).
const MIN_EVENT_WAIT: Duration = Duration::from_micros(1);

/// Most publishers (and notifiers) per service: several nodes answer the clock on one service.
pub const MAX_PUBLISHERS: usize = 16;
/// Most subscribers (and listeners) per service.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Samples a subscriber holds before the oldest is overwritten.
pub const SUBSCRIBER_BUFFER: usize = 16;
/// Most nodes per service.
pub const MAX_NODES: usize = 32;

/// Why an on-board operation failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OnboardError {
    /// A mission name that is empty, too long, or not made of `[A-Za-z0-9_-]`.
    #[error("invalid mission name {0:?} (1-32 characters of [A-Za-z0-9_-])")]
    MissionName(String),
    /// A topic that is empty or not made of `[A-Za-z0-9_]`.
    #[error("invalid topic {0:?} ([A-Za-z0-9_]+)")]
    Topic(String),
    /// iceoryx2 refused a name.
    #[error("iceoryx2 refused the name {name:?}: {detail}")]
    Name {
        /// The name.
        name: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(String),
    /// A service could not be opened or created.
    #[error("cannot open service {service}: {detail}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A port could not be created.
    #[error("cannot create a port on {service}: {detail}")]
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// Sending or notifying failed.
    #[error("cannot send on {service}: {detail}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// Receiving or waiting failed.
    #[error("cannot receive on {service}: {detail}")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        detail: String,
    },
}

/// Sets iceoryx2's own log level from `IOX2_LOG_LEVEL`, else to errors only (it warns on
/// stderr when no config file exists). Call once in a node's `main`.
pub fn init_iceoryx2_logging() {
    set_log_level_from_env_or(LogLevel::Error);
}

fn valid_chars(s: &str, extra: &[char]) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || extra.contains(&c))
}

/// One vehicle of one mission: the prefix of its services and its iceoryx2 domain.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct VehicleScope {
    mission: String,
    vehicle_id: u32,
}

impl VehicleScope {
    /// A scope; the mission name must be 1-32 characters of `[A-Za-z0-9_-]`.
    pub fn new(mission: &str, vehicle_id: u32) -> Result<Self, OnboardError> {
        if mission.len() > 32 || !valid_chars(mission, &['_', '-']) {
            return Err(OnboardError::MissionName(mission.to_string()));
        }
        Ok(Self {
            mission: mission.to_string(),
            vehicle_id,
        })
    }

    /// Mission name.
    pub fn mission(&self) -> &str {
        &self.mission
    }

    /// Vehicle id.
    pub fn vehicle_id(&self) -> u32 {
        self.vehicle_id
    }

    /// The full service name of a topic: `scoutflow/<mission>/uav<id>/<topic>`.
    pub fn service_name(&self, topic: &str) -> Result<String, OnboardError> {
        if !valid_chars(topic, &['_']) {
            return Err(OnboardError::Topic(topic.to_string()));
        }
        Ok(format!(
            "scoutflow/{}/uav{}/{topic}",
            self.mission, self.vehicle_id
        ))
    }

    /// The prefix of every file this vehicle's iceoryx2 domain creates: `sf_<mission>_uav<id>_`.
    pub fn file_prefix(&self) -> String {
        format!("sf_{}_uav{}_", self.mission, self.vehicle_id)
    }

    /// The iceoryx2 configuration of this vehicle's domain.
    pub fn config(&self) -> Result<Config, OnboardError> {
        let mut config = Config::global_config().clone();
        let prefix = self.file_prefix();
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|e| OnboardError::Name {
                name: prefix.clone(),
                detail: format!("{e:?}"),
            })?;
        Ok(config)
    }
}

/// An iceoryx2 node of one vehicle scope; makes typed publishers and subscribers.
#[derive(Debug)]
pub struct OnboardNode {
    node: Node<ipc::Service>,
    scope: VehicleScope,
}

impl OnboardNode {
    /// Creates a node named `name` (for example the operator id) in the vehicle's domain.
    /// Signals are left to the process (iceoryx2 does not install a Ctrl-C handler).
    pub fn create(scope: &VehicleScope, name: &str) -> Result<Self, OnboardError> {
        let node_name = NodeName::new(name).map_err(|e| OnboardError::Name {
            name: name.to_string(),
            detail: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&scope.config()?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| OnboardError::Node(format!("{e:?}")))?;
        Ok(Self {
            node,
            scope: scope.clone(),
        })
    }

    /// The vehicle scope.
    pub fn scope(&self) -> &VehicleScope {
        &self.scope
    }

    /// The underlying iceoryx2 node (for WaitSets and other services).
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    fn open<T: OnboardPayload>(&self, topic: &str) -> Result<Ports<T>, OnboardError> {
        let service = self.scope.service_name(topic)?;
        let name = ServiceName::new(&service).map_err(|e| OnboardError::Name {
            name: service.clone(),
            detail: format!("{e:?}"),
        })?;
        let err = |e: &dyn core::fmt::Debug| OnboardError::Service {
            service: service.clone(),
            detail: format!("{e:?}"),
        };
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .history_size(0)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| err(&e))?;
        let event = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(MAX_PUBLISHERS)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| err(&e))?;
        Ok(Ports {
            service,
            pubsub,
            event,
        })
    }

    /// A publisher of `T` on its default topic ([`OnboardPayload::TOPIC`]).
    pub fn publisher<T: OnboardPayload>(&self) -> Result<OnboardPublisher<T>, OnboardError> {
        self.publisher_on(T::TOPIC)
    }

    /// A publisher of `T` on `topic`.
    pub fn publisher_on<T: OnboardPayload>(
        &self,
        topic: &str,
    ) -> Result<OnboardPublisher<T>, OnboardError> {
        let ports = self.open::<T>(topic)?;
        let port_err = |e: &dyn core::fmt::Debug| OnboardError::Port {
            service: ports.service.clone(),
            detail: format!("{e:?}"),
        };
        let publisher = ports
            .pubsub
            .publisher_builder()
            .create()
            .map_err(|e| port_err(&e))?;
        let notifier = ports
            .event
            .notifier_builder()
            .create()
            .map_err(|e| port_err(&e))?;
        Ok(OnboardPublisher {
            service: ports.service,
            publisher,
            notifier,
            factory: ports.pubsub,
        })
    }

    /// A subscriber of `T` on its default topic ([`OnboardPayload::TOPIC`]).
    pub fn subscriber<T: OnboardPayload>(&self) -> Result<OnboardSubscriber<T>, OnboardError> {
        self.subscriber_on(T::TOPIC)
    }

    /// A subscriber of `T` on `topic`.
    pub fn subscriber_on<T: OnboardPayload>(
        &self,
        topic: &str,
    ) -> Result<OnboardSubscriber<T>, OnboardError> {
        let ports = self.open::<T>(topic)?;
        let port_err = |e: &dyn core::fmt::Debug| OnboardError::Port {
            service: ports.service.clone(),
            detail: format!("{e:?}"),
        };
        let subscriber = ports
            .pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| port_err(&e))?;
        let listener = ports
            .event
            .listener_builder()
            .create()
            .map_err(|e| port_err(&e))?;
        Ok(OnboardSubscriber {
            service: ports.service,
            subscriber,
            listener,
        })
    }
}

struct Ports<T: OnboardPayload> {
    service: String,
    pubsub: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    event: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
}

/// Sends `T` samples and wakes the subscribers' listeners.
pub struct OnboardPublisher<T: OnboardPayload> {
    service: String,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    factory: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
}

impl<T: OnboardPayload> std::fmt::Debug for OnboardPublisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnboardPublisher")
            .field("service", &self.service)
            .finish_non_exhaustive()
    }
}

impl<T: OnboardPayload> OnboardPublisher<T> {
    /// Writes `value` straight into shared memory, sends it and notifies; returns how many
    /// subscribers received it.
    pub fn send(&self, value: T) -> Result<usize, OnboardError> {
        let err = |e: &dyn core::fmt::Debug| OnboardError::Send {
            service: self.service.clone(),
            detail: format!("{e:?}"),
        };
        let sample = self.publisher.loan_uninit().map_err(|e| err(&e))?;
        let delivered = sample.write_payload(value).send().map_err(|e| err(&e))?;
        self.notifier.notify().map_err(|e| err(&e))?;
        Ok(delivered)
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Subscribers connected to the service now (of every node, this one's included).
    pub fn subscribers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        self.factory.dynamic_config().number_of_subscribers()
    }
}

/// Receives `T` samples; waits on the service's event instead of polling.
#[derive(Debug)]
pub struct OnboardSubscriber<T: OnboardPayload> {
    service: String,
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
}

impl<T: OnboardPayload> OnboardSubscriber<T> {
    fn recv_err(&self, e: &dyn core::fmt::Debug) -> OnboardError {
        OnboardError::Receive {
            service: self.service.clone(),
            detail: format!("{e:?}"),
        }
    }

    /// The next sample if one is waiting (does not block).
    pub fn try_recv(&self) -> Result<Option<T>, OnboardError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(self.recv_err(&e)),
        }
    }

    /// The newest waiting sample, discarding older ones (does not block).
    pub fn latest(&self) -> Result<Option<T>, OnboardError> {
        let mut newest = None;
        while let Some(v) = self.try_recv()? {
            newest = Some(v);
        }
        Ok(newest)
    }

    /// The next sample, waiting on the event at most `timeout`; `None` when none came.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<T>, OnboardError> {
        let start = Instant::now();
        let deadline = start + timeout;
        // Poll first, yielding the core between polls: in a loop the next sample usually
        // comes within microseconds, and a process asleep on the event takes tens to wake.
        let poll = POLL_YIELD.min(timeout);
        while start.elapsed() < poll {
            if let Some(v) = self.try_recv()? {
                return Ok(Some(v));
            }
            std::thread::yield_now();
        }
        loop {
            if let Some(v) = self.try_recv()? {
                return Ok(Some(v));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            // iceoryx2 0.10 waits on a Unix datagram socket with SO_RCVTIMEO set from the
            // timeout truncated to whole microseconds, and a zero SO_RCVTIMEO waits for ever:
            // a wait of under 1 us would block until the next event (found against PX4 SITL,
            // where a MAVLink node so blocked stopped its setpoint stream and PX4 landed).
            let wait = left.max(MIN_EVENT_WAIT);
            match self.listener.timed_wait(|_| {}, wait) {
                // A signal (SIGTERM to stop the node) woke the wait: look again; the caller
                // sees its stop flag on return.
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(self.recv_err(&e)),
            }
        }
    }

    /// Clears pending wake-ups (call after a WaitSet woke on [`Self::listener`]).
    pub fn drain_events(&self) -> Result<(), OnboardError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| self.recv_err(&e))
    }

    /// The event listener, to attach to a WaitSet (`waitset.attach_notification(listener)`)
    /// when a node waits on several inputs.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// The full service name.
    pub fn service(&self) -> &str {
        &self.service
    }
}

#[cfg(test)]
#[path = "onboard_tests.rs"]
mod tests;
