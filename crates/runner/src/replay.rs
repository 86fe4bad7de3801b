//! Replay: every operator of a recorded one-vehicle mission, fed its recorded inputs again,
//! its outputs compared with the recorded ones (`scoutflow replay`).
//!
//! A recording (`scoutflow run --record`) holds each edge's messages tick by tick
//! ([`message`] makes them, the same functions for the recorder and for the comparison). A replay
//! builds fresh operators from the recorded settings and, tick by tick, gives each one what it
//! received in the recording, open loop: the simulator the recorded commands, the map manager
//! the recorded poses and plans, the global planner the recorded questions, the local planner
//! the recorded observations, low-level control the recorded setpoints. Each output is compared
//! field by field, bit for bit, with the recorded one; a node's first difference (tick, edge,
//! field, both values) ends that node's replay, since its state has left the recording's.
//! With nothing replaced every node reproduces the recording exactly: the operators are
//! deterministic and the recording's numbers are exact (f64 written shortest and read back
//! exactly; the f32 observations written as the f64 they widen to).

use scoutflow_global_planner::GlobalPlanner;
use scoutflow_local_planner::LocalPlanner;
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::RoomKind;
use scoutflow_map_manager::LocalObservation;
use scoutflow_msg::{BodyVelocity, GlobalObservation, Pose2, SEARCH_OBS_LEN, TRANSIT_OBS_LEN};
use scoutflow_simulator::{SimConfig, Simulator};
use scoutflow_world::{Exploration, World};
use serde_json::{Value, json};

use crate::mission::{MissionConfig, RunnerError, local_input};
use crate::parts::{MapSide, MapSideError, MissionSetup};

/// The recorded edges' topics.
pub mod topic {
    /// Simulator -> map manager: pose estimate and measured velocity.
    pub const POSE: &str = "/uav0/pose";
    /// The simulator's true pose (`foxglove.PoseInFrame`).
    pub const TRUTH: &str = "/uav0/truth";
    /// Map manager -> global planner: the question.
    pub const GLOBAL: &str = "/uav0/global";
    /// Global planner -> map manager: the answer.
    pub const PLAN: &str = "/uav0/plan";
    /// Map manager -> local planner.
    pub const OBSERVATION: &str = "/uav0/observation";
    /// Local planner -> low-level control.
    pub const SETPOINT: &str = "/uav0/setpoint";
    /// Low-level control -> simulator, with the map manager's room and mode.
    pub const COMMAND: &str = "/uav0/command";
    /// Per room, true and believed area, once a simulated second.
    pub const PROGRESS: &str = "/mission/progress";
    /// The believed and true explored cells as a `foxglove.Grid`, once a simulated second.
    pub const EXPLORED: &str = "/uav0/explored";
    /// The observation's hazard rays as a `foxglove.LaserScan`, every second tick.
    pub const HAZARDS: &str = "/uav0/hazards";
}

/// The JSON message of each edge: what the recorder writes and what a replay compares.
pub mod message {
    use super::*;

    /// `/uav0/pose`.
    pub fn pose(k: u64, t: f64, est: &Pose2, vel: &BodyVelocity) -> Value {
        json!({"tick": k, "t": t, "x": est.x_m, "y": est.y_m, "yaw": est.yaw_rad,
            "vx": vel.vx_mps, "vy": vel.vy_mps, "yaw_rate": vel.yaw_rate_radps})
    }

    /// `/uav0/truth`, a `foxglove.PoseInFrame` in frame `map`.
    pub fn truth(t: f64, pose: &Pose2) -> Value {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let half = 0.5 * pose.yaw_rad;
        json!({"timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
            "frame_id": "map",
            "pose": {"position": {"x": pose.x_m, "y": pose.y_m, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos()}}})
    }

    /// `/uav0/global`.
    pub fn global(k: u64, t: f64, obs: &GlobalObservation) -> Value {
        json!({"tick": k, "t": t, "location": obs.location, "searched": obs.searched})
    }

    /// `/uav0/plan` (`room` null: finish).
    pub fn plan(k: u64, t: f64, decision: Option<usize>) -> Value {
        json!({"tick": k, "t": t, "room": decision})
    }

    /// `/uav0/observation`: kind `search-<room kind>`, `transit` or `hover`; the values as the
    /// f64 each f32 widens to, so that they read back exactly.
    pub fn observation(k: u64, t: f64, local: &LocalObservation) -> Value {
        let (kind, values): (String, &[f32]) = match local {
            LocalObservation::Search { kind, obs } => (format!("search-{}", kind.as_str()), obs),
            LocalObservation::Transit { obs } => ("transit".into(), obs),
            LocalObservation::Hover => ("hover".into(), &[]),
        };
        let values: Vec<f64> = values.iter().map(|&v| f64::from(v)).collect();
        json!({"tick": k, "t": t, "kind": kind, "values": values})
    }

    /// `/uav0/setpoint`.
    pub fn setpoint(k: u64, t: f64, sp: &BodyVelocity) -> Value {
        json!({"tick": k, "t": t, "vx": sp.vx_mps, "vy": sp.vy_mps, "yaw_rate": sp.yaw_rate_radps})
    }

