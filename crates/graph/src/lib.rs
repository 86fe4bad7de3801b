//! Scoutflow's dataflow graph file, `dataflow.yaml`: its format, its validation and the
//! transport of each edge.
//!
//! Scoutflow runs the paper's modules as dataflow operators, one process per node. The graph
//! file, modelled on dora-rs's, says which nodes run, on which machine, and which output of which
//! node feeds each input. `scoutflow launch dataflow.yaml` reads it with [`load_graph`]; the
//! node processes read the same [`Graph`] to find their ports. The JSON schema
//! `crates/graph/dataflow.schema.json` describes the same format for editors and CI.
//!
//! # Format (version 1)
//!
//! ```yaml
//! version: 1
//! mission: demo                 # [A-Za-z0-9_-], 1-32 chars: names Zenoh keys, shm files
//! clock: {mode: lockstep, source: simulator, dt_s: 0.05}
//! world:
//!   map: maps/case3-four-rooms.yaml   # relative to the graph file's folder
//!   # optional: start (0), model (iris), pose (clean), seed (0), time_limit_s (1800),
//!   #           threshold (0.5), view_radius_m (1.0)
//! network: {listen: tcp/127.0.0.1:7447}
//! machines:
//!   - {id: ground, role: ground}
//!   - {id: uav0, role: vehicle, vehicle: 0}
//! nodes:
//!   - id: simulator
//!     crate: scoutflow-simulator  # or `path: ./bin/x` plus `interface: simulator`
//!     machine: uav0
//!     inputs: {command: low-level-control/command, status: map-manager/status}
//!     outputs: [pose]
//!     # optional: restart (never | on-failure | always), max_restarts (3), config ({})
//! ```
//!
//! Every node runs one [`Operator`]; its ports (name, [`MsgType`], [`InputRole`]), the machine
//! role it needs and its `config` fields are a static table here ([`Operator::inputs`],
//! [`Operator::outputs`]). Every input of an operator is required.
//!
//! # Validation
//!
//! Everything is checked before anything starts, and every problem is reported, each as
//! `FILE:LINE: MESSAGE` ([`GraphError`]): YAML syntax, types and unknown fields (from serde),
//! then the rules: the version, names, ranges, the map (it must load, with at most
//! [`MAX_ROOMS`] rooms, and have the start pose named), the listen endpoint, machines and their
//! roles, node programs (a known crate, or an executable `path` with an `interface`), placement
//! of operators on machines, every input's source (`node/output`, listed, of the right type),
//! each operator's config (known fields, existing files), and the clock: `clock.source` is a
//! simulator node and every loop of trigger inputs passes through it.
//!
//! # Transports
//!
//! An edge goes over iceoryx2 shared memory ([`Transport::SharedMemory`]) if and only if both
//! nodes run on the same machine, that machine is a vehicle, and the message type has a
//! shared-memory form ([`MsgType::shared_memory`]); every other edge goes over Zenoh
//! ([`Transport::Zenoh`]). [`Graph::edges`] lists every edge with its transport.
//!
//! ```
//! use std::path::Path;
//! use scoutflow_graph::{Overrides, Transport, load_graph};
//!
//! let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../dataflow.yaml");
//! let graph = load_graph(&path, &Overrides::default()).unwrap();
//! let pose = graph.edge_into("map-manager", "pose").unwrap();
//! assert_eq!(pose.transport, Transport::SharedMemory { vehicle: 0 });
//! let plan = graph.edge_into("map-manager", "plan").unwrap();
//! assert_eq!(plan.transport, Transport::Zenoh);
//! ```

mod error;
mod fleet;
mod lines;
mod load;
mod mermaid;
mod model;
mod operator;
mod raw;
mod validate;

pub use error::{GraphError, GraphProblem, ParseNameError};
pub use fleet::{EVERY, MAX_FLEET, TEMPLATE};
pub use load::{Overrides, load_graph, parse_graph};
pub use mermaid::program_label;
pub use model::{
    Backend, Clock, ClockMode, Edge, Graph, Input, MODELS, Machine, MachineRole, MavlinkAnchor,
    Network, Node, NodeConfig, PoseKind, Program, RestartPolicy, Transport, WorldSpec,
};
pub use operator::{InputRole, MsgType, Operator, Placement, PortSpec};
pub use validate::config::{BACKENDS, MAVLINK_GRAPH_KEYS, PLANNERS, mavlink_keys};
pub use validate::{FORMAT_VERSION, MAX_ID_LEN, MAX_MISSION_LEN, MAX_ROOMS};
