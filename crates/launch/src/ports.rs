//! A node's inputs and outputs, over whichever transport its edges use.
//!
//! The graph decides the transport of every edge from where its two nodes live
//! ([`scoutflow_graph::Transport`]): a queue in memory between the nodes of one process group,
//! iceoryx2 shared memory between nodes of one vehicle, Zenoh everywhere else. A node asks
//! [`NodeIo`] for its input or output by name and gets a port that hides the difference: one
//! receive, one send, one readiness check.

use std::any::Any;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use scoutflow_graph::{Graph, Node, Transport};
use scoutflow_transport::{
    MissionKeys, OnboardNode, OnboardPublisher, OnboardSubscriber, PortPayload, VehicleScope,
    WirePublisher, WireSubscriber, ZenohMode, ZenohOptions,
};

use crate::Shutdown;

/// The iceoryx2 topic of a node's output: `<node>_<output>` with `-` written as `_`.
pub fn shm_topic(node: &str, output: &str) -> String {
    format!("{}__{}", node.replace('-', "_"), output.replace('-', "_"))
}

/// The Zenoh key of a node's output: `scoutflow/<mission>/node/<node>/<output>`.
pub fn zenoh_key(mission: &str, node: &str, output: &str) -> String {
    format!("scoutflow/{mission}/node/{node}/{output}")
}

/// The Zenoh options of a node process: a client of the launcher's router.
pub fn client_options(graph: &Graph) -> ZenohOptions {
    ZenohOptions {
        mode: ZenohMode::Client,
        listen: Vec::new(),
        connect: vec![graph.network.listen.clone()],
        multicast_scouting: false,
        lease_ms: None,
    }
}

/// Samples an in-memory edge holds before the oldest is dropped (as a Zenoh subscriber does).
pub const MEM_QUEUE: usize = 256;

/// How long a receiver on an in-memory edge polls, yielding its core between polls, before it
/// sleeps on the queue's condition variable: the next message of a loop usually comes within a
/// few microseconds, and a sleeping thread takes tens of microseconds to wake (the polling and
/// the lengths tried: docs/measurements.md, issue 21).
const MEM_SPIN: Duration = Duration::from_micros(200);

/// One in-memory edge: a bounded queue (drop oldest), a condition variable and how many
/// receivers sleep on it.
struct MemQueue<T> {
    items: Mutex<VecDeque<T>>,
    ready: Condvar,
    /// Receivers asleep on `ready`, counted under the lock: a send wakes only when one is (a
    /// notification is a system call each time, and on a process group's one thread nobody
    /// ever sleeps on a queue).
    sleepers: AtomicUsize,
}

impl<T> MemQueue<T> {
    fn push(&self, v: T) {
        let mut q = self.items.lock().unwrap_or_else(|p| p.into_inner());
        if q.len() >= MEM_QUEUE {
            q.pop_front();
        }
        q.push_back(v);
        drop(q);
        // A receiver that found the queue empty counted itself before it released the lock
        // this send took afterwards, so the count is seen here.
        if self.sleepers.load(Ordering::SeqCst) > 0 {
            self.ready.notify_one();
        }
    }

    fn try_pop(&self) -> Option<T> {
        self.items
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .pop_front()
    }