    /// `/uav0/command`: low-level control's velocity, the map manager's room and mode.
    pub fn command(k: u64, t: f64, cmd: &BodyVelocity, room: usize, mode: u8) -> Value {
        json!({"tick": k, "t": t, "vx": cmd.vx_mps, "vy": cmd.vy_mps,
            "yaw_rate": cmd.yaw_rate_radps, "room": room, "mode": mode})
    }

    /// `/mission/progress`: per room, the true and the believed area, percent.
    pub fn progress(
        k: u64,
        t: f64,
        world: &World,
        belief: &Exploration,
        truth: &Exploration,
    ) -> Value {
        let rooms: Vec<Value> = (0..world.map().rooms.len())
            .map(|r| {
                let explorable = world.explorable_count(r).max(1) as f64;
                json!({"room": r, "true_pct": 100.0 * truth.area_fraction(r),
                    "belief_pct": 100.0 * belief.explored_count(r) as f64 / explorable})
            })
            .collect();
        json!({"tick": k, "t": t, "rooms": rooms})
    }

    fn stamp(t: f64) -> Value {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
    }

    /// `/uav0/explored`: a `foxglove.Grid` over the building's bounding box, 0.5 m cells, rows
    /// along +y; two uint8 fields per cell, `belief` and `truth`: 0 outside the rooms or not
    /// explorable, 1 unexplored, 2 explored. Data base64 (JSON's encoding of bytes).
    pub fn explored(t: f64, world: &World, belief: &Exploration, truth: &Exploration) -> Value {
        use base64::Engine as _;
        let rooms = &world.map().rooms;
        let (mut x0, mut y0, mut x1, mut y1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for r in rooms {
            x0 = x0.min(r.min[0]);
            y0 = y0.min(r.min[1]);
            x1 = x1.max(r.max[0]);
            y1 = y1.max(r.max[1]);
        }
        let cell = scoutflow_map::CELL_SIZE_M;
        let (cols, rows) = if rooms.is_empty() {
            (0, 0)
        } else {
            (
                ((x1 - x0) / cell).round().max(0.0) as usize,
                ((y1 - y0) / cell).round().max(0.0) as usize,
            )
        };
        let mut data = vec![0u8; 2 * cols * rows];
        for r in 0..rooms.len() {
            for (i, c) in world.cells(r).iter().enumerate() {
                if !c.explorable {
                    continue;
                }
                let col = ((c.center[0] - x0) / cell).floor() as usize;
                let row = ((c.center[1] - y0) / cell).floor() as usize;
                if col < cols && row < rows {
                    let at = 2 * (row * cols + col);
                    data[at] = 1 + u8::from(belief.is_explored(r, i));
                    data[at + 1] = 1 + u8::from(truth.is_explored(r, i));
                }
            }
        }
        json!({"timestamp": stamp(t), "frame_id": "map",
            "pose": {"position": {"x": x0, "y": y0, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "column_count": cols, "cell_size": {"x": cell, "y": cell},
            "row_stride": 2 * cols, "cell_stride": 2,
            "fields": [{"name": "belief", "offset": 0, "type": 1},
                       {"name": "truth", "offset": 1, "type": 1}],
            "data": base64::engine::general_purpose::STANDARD.encode(&data)})
    }

    /// `/uav0/hazards`: the observation's hazard rays (body angles 0, 10, ..., 350 degrees) as
    /// a `foxglove.LaserScan` from the pose estimate, in frame `map`.
    pub fn hazards(t: f64, est: &Pose2, rays: &[f32]) -> Value {
        let half = 0.5 * est.yaw_rad;
        let step = 10f64.to_radians();
        let ranges: Vec<f64> = rays.iter().map(|&r| f64::from(r)).collect();
        json!({"timestamp": stamp(t), "frame_id": "map",
            "pose": {"position": {"x": est.x_m, "y": est.y_m, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos()}},
            "start_angle": 0.0,
            "end_angle": step * (rays.len().max(1) - 1) as f64,
            "ranges": ranges, "intensities": []})
    }
}

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A message is not what its edge carries.
    #[error("tick {tick}, {topic}: {why}")]
    Message {
        /// Its tick.
        tick: u64,
        /// Its edge.
        topic: String,
        /// What is wrong.
        why: String,
    },
    /// The mission cannot be set up again.
    #[error(transparent)]
    Runner(#[from] RunnerError),
}

/// One recorded tick: every edge's message of that tick (raw JSON, checked when used).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordedTick {
    /// The tick.
    pub k: u64,
    /// Simulated time, seconds.
    pub t: f64,
    /// `/uav0/pose`.
    pub pose: Option<Value>,
    /// `/uav0/truth`.
    pub truth: Option<Value>,
    /// `/uav0/global` and `/uav0/plan`, question and answer, in order.
    pub plans: Vec<(Value, Option<Value>)>,
    /// `/uav0/observation`.
    pub observation: Option<Value>,
    /// `/uav0/setpoint`.
    pub setpoint: Option<Value>,
    /// `/uav0/command`.
    pub command: Option<Value>,
}

/// A recorded mission's edges, tick by tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// The ticks, in order.
    pub ticks: Vec<RecordedTick>,
    /// Messages of topics a replay does not use (progress, the grid, the scan), counted.
    pub other: u64,
}

impl Recording {
    /// Adds one message of `topic` at tick `k` (time `t`), in the recording's order.
    pub fn push(&mut self, topic: &str, k: u64, t: f64, msg: Value) -> Result<(), ReplayError> {
        let bad = |why: String| ReplayError::Message {
            tick: k,
            topic: topic.to_string(),
            why,
        };
        if let Some(tick) = msg.get("tick")
            && tick.as_u64() != Some(k)
        {
            return Err(bad(format!("its tick {tick} is not its sequence {k}")));
        }
        if [topic::PROGRESS, topic::EXPLORED, topic::HAZARDS].contains(&topic) {
            self.other += 1;
            return Ok(());
        }
        if let Some(last) = self.ticks.last()
            && last.k > k
        {
            return Err(bad(format!("tick {k} comes after tick {}", last.k)));
        }
        if self.ticks.last().is_none_or(|last| last.k != k) {
            self.ticks.push(RecordedTick {
                k,
                t,
                ..RecordedTick::default()
            });
        }
        let Some(tick) = self.ticks.last_mut() else {
            return Err(bad("no tick".into()));
        };
        let once = |slot: &mut Option<Value>, msg: Value| {
            if slot.is_some() {
                return Err(bad("two messages in one tick".into()));
            }
            *slot = Some(msg);
            Ok(())
        };
        match topic {
            topic::POSE => once(&mut tick.pose, msg),
            topic::TRUTH => once(&mut tick.truth, msg),
            topic::OBSERVATION => once(&mut tick.observation, msg),
            topic::SETPOINT => once(&mut tick.setpoint, msg),
            topic::COMMAND => once(&mut tick.command, msg),
            topic::GLOBAL => {
                tick.plans.push((msg, None));
                Ok(())
            }
            topic::PLAN => match tick.plans.last_mut() {
                Some((_, answer @ None)) => {
                    *answer = Some(msg);
                    Ok(())
                }
                _ => Err(bad("an answer with no question before it".into())),
            },
            other => Err(bad(format!("{other} is not an edge a replay knows"))),
        }
    }

