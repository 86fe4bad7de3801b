//! The validated graph and the questions it answers (nodes, machines, edges and transports).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::error::ParseNameError;
use crate::operator::{MsgType, Operator};

/// Implements `name()`, `ALL`, `Display` and `FromStr` for a field-less enum of file values.
macro_rules! named_enum {
    ($ty:ident, $kind:literal, [$($variant:ident => $name:literal),+ $(,)?]) => {
        impl $ty {
            /// Every value, in the order the format lists them.
            pub const ALL: [$ty; [$($name),+].len()] = [$($ty::$variant),+];

            /// The name written in `dataflow.yaml`.
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $ty {
            type Err = ParseNameError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $ty::ALL
                    .into_iter()
                    .find(|v| v.name() == s)
                    .ok_or_else(|| ParseNameError::new($kind, s, $ty::ALL.map($ty::name)))
            }
        }
    };
}

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ClockMode {
    /// The simulator advances one tick when every node has answered the previous one: the
    /// launched graph then reproduces the in-process runner.
    #[default]
    Lockstep,
    /// The simulator advances one tick every `dt_s` of wall-clock time.
    Realtime,
}
named_enum!(ClockMode, "clock mode", [Lockstep => "lockstep", Realtime => "realtime"]);

/// Whether the map manager sees the true pose or a noisy estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PoseKind {
    /// The true pose.
    #[default]
    Clean,
    /// The true pose plus the simulator's seeded noise.
    Noisy,
}
named_enum!(PoseKind, "pose kind", [Clean => "clean", Noisy => "noisy"]);

/// What a machine is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MachineRole {
    /// A ground computer: the ground station, possibly the global planner.
    Ground,
    /// One vehicle's on-board computer, with its own shared-memory domain.
    Vehicle,
}
named_enum!(MachineRole, "machine role", [Ground => "ground", Vehicle => "vehicle"]);

/// What the launcher does when a node's process ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RestartPolicy {
    /// Never restart it: the mission fails.
    #[default]
    Never,
    /// Restart it when it exits with a failure, at most `max_restarts` times.
    OnFailure,
    /// Restart it whenever it exits, at most `max_restarts` times.
    Always,
}
named_enum!(RestartPolicy, "restart policy", [
    Never => "never",
    OnFailure => "on-failure",
    Always => "always",
]);

/// The clock that drives the graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Clock {
    /// Lockstep or realtime.
    pub mode: ClockMode,
    /// The id of the node that drives the clock (a simulator node).
    pub source: String,
    /// One tick, seconds; in (0, 1].
    pub dt_s: f64,
}

/// The simulated world the mission flies in.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldSpec {
    /// The map file, resolved: the graph's `world.map` joined to the graph's folder, or the
    /// override as given (relative to the current directory).
    pub map: PathBuf,
    /// Index into the map's start poses.
    pub start: usize,
    /// The vehicle model: `basic`, `approximate` or `iris`.
    pub model: String,
    /// Clean or noisy pose for the map manager.
    pub pose: PoseKind,
    /// The seed of the simulator's random numbers.
    pub seed: u64,
    /// The mission's time limit, simulated seconds; > 0.
    pub time_limit_s: f64,
    /// The search threshold: the fraction of a room's explorable cells that counts as searched;
    /// in (0, 1].
    pub threshold: f64,
    /// The radius within which a cell counts as explored, metres; > 0.
    pub view_radius_m: f64,
}

/// The vehicle models a graph may name in `world.model`.
pub const MODELS: [&str; 3] = ["basic", "approximate", "iris"];

/// The network the nodes talk over when they are not on one vehicle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Network {
    /// The Zenoh endpoint the launcher's router listens on, `tcp/HOST:PORT` or `udp/HOST:PORT`.
    pub listen: String,
}

/// A machine nodes are placed on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Machine {
    /// Its id, unique in the graph.
    pub id: String,
    /// Ground or vehicle.
    pub role: MachineRole,
    /// The vehicle number, for a vehicle machine (unique); `None` for the ground.
    pub vehicle: Option<u32>,
}