    fn pop_timeout(&self, timeout: Duration) -> Option<T> {
        if timeout.is_zero() {
            return self.try_pop();
        }
        let start = Instant::now();
        let spin = MEM_SPIN.min(timeout);
        while start.elapsed() < spin {
            if let Some(v) = self.try_pop() {
                return Some(v);
            }
            // Yield, not spin: on a machine with fewer cores than threads the sender may need
            // this core.
            std::thread::yield_now();
        }
        let deadline = start + timeout;
        let mut q = self.items.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some(v) = q.pop_front() {
                return Some(v);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            self.sleepers.fetch_add(1, Ordering::SeqCst);
            q = self
                .ready
                .wait_timeout(q, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
            self.sleepers.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// The in-memory edges of one process group: one queue per edge, made by whichever of its two
/// ends asks first.
#[derive(Default)]
pub struct MemBus {
    queues: Mutex<HashMap<String, Arc<dyn Any + Send + Sync>>>,
}

impl std::fmt::Debug for MemBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MemBus").finish_non_exhaustive()
    }
}

impl MemBus {
    fn queue<T: Send + 'static>(&self, key: &str) -> anyhow::Result<Arc<MemQueue<T>>> {
        let mut map = self.queues.lock().unwrap_or_else(|p| p.into_inner());
        let any = map
            .entry(key.to_string())
            .or_insert_with(|| {
                Arc::new(MemQueue::<T> {
                    items: Mutex::new(VecDeque::new()),
                    ready: Condvar::new(),
                    sleepers: AtomicUsize::new(0),
                })
            })
            .clone();
        any.downcast::<MemQueue<T>>()
            .map_err(|_| anyhow!("in-memory edge {key}: the two ends disagree on its type"))
    }
}

fn mem_key(from: &str, output: &str, to: &str, input: &str) -> String {
    format!("{from}/{output}->{to}.{input}")
}

/// The transports of one node process: its iceoryx2 node (when it has an on-board edge), its
/// Zenoh session (when it has an off-board edge or needs the network for itself) and its process
/// group's in-memory edges.
pub struct NodeIo {
    graph: Arc<Graph>,
    node: Node,
    vehicle: Option<u32>,
    onboard: Option<OnboardNode>,
    session: Option<zenoh::Session>,
    bus: Option<Arc<MemBus>>,
}

impl std::fmt::Debug for NodeIo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeIo")
            .field("node", &self.node.id)
            .field("vehicle", &self.vehicle)
            .field("onboard", &self.onboard.is_some())
            .field("zenoh", &self.session.is_some())
            .finish()
    }
}

impl NodeIo {
    /// Opens the transports node `node_id` needs; `zenoh_always` opens a Zenoh session even
    /// without an off-board edge (for liveliness tokens and queryables).
    pub fn open(graph: Arc<Graph>, node_id: &str, zenoh_always: bool) -> anyhow::Result<Self> {
        Self::open_in(graph, node_id, zenoh_always, None)
    }

    /// [`Self::open`] for a node of a process group, whose in-memory edges are on `bus`.
    pub fn open_in(
        graph: Arc<Graph>,
        node_id: &str,
        zenoh_always: bool,
        bus: Option<Arc<MemBus>>,
    ) -> anyhow::Result<Self> {
        let node = graph
            .node(node_id)
            .cloned()
            .ok_or_else(|| anyhow!("the graph has no node {node_id:?}"))?;
        let vehicle = graph.machine_of(node_id).and_then(|m| m.vehicle);
        let edges: Vec<_> = graph
            .edges()
            .into_iter()
            .filter(|e| e.from_node == node_id || e.to_node == node_id)
            .collect();
        let needs_shm = edges
            .iter()
            .any(|e| matches!(e.transport, Transport::SharedMemory { .. }));
        let needs_zenoh = zenoh_always || edges.iter().any(|e| e.transport == Transport::Zenoh);
        let onboard = if needs_shm {
            let scope = VehicleScope::new(&graph.mission, vehicle.unwrap_or(0))?;
            Some(OnboardNode::create(&scope, &node_id.replace('-', "_"))?)
        } else {
            None
        };
        let session = if needs_zenoh {
            Some(
                client_options(&graph)
                    .open()
                    .with_context(|| format!("joining Zenoh at {}", graph.network.listen))?,
            )
        } else {
            None
        };
        let bus = if edges.iter().any(|e| e.transport == Transport::InProcess) {
            Some(bus.ok_or_else(|| {
                anyhow!(
                    "node {node_id} is in group {:?}: run its group's process",
                    node.group
                )
            })?)
        } else {
            None
        };
        Ok(Self {
            graph,
            node,
            vehicle,
            onboard,
            session,
            bus,
        })
    }

    fn bus(&self) -> anyhow::Result<&MemBus> {
        self.bus
            .as_deref()
            .ok_or_else(|| anyhow!("node {} has no in-memory edges", self.node.id))
    }

    /// The graph.
    pub fn graph(&self) -> &Arc<Graph> {
        &self.graph
    }

    /// This node.
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// The vehicle this node belongs to, if its machine is a vehicle.
    pub fn vehicle(&self) -> Option<u32> {
        self.vehicle
    }