    /// The number of messages a replay reads.
    pub fn messages(&self) -> u64 {
        self.ticks
            .iter()
            .map(|t| {
                [&t.pose, &t.truth, &t.observation, &t.setpoint, &t.command]
                    .iter()
                    .filter(|m| m.is_some())
                    .count() as u64
                    + 2 * t.plans.len() as u64
            })
            .sum()
    }
}

/// The operators a replay runs again, by their graph names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    /// `simulator`: commands in; pose estimate and true pose out.
    Simulator,
    /// `map-manager`: poses and plans in; questions, observations, room and mode out.
    MapManager,
    /// `global-planner`: questions in; plans out.
    GlobalPlanner,
    /// `local-planner`: observations in; setpoints out.
    LocalPlanner,
    /// `low-level-control`: setpoints in; commands out.
    LowLevelControl,
}

impl Node {
    /// Every node, in the order of the loop.
    pub const ALL: [Node; 5] = [
        Node::Simulator,
        Node::MapManager,
        Node::GlobalPlanner,
        Node::LocalPlanner,
        Node::LowLevelControl,
    ];

    /// Its name in the graph.
    pub fn name(self) -> &'static str {
        match self {
            Node::Simulator => "simulator",
            Node::MapManager => "map-manager",
            Node::GlobalPlanner => "global-planner",
            Node::LocalPlanner => "local-planner",
            Node::LowLevelControl => "low-level-control",
        }
    }

    /// The node named `name`.
    pub fn parse(name: &str) -> Result<Node, String> {
        Node::ALL
            .into_iter()
            .find(|n| n.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Node::ALL.iter().map(|n| n.name()).collect();
                format!("{name:?} is not a node; the nodes are {}", names.join(", "))
            })
    }
}

impl std::fmt::Display for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a replayed node's output first differs from the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The tick.
    pub tick: u64,
    /// Simulated time, seconds.
    pub t: f64,
    /// The edge.
    pub edge: &'static str,
    /// The field (`values[12]`, `pose.position.x`), or `message` when one side has none.
    pub field: String,
    /// The recorded value (JSON).
    pub recorded: String,
    /// The replayed value (JSON).
    pub replayed: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "tick {} (t = {:.2} s), {} field {}: recorded {}, replayed {}",
            self.tick, self.t, self.edge, self.field, self.recorded, self.replayed
        )
    }
}

/// One node's replay.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeReport {
    /// The node.
    pub node: Node,
    /// Whether it ran with other settings than the recording's.
    pub replaced: bool,
    /// Recorded messages given to it.
    pub inputs: u64,
    /// Its outputs compared equal (up to the first difference, unless it goes on).
    pub equal: u64,
    /// Its outputs that differ: a node that was not replaced stops at its first; a replaced
    /// local or global planner goes on (it is fed the recording, not its own outputs), so that
    /// this counts how often it departs.
    pub differing: u64,
    /// Its first difference; `None`: every output equal.
    pub first: Option<Difference>,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Recorded ticks replayed.
    pub ticks: u64,
    /// Per node replayed.
    pub nodes: Vec<NodeReport>,
}