/// What program a node's process runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Program {
    /// The built-in binary of the operator's crate (`crate:` in the file).
    BuiltIn,
    /// An executable of the user's (`path:`), resolved against the graph's folder; it speaks
    /// the operator's ports (`interface:`).
    External(PathBuf),
}

/// The per-operator configuration of a node, validated; paths are resolved against the graph's
/// folder.
#[derive(Debug, Clone, PartialEq)]
pub enum NodeConfig {
    /// Simulator.
    Simulator {
        /// Where a JSONL trace is written, if anywhere.
        trace: Option<PathBuf>,
    },
    /// Map manager: no configuration.
    MapManager,
    /// Global planner.
    GlobalPlanner {
        /// `exact`, `greedy` or `policy`.
        planner: String,
        /// The ONNX policy, present exactly when `planner` is `policy`.
        policy: Option<PathBuf>,
    },
    /// Local planner; both empty means the scripted planner.
    LocalPlanner {
        /// Search policies (ONNX), one per room kind they were trained for.
        search_policies: Vec<PathBuf>,
        /// The transit policy (ONNX), if any.
        transit_policy: Option<PathBuf>,
        /// Collision prevention between the policies and low-level control
        /// (`scoutflow_local_planner::guard`, default tuning); off by default.
        guard: bool,
    },
    /// Low-level control.
    LowLevelControl {
        /// The failsafe's setpoint timeout, seconds; `None` for the operator's default.
        setpoint_timeout_s: Option<f64>,
        /// The vehicle backend it commands.
        backend: Backend,
    },
    /// Ground station.
    GroundStation {
        /// How often progress is printed, seconds.
        print_every_s: f64,
    },
    /// Fleet simulator.
    FleetSimulator {
        /// Where the swarm's JSONL trace is written, if anywhere.
        trace: Option<PathBuf>,
    },
    /// Swarm vehicle: no configuration (the scripted local planner).
    SwarmVehicle,
}

/// What a vehicle's low-level control commands: the simulated Iris of the graph's simulator
/// node, or a PX4 autopilot over MAVLink. With MAVLink the vehicle's simulator node talks to the
/// autopilot instead of simulating (pose from LOCAL_POSITION_NED and ATTITUDE, commands out as
/// body-frame velocity setpoints), so nothing else in the graph changes.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Backend {
    /// The simulator node's Iris model (the default).
    #[default]
    Simulator,
    /// A MAVLink 2 autopilot (PX4, OFFBOARD mode).
    Mavlink {
        /// Where the autopilot is: `udpin:HOST:PORT`, `udpout:HOST:PORT` or
        /// `serial:DEVICE:BAUD`.
        address: String,
        /// Where the autopilot's local frame sits in the map.
        anchor: MavlinkAnchor,
        /// The rest of `config.mavlink`: the link's protocol, height, take-over and take-off
        /// settings (checked with `LinkConfig::check`). Its `anchor` and `limits` are not read
        /// from the graph: the anchor is the field above, the limits are the mission's.
        link: Box<scoutflow_mavlink::LinkConfig>,
    },
}

/// `config.mavlink.anchor`: where the autopilot's local frame sits in the map.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum MavlinkAnchor {
    /// `start` (the default): the autopilot's first pose is the mission's start pose.
    #[default]
    Start,
    /// `identity` (`LocalFrameAt` the origin), or a mapping `local_frame_at: {x_m, y_m,
    /// yaw_rad}` / `first_pose: {x_m, y_m, yaw_rad}`.
    Fixed(scoutflow_mavlink::WorldAnchor),
}

/// One input of a node: which output of which node feeds it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Input {
    /// The input's name (a port of the node's operator).
    pub name: String,
    /// The node the messages come from.
    pub node: String,
    /// That node's output.
    pub output: String,
    /// The line of the input in the graph file.
    pub line: usize,
}

