//! The graph file as serde reads it, before any rule is checked.

use std::fmt;

use serde::Deserialize;
use serde::de::{MapAccess, Visitor};

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGraph {
    pub version: u64,
    pub mission: String,
    pub clock: RawClock,
    pub world: RawWorld,
    pub network: RawNetwork,
    #[serde(default)]
    pub fleet: Option<RawFleet>,
    pub machines: Vec<RawMachine>,
    pub nodes: Vec<RawNode>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawClock {
    pub mode: String,
    pub source: String,
    pub dt_s: f64,
}

fn default_model() -> String {
    "iris".to_string()
}
fn default_pose() -> String {
    "clean".to_string()
}
fn default_time_limit() -> f64 {
    1800.0
}
fn default_threshold() -> f64 {
    0.5
}
fn default_view_radius() -> f64 {
    1.0
}
fn default_restart() -> String {
    "never".to_string()
}
fn default_max_restarts() -> u32 {
    3
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWorld {
    pub map: String,
    #[serde(default)]
    pub start: usize,
    #[serde(default = "default_model")]
    pub model: String,
    #[serde(default = "default_pose")]
    pub pose: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_time_limit")]
    pub time_limit_s: f64,
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    #[serde(default = "default_view_radius")]
    pub view_radius_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNetwork {
    pub listen: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFleet {
    pub vehicles: u32,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMachine {
    pub id: String,
    pub role: String,
    #[serde(default)]
    pub vehicle: Option<u32>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNode {
    pub id: String,
    #[serde(rename = "crate", default)]
    pub krate: Option<String>,
    #[serde(default)]
    pub path: Option<String>,
    #[serde(default)]
    pub interface: Option<String>,
    pub machine: String,
    #[serde(default)]
    pub inputs: InputMap,
    #[serde(default)]
    pub outputs: Vec<String>,
    #[serde(default)]
    pub group: Option<String>,
    #[serde(default = "default_restart")]
    pub restart: String,
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    #[serde(default)]
    pub config: serde_yaml_ng::Value,
}

/// `inputs:`, a mapping from input name to `node/output`, in file order, duplicates kept (the
/// validator names them).
#[derive(Debug, Clone, Default)]
pub(crate) struct InputMap(pub Vec<(String, String)>);

impl<'de> Deserialize<'de> for InputMap {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = InputMap;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping from input name to `node/output`")
            }
            fn visit_unit<E: serde::de::Error>(self) -> Result<InputMap, E> {
                Ok(InputMap::default())
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<InputMap, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, String>()? {
                    out.push((k, v));
                }
                Ok(InputMap(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// `config` of a simulator node.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SimulatorConfig {
    #[serde(default)]
    pub trace: Option<String>,
}

/// `config` of a map-manager node: nothing.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MapManagerConfig {}

fn default_planner() -> String {
    "exact".to_string()
}

/// `config` of a global-planner node.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GlobalPlannerConfig {
    #[serde(default = "default_planner")]
    pub planner: String,
    #[serde(default)]
    pub policy: Option<String>,
}

/// `config` of a local-planner node.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LocalPlannerConfig {
    #[serde(default)]
    pub search_policies: Vec<String>,
    #[serde(default)]
    pub transit_policy: Option<String>,
    #[serde(default)]
    pub guard: bool,
}

fn default_backend() -> String {
    "simulator".to_string()
}

/// `config` of a low-level-control node.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LowLevelConfig {
    #[serde(default = "default_backend")]
    pub backend: String,
    #[serde(default)]
    pub setpoint_timeout_s: Option<f64>,
    /// `config.mavlink` of a low-level-control node with `backend: mavlink`: `address`,
    /// `anchor` and the fields of `scoutflow_mavlink::LinkConfig`, read by
    /// `Checker::mavlink`.
    #[serde(default)]
    pub mavlink: Option<serde_yaml_ng::Value>,
}

fn default_print_every() -> f64 {
    10.0
}

/// `config` of a ground-station node.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GroundStationConfig {
    #[serde(default = "default_print_every")]
    pub print_every_s: f64,
}