impl ReplayReport {
    /// Whether every node that was not replaced reproduced the recording exactly.
    pub fn unreplaced_identical(&self) -> bool {
        self.nodes.iter().all(|n| n.replaced || n.first.is_none())
    }
}

/// The first leaf where `replayed` differs from `recorded` (only `fields` of an object when
/// given), as (field path, recorded, replayed).
fn first_difference(
    recorded: &Value,
    replayed: &Value,
    fields: Option<&[&str]>,
) -> Option<(String, String, String)> {
    fn walk(a: &Value, b: &Value, path: &str) -> Option<(String, String, String)> {
        let leaf = || Some((path.to_string(), a.to_string(), b.to_string()));
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                for (key, va) in x {
                    let p = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    match y.get(key) {
                        Some(vb) => {
                            if let Some(d) = walk(va, vb, &p) {
                                return Some(d);
                            }
                        }
                        None => return Some((p, va.to_string(), "(none)".into())),
                    }
                }
                y.keys()
                    .find(|k| !x.contains_key(*k))
                    .map(|k| (k.clone(), "(none)".into(), y[k].to_string()))
            }
            (Value::Array(x), Value::Array(y)) => {
                for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                    if let Some(d) = walk(va, vb, &format!("{path}[{i}]")) {
                        return Some(d);
                    }
                }
                (x.len() != y.len()).then(|| {
                    (
                        format!("{path} length"),
                        x.len().to_string(),
                        y.len().to_string(),
                    )
                })?;
                leaf()
            }
            (Value::Number(x), Value::Number(y)) => {
                let same = match (x.as_f64(), y.as_f64()) {
                    (Some(p), Some(q)) if x.is_f64() || y.is_f64() => p.to_bits() == q.to_bits(),
                    _ => x == y,
                };
                if same { None } else { leaf() }
            }
            _ => (a != b).then(|| (path.to_string(), a.to_string(), b.to_string())),
        }
    }
    match fields {
        None => walk(recorded, replayed, ""),
        Some(fields) => fields.iter().find_map(|f| {
            let (a, b) = (&recorded[*f], &replayed[*f]);
            walk(a, b, f)
        }),
    }
}

fn field<'a>(msg: &'a Value, name: &str, tick: u64, topic: &str) -> Result<&'a Value, ReplayError> {
    msg.get(name).ok_or_else(|| ReplayError::Message {
        tick,
        topic: topic.into(),
        why: format!("no field {name}"),
    })
}

fn num(msg: &Value, name: &str, tick: u64, topic: &str) -> Result<f64, ReplayError> {
    field(msg, name, tick, topic)?
        .as_f64()
        .ok_or_else(|| ReplayError::Message {
            tick,
            topic: topic.into(),
            why: format!("field {name} is not a number"),
        })
}

fn index(msg: &Value, name: &str, tick: u64, topic: &str) -> Result<usize, ReplayError> {
    field(msg, name, tick, topic)?
        .as_u64()
        .and_then(|v| usize::try_from(v).ok())
        .ok_or_else(|| ReplayError::Message {
            tick,
            topic: topic.into(),
            why: format!("field {name} is not a whole number"),
        })
}

fn velocity(msg: &Value, tick: u64, topic: &str) -> Result<BodyVelocity, ReplayError> {
    Ok(BodyVelocity::new(
        num(msg, "vx", tick, topic)?,
        num(msg, "vy", tick, topic)?,
        num(msg, "yaw_rate", tick, topic)?,
    ))
}

/// The global planner's question as recorded.
pub fn decode_global(msg: &Value, tick: u64) -> Result<GlobalObservation, ReplayError> {
    let searched = field(msg, "searched", tick, topic::GLOBAL)?
        .as_array()
        .and_then(|a| a.iter().map(Value::as_bool).collect::<Option<Vec<bool>>>())
        .ok_or_else(|| ReplayError::Message {
            tick,
            topic: topic::GLOBAL.into(),
            why: "field searched is not a list of true and false".into(),
        })?;
    Ok(GlobalObservation {
        location: index(msg, "location", tick, topic::GLOBAL)?,
        searched,
    })
}

/// The global planner's answer as recorded (`None`: finish).
pub fn decode_plan(msg: &Value, tick: u64) -> Result<Option<usize>, ReplayError> {
    match field(msg, "room", tick, topic::PLAN)? {
        Value::Null => Ok(None),
        _ => index(msg, "room", tick, topic::PLAN).map(Some),
    }
}