/// A node: one process running one operator.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Its id, unique in the graph.
    pub id: String,
    /// The operator it runs.
    pub operator: Operator,
    /// The built-in binary or an external executable.
    pub program: Program,
    /// The id of the machine it runs on.
    pub machine: String,
    /// Its inputs, in file order; every input of the operator is present once.
    pub inputs: Vec<Input>,
    /// The outputs it publishes, in file order.
    pub outputs: Vec<String>,
    /// The process group it shares a process with (`group:`), if any: the nodes of one group
    /// run in one process on one machine (its step machines on one thread), and the edges
    /// between them are in memory.
    pub group: Option<String>,
    /// What to do when its process ends.
    pub restart: RestartPolicy,
    /// How many restarts are allowed.
    pub max_restarts: u32,
    /// Its operator's configuration.
    pub config: NodeConfig,
    /// The line of the node (its `- id:` line) in the graph file.
    pub line: usize,
}

/// How an edge's messages travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Transport {
    /// iceoryx2 shared memory in the domain of this vehicle.
    SharedMemory {
        /// The vehicle number of the machine both nodes run on.
        vehicle: u32,
    },
    /// Zenoh through the launcher's router.
    Zenoh,
    /// In memory: both nodes run in one process (the same `group:`).
    InProcess,
}

/// One edge of the graph: an output of one node feeding an input of another.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Edge {
    /// The publishing node.
    pub from_node: String,
    /// Its output.
    pub output: String,
    /// The receiving node.
    pub to_node: String,
    /// Its input.
    pub input: String,
    /// The message type on the edge.
    pub ty: MsgType,
    /// How it travels (see the crate docs for the rule).
    pub transport: Transport,
}

/// A validated dataflow graph: every rule of the format holds, the map is loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    /// The graph file, as given.
    pub path: PathBuf,
    /// The folder relative paths in the file are resolved against (the file's parent; `.` for a
    /// bare file name).
    pub dir: PathBuf,
    /// The mission name: names Zenoh keys and shared-memory files.
    pub mission: String,
    /// The clock.
    pub clock: Clock,
    /// The world.
    pub world: WorldSpec,
    /// The network.
    pub network: Network,
    /// The vehicles a fleet graph replicates its template for (`fleet.vehicles`, or the
    /// override); `None` for a graph without a `fleet:` section.
    pub fleet: Option<u32>,
    /// The machines, in file order (a template's replicas in vehicle order at its place).
    pub machines: Vec<Machine>,
    /// The nodes, in file order.
    pub nodes: Vec<Node>,
    /// The loaded map of `world.map`.
    pub map: scoutflow_map::Map,
}

impl Graph {
    /// The node with this id.
    pub fn node(&self, id: &str) -> Option<&Node> {
        self.nodes.iter().find(|n| n.id == id)
    }

    /// The machine with this id.
    pub fn machine(&self, id: &str) -> Option<&Machine> {
        self.machines.iter().find(|m| m.id == id)
    }

    /// The machine the node `node_id` runs on.
    pub fn machine_of(&self, node_id: &str) -> Option<&Machine> {
        self.node(node_id).and_then(|n| self.machine(&n.machine))
    }

    /// The nodes placed on machine `machine_id`, in file order.
    pub fn nodes_on(&self, machine_id: &str) -> Vec<&Node> {
        self.nodes
            .iter()
            .filter(|n| n.machine == machine_id)
            .collect()
    }