    /// The Zenoh session, if this node has one.
    pub fn session(&self) -> Option<&zenoh::Session> {
        self.session.as_ref()
    }

    /// The mission's Zenoh keys.
    pub fn keys(&self) -> anyhow::Result<MissionKeys> {
        Ok(MissionKeys::new(&self.graph.mission)?)
    }

    fn zenoh(&self) -> anyhow::Result<&zenoh::Session> {
        self.session
            .as_ref()
            .ok_or_else(|| anyhow!("node {} has no Zenoh session", self.node.id))
    }

    fn shm(&self) -> anyhow::Result<&OnboardNode> {
        self.onboard
            .as_ref()
            .ok_or_else(|| anyhow!("node {} has no iceoryx2 node", self.node.id))
    }

    /// The input `name`, connected to the output that feeds it.
    pub fn input<T: PortPayload>(&self, name: &str) -> anyhow::Result<Input<T>> {
        let edge = self
            .graph
            .edge_into(&self.node.id, name)
            .ok_or_else(|| anyhow!("node {} has no input {name:?} in the graph", self.node.id))?;
        let port = match edge.transport {
            Transport::SharedMemory { .. } => InputPort::Shm(Box::new(
                self.shm()?
                    .subscriber_on::<T>(&shm_topic(&edge.from_node, &edge.output))?,
            )),
            Transport::Zenoh => {
                let key = zenoh_key(&self.graph.mission, &edge.from_node, &edge.output);
                InputPort::Net(WireSubscriber::declare(self.zenoh()?, &key)?, key)
            }
            Transport::InProcess => InputPort::Mem(self.bus()?.queue::<T>(&mem_key(
                &edge.from_node,
                &edge.output,
                &edge.to_node,
                &edge.input,
            ))?),
        };
        Ok(Input {
            name: name.to_string(),
            port,
            bad: 0,
        })
    }

    /// The output `name`, published to every consumer the graph gives it.
    pub fn output<T: PortPayload>(&self, name: &str) -> anyhow::Result<Output<T>> {
        let edges = self.graph.edges_from(&self.node.id, name);
        let shm_consumers = edges
            .iter()
            .filter(|e| matches!(e.transport, Transport::SharedMemory { .. }))
            .count();
        let mut mem = Vec::new();
        for e in edges.iter().filter(|e| e.transport == Transport::InProcess) {
            mem.push(self.bus()?.queue::<T>(&mem_key(
                &e.from_node,
                &e.output,
                &e.to_node,
                &e.input,
            ))?);
        }
        let net_consumers = edges
            .iter()
            .filter(|e| e.transport == Transport::Zenoh)
            .count();
        let shm = if shm_consumers > 0 {
            Some(
                self.shm()?
                    .publisher_on::<T>(&shm_topic(&self.node.id, name))?,
            )
        } else {
            None
        };
        let net = if net_consumers > 0 {
            let key = zenoh_key(&self.graph.mission, &self.node.id, name);
            // Its sends are logged by the output itself, once for every transport.
            Some(WirePublisher::declare(self.zenoh()?, &key)?.unhooked())
        } else {
            None
        };
        Ok(Output {
            name: name.to_string(),
            shm,
            net,
            mem,
            shm_consumers,
            log_topic: crate::sendlog::enabled().then(|| format!("/{}/{name}", self.node.id)),
        })
    }
}

enum InputPort<T: PortPayload> {
    Shm(Box<OnboardSubscriber<T>>),
    Net(WireSubscriber<T::Wire>, String),
    Mem(Arc<MemQueue<T>>),
}

/// One input of a node.
pub struct Input<T: PortPayload> {
    name: String,
    port: InputPort<T>,
    bad: u64,
}

impl<T: PortPayload> std::fmt::Debug for Input<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Input").field("name", &self.name).finish()
    }
}