/// The local planner's observation as recorded.
pub fn decode_observation(msg: &Value, tick: u64) -> Result<LocalObservation, ReplayError> {
    let t = topic::OBSERVATION;
    let bad = |why: String| ReplayError::Message {
        tick,
        topic: t.into(),
        why,
    };
    let kind = field(msg, "kind", tick, t)?
        .as_str()
        .ok_or_else(|| bad("field kind is not a string".into()))?;
    let values: Vec<f32> = field(msg, "values", tick, t)?
        .as_array()
        .and_then(|a| {
            a.iter()
                .map(|v| v.as_f64().map(|x| x as f32))
                .collect::<Option<Vec<f32>>>()
        })
        .ok_or_else(|| bad("field values is not a list of numbers".into()))?;
    let sized = |n: usize| {
        if values.len() == n {
            Ok(())
        } else {
            Err(bad(format!("{kind}: {} values, not {n}", values.len())))
        }
    };
    if kind == "hover" {
        return Ok(LocalObservation::Hover);
    }
    if kind == "transit" {
        sized(TRANSIT_OBS_LEN)?;
        let mut obs = [0.0; TRANSIT_OBS_LEN];
        obs.copy_from_slice(&values);
        return Ok(LocalObservation::Transit { obs });
    }
    let room = kind
        .strip_prefix("search-")
        .and_then(|k| {
            [RoomKind::Empty, RoomKind::OneObstacle, RoomKind::General]
                .into_iter()
                .find(|r| r.as_str() == k)
        })
        .ok_or_else(|| {
            bad(format!(
                "kind {kind:?} is not search-<room kind>, transit or hover"
            ))
        })?;
    sized(SEARCH_OBS_LEN)?;
    let mut obs = [0.0; SEARCH_OBS_LEN];
    obs.copy_from_slice(&values);
    Ok(LocalObservation::Search { kind: room, obs })
}

/// Stops the map manager's replay inside its call to the global planner.
#[derive(Debug, thiserror::Error)]
#[error("replay stopped")]
struct Stopped;

/// One node being replayed.
struct Replayed {
    report: NodeReport,
    /// Goes on after a difference.
    goes_on: bool,
}

impl Replayed {
    fn new(node: Node, replaced: bool) -> Self {
        Self {
            report: NodeReport {
                node,
                replaced,
                inputs: 0,
                equal: 0,
                differing: 0,
                first: None,
            },
            goes_on: replaced && matches!(node, Node::LocalPlanner | Node::GlobalPlanner),
        }
    }

    fn live(&self) -> bool {
        self.goes_on || self.report.first.is_none()
    }

    /// Compares one output; false (and the node stops) on the first difference.
    fn check(
        &mut self,
        tick: &RecordedTick,
        edge: &'static str,
        recorded: Option<&Value>,
        replayed: Option<&Value>,
        fields: Option<&[&str]>,
    ) -> bool {
        let diff = match (recorded, replayed) {
            (Some(a), Some(b)) => first_difference(a, b, fields),
            (None, None) => None,
            (a, b) => Some((
                "message".into(),
                a.map_or("(none)".into(), |_| "a message".into()),
                b.map_or("(none)".into(), |_| "a message".into()),
            )),
        };
        match diff {
            None => {
                self.report.equal += 1;
                true
            }
            Some((field, recorded, replayed)) => {
                self.report.differing += 1;
                if self.report.first.is_none() {
                    self.report.first = Some(Difference {
                        tick: tick.k,
                        t: tick.t,
                        edge,
                        field,
                        recorded,
                        replayed,
                    });
                }
                self.goes_on
            }
        }
    }
}