    /// How messages from node `from` to node `to` of type `ty` travel: in memory iff both are
    /// in one process group; else shared memory iff both run on the same machine, that machine
    /// is a vehicle and the type has a shared-memory form; Zenoh otherwise (also when a node is
    /// unknown).
    pub fn transport(&self, from: &str, to: &str, ty: MsgType) -> Transport {
        if let (Some(a), Some(b)) = (self.node(from), self.node(to))
            && a.group.is_some()
            && a.group == b.group
        {
            return Transport::InProcess;
        }
        match (self.machine_of(from), self.machine_of(to)) {
            (Some(a), Some(b)) if a.id == b.id && ty.shared_memory() => match a.vehicle {
                Some(vehicle) if a.role == MachineRole::Vehicle => {
                    Transport::SharedMemory { vehicle }
                }
                _ => Transport::Zenoh,
            },
            _ => Transport::Zenoh,
        }
    }

    fn edge_of(&self, node: &Node, input: &Input) -> Edge {
        let ty = node
            .operator
            .input(&input.name)
            .map_or(MsgType::Pose, |p| p.ty);
        Edge {
            from_node: input.node.clone(),
            output: input.output.clone(),
            to_node: node.id.clone(),
            input: input.name.clone(),
            ty,
            transport: self.transport(&input.node, &node.id, ty),
        }
    }

    /// Every edge, in node order then input order.
    pub fn edges(&self) -> Vec<Edge> {
        self.nodes
            .iter()
            .flat_map(|n| n.inputs.iter().map(move |i| self.edge_of(n, i)))
            .collect()
    }

    /// Every edge into input `input` of node `node_id` (many for an input that takes every
    /// vehicle's output), in source order.
    pub fn edges_into(&self, node_id: &str, input: &str) -> Vec<Edge> {
        self.node(node_id)
            .map(|node| {
                node.inputs
                    .iter()
                    .filter(|i| i.name == input)
                    .map(|i| self.edge_of(node, i))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The process groups (`group:`), in file order of their first node, each with its nodes.
    pub fn groups(&self) -> Vec<(String, Vec<&Node>)> {
        let mut out: Vec<(String, Vec<&Node>)> = Vec::new();
        for n in &self.nodes {
            if let Some(g) = &n.group {
                match out.iter_mut().find(|(name, _)| name == g) {
                    Some((_, v)) => v.push(n),
                    None => out.push((g.clone(), vec![n])),
                }
            }
        }
        out
    }

    /// The nodes running `op`, in file order.
    pub fn nodes_of(&self, op: Operator) -> Vec<&Node> {
        self.nodes.iter().filter(|n| n.operator == op).collect()
    }

    /// The edge into input `input` of node `node_id` (the first, for an input with many).
    pub fn edge_into(&self, node_id: &str, input: &str) -> Option<Edge> {
        let node = self.node(node_id)?;
        let i = node.inputs.iter().find(|i| i.name == input)?;
        Some(self.edge_of(node, i))
    }

    /// The edges out of output `output` of node `node_id`, in [`Graph::edges`] order.
    pub fn edges_from(&self, node_id: &str, output: &str) -> Vec<Edge> {
        self.edges()
            .into_iter()
            .filter(|e| e.from_node == node_id && e.output == output)
            .collect()
    }

    /// The vehicle numbers of the graph's vehicle machines, ascending.
    pub fn vehicles(&self) -> Vec<u32> {
        let mut v: Vec<u32> = self.machines.iter().filter_map(|m| m.vehicle).collect();
        v.sort_unstable();
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_enums_round_trip() {
        for m in ClockMode::ALL {
            assert_eq!(m.to_string().parse::<ClockMode>(), Ok(m));
        }
        for p in PoseKind::ALL {
            assert_eq!(p.to_string().parse::<PoseKind>(), Ok(p));
        }
        for r in RestartPolicy::ALL {
            assert_eq!(r.name().parse::<RestartPolicy>(), Ok(r));
        }
        assert_eq!("on-failure".parse(), Ok(RestartPolicy::OnFailure));
        assert_eq!("realtime".parse(), Ok(ClockMode::Realtime));
        assert_eq!("noisy".parse(), Ok(PoseKind::Noisy));
        let e = "Lockstep".parse::<ClockMode>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown clock mode \"Lockstep\" (known: lockstep, realtime)"
        );
    }
}