impl<T: PortPayload> Input<T> {
    /// The next sample, waiting at most `timeout`. Frames that fail to decode (Zenoh) or whose
    /// off-board form fails its checks are dropped, counted and logged.
    pub fn recv_timeout(&mut self, timeout: Duration) -> anyhow::Result<Option<T>> {
        match &self.port {
            InputPort::Mem(q) => Ok(q.pop_timeout(timeout)),
            InputPort::Shm(sub) => Ok(sub.recv_timeout(timeout)?),
            InputPort::Net(sub, key) => {
                let before = sub.drops().total();
                let got = sub.recv_timeout(timeout)?;
                let after = sub.drops().total();
                if after > before {
                    tracing::warn!(
                        "dropped {} bad frame(s) on {key} ({} so far): {:?}",
                        after - before,
                        after + self.bad,
                        sub.drops()
                    );
                }
                match got {
                    None => Ok(None),
                    Some((_, wire)) => match T::from_wire(wire) {
                        Ok(v) => Ok(Some(v)),
                        Err(e) => {
                            self.bad += 1;
                            tracing::warn!(
                                "dropped a frame on {key} that fails its checks ({e}); {} so far",
                                after + self.bad
                            );
                            Ok(None)
                        }
                    },
                }
            }
        }
    }

    /// The next sample for which `accept` holds, waiting until `deadline`; other samples are
    /// skipped. `Ok(None)` at the deadline or on shutdown.
    pub fn recv_until(
        &mut self,
        deadline: Instant,
        shutdown: &Shutdown,
        mut accept: impl FnMut(&T) -> bool,
    ) -> anyhow::Result<Option<T>> {
        loop {
            if shutdown.requested() {
                return Ok(None);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            if let Some(v) = self.recv_timeout(left.min(Duration::from_millis(100)))?
                && accept(&v)
            {
                return Ok(Some(v));
            }
        }
    }

    /// Frames dropped so far (off-board inputs only).
    pub fn dropped(&self) -> u64 {
        match &self.port {
            InputPort::Shm(_) | InputPort::Mem(_) => self.bad,
            InputPort::Net(sub, _) => sub.drops().total() + self.bad,
        }
    }

    /// The input's name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// One output of a node: an iceoryx2 publisher for consumers on the same vehicle, a Zenoh
/// publisher for the others.
pub struct Output<T: PortPayload> {
    name: String,
    shm: Option<OnboardPublisher<T>>,
    net: Option<WirePublisher<T::Wire>>,
    mem: Vec<Arc<MemQueue<T>>>,
    shm_consumers: usize,
    /// `launch --record`: the topic under which each send is logged ([`crate::sendlog`]).
    log_topic: Option<String>,
}

impl<T: PortPayload> std::fmt::Debug for Output<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Output").field("name", &self.name).finish()
    }
}

impl<T: PortPayload> Output<T> {
    /// Sends one sample to every consumer.
    pub fn send(&self, value: &T) -> anyhow::Result<()> {
        if let Some(topic) = &self.log_topic
            && let Ok(frame) = scoutflow_transport::wire::encode(&value.to_wire())
        {
            crate::sendlog::log(topic, frame);
        }
        for q in &self.mem {
            q.push(*value);
        }
        if let Some(p) = &self.shm {
            p.send(*value)?;
        }
        if let Some(p) = &self.net {
            p.send(&value.to_wire())?;
        }
        Ok(())
    }

    /// Whether every consumer the graph names is connected (iceoryx2: subscribers present;
    /// Zenoh: a matching subscriber).
    pub fn connected(&self) -> anyhow::Result<bool> {
        let shm = self
            .shm
            .as_ref()
            .is_none_or(|p| p.subscribers() >= self.shm_consumers);
        let net = match &self.net {
            Some(p) => p.has_subscribers()?,
            None => true,
        };
        Ok(shm && net)
    }

    /// The output's name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Waits until every output in `outputs` is connected (see [`Output::connected`]); fails after
/// `timeout` naming the outputs still unconnected.
pub fn wait_connected(
    node: &str,
    outputs: &[(&str, &dyn Fn() -> anyhow::Result<bool>)],
    timeout: Duration,
    shutdown: &Shutdown,
) -> anyhow::Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let mut missing = Vec::new();
        for (name, connected) in outputs {
            if !connected()? {
                missing.push(*name);
            }
        }
        if missing.is_empty() {
            return Ok(());
        }
        if shutdown.requested() {
            bail!("node {node}: shut down before its outputs connected");
        }
        if Instant::now() >= deadline {
            bail!(
                "node {node}: no consumer connected to output(s) {} within {:.0} s",
                missing.join(", "),
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