/// Replays `recording` of the mission `cfg` (its settings as recorded, or with a replaced
/// node's settings changed), the local planner `lp`; `nodes` are replayed (the others are not
/// run), `replaced` are marked as replaced. `pace` is called with each tick's time before it is
/// replayed (to pace a replay at a speed). A node whose output differs stops at its first
/// difference; the replay goes on for the others.
pub fn replay(
    cfg: &MissionConfig,
    mut lp: LocalPlanner,
    recording: &Recording,
    nodes: &[Node],
    replaced: &[Node],
    pace: &mut dyn FnMut(f64),
) -> Result<ReplayReport, ReplayError> {
    let setup = MissionSetup::new(cfg)?;
    let mut sim = Simulator::new(
        setup.world.clone(),
        SimConfig {
            model: cfg.model,
            dt_s: cfg.dt_s,
            noise: cfg.noise,
        },
        &[setup.start_pose],
        cfg.seed,
    );
    let mut map = MapSide::new(
        setup.world.clone(),
        cfg.map_manager_config(),
        setup.start_room,
        cfg.goal,
    );
    let gp = GlobalPlanner::new(cfg.global_planner, setup.dist_m.clone())
        .map_err(RunnerError::Global)?;
    let mut llc = LowLevelControl::new(LowLevelConfig {
        limits: cfg.limits,
        ..LowLevelConfig::default()
    });
    let mut state: Vec<Replayed> = Node::ALL
        .into_iter()
        .filter(|n| nodes.contains(n))
        .map(|n| Replayed::new(n, replaced.contains(&n)))
        .collect();
    let slot = |n: Node| {
        Node::ALL
            .into_iter()
            .filter(|m| nodes.contains(m))
            .position(|m| m == n)
    };
    let (s_sim, s_map, s_gp, s_lp, s_llc) = (
        slot(Node::Simulator),
        slot(Node::MapManager),
        slot(Node::GlobalPlanner),
        slot(Node::LocalPlanner),
        slot(Node::LowLevelControl),
    );
    let live = |state: &[Replayed], s: Option<usize>| s.filter(|&i| state[i].live());
    for tick in &recording.ticks {
        pace(tick.t);
        let (k, t) = (tick.k, tick.t);
        let command = tick.command.as_ref();
        if let Some(i) = live(&state, s_sim) {
            let node = &mut state[i];
            let m = sim.measure(0);
            let pose = m
                .as_ref()
                .map(|m| message::pose(k, t, &m.pose_estimate, &m.vel));
            let truth = sim
                .vehicles()
                .first()
                .map(|v| message::truth(t, &v.state().pose));
            if node.check(tick, topic::POSE, tick.pose.as_ref(), pose.as_ref(), None)
                && node.check(
                    tick,
                    topic::TRUTH,
                    tick.truth.as_ref(),
                    truth.as_ref(),
                    None,
                )
                && let Some(c) = command
            {
                node.report.inputs += 1;
                sim.step(&[velocity(c, k, topic::COMMAND)?]);
            }
        }
        if let Some(i) = live(&state, s_gp) {
            let node = &mut state[i];
            for (question, answer) in &tick.plans {
                node.report.inputs += 1;
                let d = gp
                    .decide(&decode_global(question, k)?)
                    .map_err(RunnerError::Global)?;
                if !node.check(
                    tick,
                    topic::PLAN,
                    answer.as_ref(),
                    Some(&message::plan(k, t, d)),
                    None,
                ) {
                    break;
                }
            }
        }
        if let Some(i) = live(&state, s_map)
            && let Some(pose) = &tick.pose
        {
            let est = Pose2::new(
                num(pose, "x", k, topic::POSE)?,
                num(pose, "y", k, topic::POSE)?,
                num(pose, "yaw", k, topic::POSE)?,
            );
            let vel = velocity(pose, k, topic::POSE)?;
            state[i].report.inputs += 1;
            let mut asked = 0usize;
            let mut broken: Option<ReplayError> = None;
            let node = &mut state[i];
            let out = map.on_pose(&est, &vel, &mut |obs: &GlobalObservation| {
                let question = message::global(k, t, obs);
                let recorded = tick.plans.get(asked);
                asked += 1;
                if !node.check(
                    tick,
                    topic::GLOBAL,
                    recorded.map(|(q, _)| q),
                    Some(&question),
                    None,
                ) {
                    return Err(Stopped);
                }
                node.report.inputs += 1;
                let answer = recorded.and_then(|(_, a)| a.as_ref());
                match answer.map(|a| decode_plan(a, k)) {
                    Some(Ok(d)) => Ok(d),
                    Some(Err(e)) => {
                        broken = Some(e);
                        Err(Stopped)
                    }
                    None => {
                        broken = Some(ReplayError::Message {
                            tick: k,
                            topic: topic::PLAN.into(),
                            why: "a question with no answer".into(),
                        });
                        Err(Stopped)
                    }
                }
            });
            if let Some(e) = broken {
                return Err(e);
            }
            match out {
                Err(MapSideError::Planner(Stopped)) => {}
                Err(MapSideError::Transit(e)) => return Err(RunnerError::Transit(e).into()),
                Ok(out) => {
                    let node = &mut state[i];
                    let extra = tick.plans.get(asked).map(|(q, _)| q);
                    let obs = message::observation(k, t, &out.local);
                    let cmd = message::command(k, t, &BodyVelocity::default(), out.room, out.mode);
                    let _ = node.check(tick, topic::GLOBAL, extra, None, None)
                        && node.check(
                            tick,
                            topic::OBSERVATION,
                            tick.observation.as_ref(),
                            Some(&obs),
                            None,
                        )
                        && (command.is_none()
                            || node.check(
                                tick,
                                topic::COMMAND,
                                command,
                                Some(&cmd),
                                Some(&["room", "mode"]),
                            ));
                }
            }
        }
        // The local planner steps every second tick of those that went on to a command.
        let stepped = k.is_multiple_of(2) && (tick.setpoint.is_some() || command.is_some());
        if let Some(i) = live(&state, s_lp).filter(|_| stepped) {
            let node = &mut state[i];
            if let Some(o) = &tick.observation {
                node.report.inputs += 1;
                let obs = decode_observation(o, k)?;
                let sp = lp.step(&local_input(&obs)).map_err(RunnerError::Local)?;
                node.check(
                    tick,
                    topic::SETPOINT,
                    tick.setpoint.as_ref(),
                    Some(&message::setpoint(k, t, &sp)),
                    None,
                );
            }
        }
        if let Some(i) = live(&state, s_llc) {
            let node = &mut state[i];
            if let Some(sp) = &tick.setpoint {
                node.report.inputs += 1;
                llc.on_setpoint(t, velocity(sp, k, topic::SETPOINT)?);
            }
            if command.is_some() {
                let cmd = llc.command(t);
                node.check(
                    tick,
                    topic::COMMAND,
                    command,
                    Some(&message::command(k, t, &cmd.setpoint, 0, 0)),
                    Some(&["vx", "vy", "yaw_rate"]),
                );
            }
        }
    }
    Ok(ReplayReport {
        ticks: recording.ticks.len() as u64,
        nodes: state.into_iter().map(|s| s.report).collect(),
    })
}

/// The map manager of the recorded mission `cfg` as it was after the last tick at or before
/// `until_s`: fed the recorded poses and, for its questions, the recorded answers in order
/// (what `scoutflow render --mcap --at` draws). Ends early, with the state it reached, if the
/// map manager asks a question the recording does not answer.
pub fn map_side_at(
    cfg: &MissionConfig,
    recording: &Recording,
    until_s: f64,
) -> Result<MapSide, ReplayError> {
    let setup = MissionSetup::new(cfg)?;
    let mut map = MapSide::new(
        setup.world.clone(),
        cfg.map_manager_config(),
        setup.start_room,
        cfg.goal,
    );
    for tick in recording.ticks.iter().take_while(|t| t.t <= until_s + 1e-9) {
        let Some(pose) = &tick.pose else { continue };
        let k = tick.k;
        let est = Pose2::new(
            num(pose, "x", k, topic::POSE)?,
            num(pose, "y", k, topic::POSE)?,
            num(pose, "yaw", k, topic::POSE)?,
        );
        let vel = velocity(pose, k, topic::POSE)?;
        let mut answers = tick.plans.iter().map(|(_, a)| a);
        let out = map.on_pose(&est, &vel, &mut |_obs: &GlobalObservation| match answers
            .next()
            .and_then(Option::as_ref)
        {
            Some(a) => decode_plan(a, k).map_err(|_| Stopped),
            None => Err(Stopped),
        });
        match out {
            Ok(_) => {}
            Err(MapSideError::Planner(Stopped)) => break,
            Err(MapSideError::Transit(e)) => return Err(RunnerError::Transit(e).into()),
        }
    }
    Ok(map)
}

/// Where a [`MessageTap`] sends each edge's message: its topic ([`topic`]), tick, simulated time
/// and the JSON.
pub trait MessageSink {
    /// Takes one message.
    fn put(&mut self, topic: &'static str, k: u64, t: f64, msg: &Value) -> std::io::Result<()>;
}

/// A [`crate::MissionTap`] that makes every edge's message with [`message`] and gives it to its
/// sink: the one mapping from the mission's edges to a recording's messages (`run --record`,
/// `run --foxglove`, and in memory for the tests). Besides the edges: the hazard rays of every
/// second tick's observation (from the tick's pose estimate) and, with the progress, the grid.
#[derive(Debug, Default)]
pub struct MessageTap<S> {
    sink: S,
    estimate: Option<Pose2>,
}

impl<S: MessageSink> MessageTap<S> {
    /// A tap into `sink`.
    pub fn new(sink: S) -> Self {
        Self {
            sink,
            estimate: None,
        }
    }

    /// Its sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// Its sink, the tap done.
    pub fn into_sink(self) -> S {
        self.sink
    }
}

impl<S: MessageSink> crate::MissionTap for MessageTap<S> {
    fn pose(
        &mut self,
        k: u64,
        t: f64,
        estimate: &Pose2,
        vel: &BodyVelocity,
        truth: &Pose2,
    ) -> std::io::Result<()> {
        self.estimate = Some(*estimate);
        self.sink
            .put(topic::POSE, k, t, &message::pose(k, t, estimate, vel))?;
        self.sink.put(topic::TRUTH, k, t, &message::truth(t, truth))
    }
    fn plan(
        &mut self,
        k: u64,
        t: f64,
        obs: &GlobalObservation,
        decision: Option<usize>,
    ) -> std::io::Result<()> {
        self.sink
            .put(topic::GLOBAL, k, t, &message::global(k, t, obs))?;
        self.sink
            .put(topic::PLAN, k, t, &message::plan(k, t, decision))
    }
    fn observation(&mut self, k: u64, t: f64, local: &LocalObservation) -> std::io::Result<()> {
        self.sink
            .put(topic::OBSERVATION, k, t, &message::observation(k, t, local))?;
        let rays = local.hazard_rays();
        if k.is_multiple_of(2)
            && !rays.is_empty()
            && let Some(est) = self.estimate
        {
            self.sink
                .put(topic::HAZARDS, k, t, &message::hazards(t, &est, rays))?;
        }
        Ok(())
    }
    fn setpoint(&mut self, k: u64, t: f64, sp: &BodyVelocity) -> std::io::Result<()> {
        self.sink
            .put(topic::SETPOINT, k, t, &message::setpoint(k, t, sp))
    }
    fn command(
        &mut self,
        k: u64,
        t: f64,
        cmd: &BodyVelocity,
        room: usize,
        mode: u8,
    ) -> std::io::Result<()> {
        self.sink.put(
            topic::COMMAND,
            k,
            t,
            &message::command(k, t, cmd, room, mode),
        )
    }
    fn progress(
        &mut self,
        k: u64,
        t: f64,
        world: &World,
        belief: &Exploration,
        truth: &Exploration,
    ) -> std::io::Result<()> {
        self.sink.put(
            topic::PROGRESS,
            k,
            t,
            &message::progress(k, t, world, belief, truth),
        )?;
        self.sink.put(
            topic::EXPLORED,
            k,
            t,
            &message::explored(t, world, belief, truth),
        )
    }
}

/// A recording kept in memory: each message written to JSON text and read back as a file's
/// reader would (what `replay` reads from a file).
impl MessageSink for Recording {
    fn put(&mut self, topic: &'static str, k: u64, t: f64, msg: &Value) -> std::io::Result<()> {
        let text = serde_json::to_vec(msg).map_err(std::io::Error::other)?;
        let back: Value = serde_json::from_slice(&text).map_err(std::io::Error::other)?;
        self.push(topic, k, t, back).map_err(std::io::Error::other)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::run_mission_tapped;
    use scoutflow_vehicle::PoseNoise;

    fn cfg() -> MissionConfig {
        let path = format!(
            "{}/../../maps/case3-four-rooms.yaml",
            env!("CARGO_MANIFEST_DIR")
        );
        let mut cfg =
            MissionConfig::new(scoutflow_map::load_map(std::path::Path::new(&path)).unwrap());
        cfg.noise = PoseNoise::default();
        cfg.seed = 4;
        cfg.time_limit_s = 60.0;
        cfg
    }

    fn record(cfg: &MissionConfig) -> Recording {
        let mut tap = MessageTap::new(Recording::default());
        run_mission_tapped(
            cfg,
            LocalPlanner::scripted(cfg.limits),
            "scripted",
            None,
            &mut |_| {},
            &mut tap,
        )
        .unwrap();
        tap.into_sink()
    }

    #[test]
    fn every_node_replayed_reproduces_its_recorded_outputs_bit_for_bit() {
        let cfg = cfg();
        let rec = record(&cfg);
        assert!(rec.ticks.len() > 1000, "{}", rec.ticks.len());
        let report = replay(
            &cfg,
            LocalPlanner::scripted(cfg.limits),
            &rec,
            &Node::ALL,
            &[],
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(report.nodes.len(), 5);
        for n in &report.nodes {
            assert_eq!(n.first, None, "{}", n.node);
            assert!(n.inputs > 0 && n.equal > 0, "{n:?}");
        }
        assert!(report.unreplaced_identical());
    }

    #[test]
    fn a_local_planner_with_other_settings_departs_and_is_named_where() {
        let cfg = cfg();
        let rec = record(&cfg);
        let mut slow = cfg.limits;
        slow.max_vel_xy_mps *= 0.5;
        let lp = LocalPlanner::scripted(slow);
        let report = replay(
            &cfg,
            lp,
            &rec,
            &[Node::LocalPlanner],
            &[Node::LocalPlanner],
            &mut |_| {},
        )
        .unwrap();
        let lp = &report.nodes[0];
        assert!(
            lp.differing > 1 && lp.differing + lp.equal == lp.inputs,
            "{lp:?}"
        );
        let d = lp.first.clone().expect("a slower planner departs");
        assert_eq!(d.edge, topic::SETPOINT);
        assert!(["vx", "vy", "yaw_rate"].contains(&d.field.as_str()), "{d}");
        assert!(report.unreplaced_identical());
    }

    #[test]
    fn a_changed_message_is_found_at_its_tick_edge_and_field() {
        let cfg = cfg();
        let mut rec = record(&cfg);
        let k = 301;
        let tick = rec.ticks.iter_mut().find(|t| t.k == k).unwrap();
        let obs = tick.observation.as_mut().unwrap();
        let v = obs["values"][7].as_f64().unwrap();
        obs["values"][7] = json!(v + 1e-6);
        let report = replay(
            &cfg,
            LocalPlanner::scripted(cfg.limits),
            &rec,
            &Node::ALL,
            &[],
            &mut |_| {},
        )
        .unwrap();
        let mm = report
            .nodes
            .iter()
            .find(|n| n.node == Node::MapManager)
            .unwrap();
        let d = mm
            .first
            .as_ref()
            .expect("the map manager's output no longer matches");
        assert_eq!(
            (d.tick, d.edge, d.field.as_str()),
            (k, topic::OBSERVATION, "values[7]")
        );
        for n in &report.nodes {
            if n.node != Node::MapManager && n.node != Node::LocalPlanner {
                assert_eq!(n.first, None, "{}", n.node);
            }
        }
    }

    #[test]
    fn broken_recordings_are_refused_with_their_tick_and_edge() {
        let mut rec = Recording::default();
        rec.push(topic::POSE, 0, 0.0, json!({"tick": 0})).unwrap();
        let e = rec
            .push(topic::PLAN, 0, 0.0, json!({"tick": 0, "room": 1}))
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "tick 0, /uav0/plan: an answer with no question before it"
        );
        let e = rec
            .push(topic::POSE, 0, 0.0, json!({"tick": 0}))
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "tick 0, /uav0/pose: two messages in one tick"
        );
        let e = rec.push("/uav0/nothing", 1, 0.05, json!({})).unwrap_err();
        assert!(e.to_string().contains("not an edge"), "{e}");
        let e = decode_observation(&json!({"kind": "search-round", "values": []}), 3).unwrap_err();
        assert!(e.to_string().contains("search-round"), "{e}");
    }
}
