//! The `config:` of each operator: known fields only, values in range, named files present.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use super::Checker;
use crate::model::{MavlinkAnchor, NodeConfig};
use crate::operator::Operator;
use crate::raw::{
    GlobalPlannerConfig, GroundStationConfig, LocalPlannerConfig, LowLevelConfig, MapManagerConfig,
    SimulatorConfig,
};

/// The global planners `config.planner` may name.
pub const PLANNERS: [&str; 3] = ["exact", "greedy", "policy"];

/// The low-level-control backends `config.backend` may name.
pub const BACKENDS: [&str; 2] = ["simulator", "mavlink"];

/// The anchors `config.mavlink.anchor` may name (besides a `local_frame_at` or `first_pose`
/// mapping).
pub const ANCHORS: [&str; 2] = ["start", "identity"];

/// The keys of `config.mavlink` the graph reads itself; the others are
/// [`scoutflow_mavlink::LinkConfig`]'s.
pub const MAVLINK_GRAPH_KEYS: [&str; 2] = ["address", "anchor"];

/// The keys of [`scoutflow_mavlink::LinkConfig`] a graph may not set: its `limits` are the
/// mission's (the low-level control's), its `anchor` is the graph's own `anchor`.
const MAVLINK_NOT_FROM_GRAPH: [&str; 1] = ["limits"];

/// Every key `config.mavlink` takes: `address`, `anchor`, and the link's fields.
pub fn mavlink_keys() -> Vec<String> {
    let mut keys: Vec<String> = MAVLINK_GRAPH_KEYS.iter().map(|k| k.to_string()).collect();
    if let Ok(serde_yaml_ng::Value::Mapping(m)) =
        serde_yaml_ng::to_value(scoutflow_mavlink::LinkConfig::default())
    {
        for k in m.keys().filter_map(|k| k.as_str()) {
            if !keys.iter().any(|x| x == k) && !MAVLINK_NOT_FROM_GRAPH.contains(&k) {
                keys.push(k.to_string());
            }
        }
    }
    keys
}

impl Checker<'_> {
    /// `config.mavlink` at `at` (a key path): the address, the anchor, and the rest read as the
    /// link's configuration and checked; every problem at its key's line.
    fn mavlink(
        &mut self,
        at: &str,
        id: &str,
        value: &serde_yaml_ng::Value,
    ) -> Option<(String, MavlinkAnchor, scoutflow_mavlink::LinkConfig)> {
        use serde_yaml_ng::Value;
        let Value::Mapping(map) = value else {
            self.at(
                at,
                format!(
                    "node {id}: config.mavlink must be a mapping (address: udpin:0.0.0.0:14540, ...)"
                ),
            );
            return None;
        };
        let mut rest = map.clone();
        let address = match rest.remove("address") {
            Some(Value::String(a)) if !a.trim().is_empty() => Some(a),
            Some(Value::String(_)) => {
                self.at(
                    &format!("{at}.address"),
                    format!(
                        "node {id}: config.mavlink.address is empty (udpin:0.0.0.0:14540, udpout:HOST:PORT or serial:/dev/ttyACM0:57600)"
                    ),
                );
                None
            }
            Some(_) => {
                self.at(
                    &format!("{at}.address"),
                    format!(
                        "node {id}: config.mavlink.address must be a string (udpin:0.0.0.0:14540, udpout:HOST:PORT or serial:/dev/ttyACM0:57600)"
                    ),
                );
                None
            }
            None => {
                self.at(
                    at,
                    format!(
                        "node {id}: config.mavlink needs an address (for example udpin:0.0.0.0:14540 for PX4 SITL)"
                    ),
                );
                None
            }
        };
        let anchor = match rest.remove("anchor") {
            None => Some(MavlinkAnchor::Start),
            Some(Value::String(a)) if a == "start" => Some(MavlinkAnchor::Start),
            Some(Value::String(a)) if a == "identity" => Some(MavlinkAnchor::Fixed(
                scoutflow_mavlink::WorldAnchor::default(),
            )),
            // Through JSON: serde_yaml_ng reads an enum from a `Value` only with a YAML tag.
            Some(v) => match serde_json::to_value(&v)
                .map_err(|e| e.to_string())
                .and_then(|j| {
                    serde_json::from_value::<scoutflow_mavlink::WorldAnchor>(j)
                        .map_err(|e| e.to_string())
                }) {
                Ok(a) => Some(MavlinkAnchor::Fixed(a)),
                Err(e) => {
                    let shown = match &v {
                        Value::String(s) => format!("\"{s}\""),
                        _ => "this mapping".to_string(),
                    };
                    self.at(
                        &format!("{at}.anchor"),
                        format!(
                            "node {id}: config.mavlink.anchor {shown} is not one of {} or a mapping local_frame_at: {{x_m, y_m, yaw_rad}} / first_pose: {{x_m, y_m, yaw_rad}} ({e})",
                            ANCHORS.join(", ")
                        ),
                    );
                    None
                }
            },
        };
        for key in MAVLINK_NOT_FROM_GRAPH {
            if rest.remove(key).is_some() {
                self.at(
                    &format!("{at}.{key}"),
                    format!(
                        "node {id}: config.mavlink.{key} is not set in the graph: the setpoint limits are the mission's (the low-level control's)"
                    ),
                );
            }
        }
        let link = match serde_yaml_ng::from_value::<scoutflow_mavlink::LinkConfig>(Value::Mapping(
            rest.clone(),
        )) {
            Ok(link) => Some(link),
            Err(e) => {
                let message = e.to_string();
                let unknown = message
                    .strip_prefix("unknown field `")
                    .and_then(|r| r.split_once('`'))
                    .map(|(f, _)| f.to_string());
                let culprit = unknown.clone().or_else(|| {
                    rest.keys().find_map(|key| {
                        let mut without = rest.clone();
                        without.remove(key);
                        serde_yaml_ng::from_value::<scoutflow_mavlink::LinkConfig>(Value::Mapping(
                            without,
                        ))
                        .ok()
                        .and(key.as_str().map(str::to_string))
                    })
                });
                let line = match &culprit {
                    Some(f) => self.line(&format!("{at}.{f}")),
                    None => self.line(at),
                };
                let message = match (unknown, culprit) {
                    (Some(f), _) => format!(
                        "node {id}: config.mavlink: unknown field `{f}`; config.mavlink takes {} (docs/mavlink.md)",
                        mavlink_keys().join(", ")
                    ),
                    (None, Some(f)) => format!("node {id}: config.mavlink.{f}: {message}"),
                    (None, None) => format!("node {id}: config.mavlink: {message}"),
                };
                self.at_line(line, message);
                None
            }
        };
        let link = link?;
        if let Err(e) = link.check() {
            let field = e.field();
            let key = field.split('.').next().unwrap_or(field);
            let line = self
                .line(&format!("{at}.{field}"))
                .or_else(|| self.line(&format!("{at}.{key}")));
            self.at_line(line, format!("node {id}: config.mavlink: {e}"));
            return None;
        }
        Some((address?, anchor?, link))
    }

    /// Read `value` as `T`; a problem (at the offending key where it can be found) if it does
    /// not fit.
    fn typed<T: DeserializeOwned>(
        &mut self,
        k: usize,
        id: &str,
        op: Operator,
        value: &serde_yaml_ng::Value,
    ) -> Option<T> {
        let value = match value {
            serde_yaml_ng::Value::Null => {
                serde_yaml_ng::Value::Mapping(serde_yaml_ng::Mapping::new())
            }
            v => v.clone(),
        };
        let err = match serde_yaml_ng::from_value::<T>(value.clone()) {
            Ok(t) => return Some(t),
            Err(e) => e,
        };
        let message = err.to_string();
        // The key at fault: named by an unknown-field error, or the one whose removal makes
        // the rest fit (serde names no field for a wrong type).
        let unknown = message
            .strip_prefix("unknown field `")
            .and_then(|rest| rest.split_once('`'))
            .map(|(f, _)| f.to_string());
        let culprit = unknown.or_else(|| {
            let serde_yaml_ng::Value::Mapping(m) = &value else {
                return None;
            };
            m.keys().find_map(|key| {
                let mut rest = m.clone();
                rest.remove(key);
                let fits = serde_yaml_ng::from_value::<T>(serde_yaml_ng::Value::Mapping(rest));
                match (fits, key.as_str()) {
                    (Ok(_), Some(k)) => Some(k.to_string()),
                    _ => None,
                }
            })
        });
        let (line, message) = match culprit {
            Some(f) => {
                let line = self.line(&format!("nodes[{k}].config.{f}"));
                if message.contains(&format!("`{f}`")) {
                    (line, message)
                } else {
                    (line, format!("config.{f}: {message}"))
                }
            }
            None => (self.line(&format!("nodes[{k}].config")), message),
        };
        self.at_line(line, format!("config of node {id} ({op}): {message}"));
        None
    }

    /// `p` resolved, with a problem at `path`'s line if it is not an existing file.
    fn existing(&mut self, path: &str, id: &str, what: &str, p: &str) -> PathBuf {
        let resolved = self.resolve(p);
        if !resolved.is_file() {
            let why = if resolved.exists() {
                "is not a file"
            } else {
                "does not exist"
            };
            let looked = if resolved == Path::new(p) {
                String::new()
            } else {
                format!(" (looked for {})", resolved.display())
            };
            self.at(path, format!("node {id}: {what} {p} {why}{looked}"));
        }
        resolved
    }

    /// A positive, finite number, or a problem at `path`'s line.
    fn positive(&mut self, path: &str, id: &str, what: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.at(path, format!("node {id}: {what} is {v}; it must be > 0"));
        }
    }

    /// Check the `config:` of node `k` (operator `op`) and give its validated form.
    /// A simulator's `config.trace`, resolved; an empty one is a problem at `at`.trace.
    fn trace(&mut self, at: &str, id: &str, trace: Option<String>) -> Option<std::path::PathBuf> {
        match trace {
            Some(t) if t.trim().is_empty() => {
                self.at(
                    &format!("{at}.trace"),
                    format!("node {id}: config.trace is empty; name a file or leave it out"),
                );
                None
            }
            Some(t) => Some(self.resolve(&t)),
            None => None,
        }
    }

    pub(crate) fn config(
        &mut self,
        k: usize,
        id: &str,
        op: Operator,
        value: &serde_yaml_ng::Value,
    ) -> Option<NodeConfig> {
        let at = format!("nodes[{k}].config");
        match op {
            Operator::Simulator => {
                let c: SimulatorConfig = self.typed(k, id, op, value)?;
                let trace = self.trace(&at, id, c.trace);
                Some(NodeConfig::Simulator { trace })
            }
            Operator::MapManager => {
                let MapManagerConfig {} = self.typed(k, id, op, value)?;
                Some(NodeConfig::MapManager)
            }
            Operator::GlobalPlanner => {
                let c: GlobalPlannerConfig = self.typed(k, id, op, value)?;
                if !PLANNERS.contains(&c.planner.as_str()) {
                    self.at(
                        &format!("{at}.planner"),
                        format!(
                            "node {id}: config.planner \"{}\" is not one of {}",
                            c.planner,
                            PLANNERS.join(", ")
                        ),
                    );
                }
                let policy = match (c.planner.as_str(), &c.policy) {
                    ("policy", None) => {
                        self.at(
                            &format!("{at}.planner"),
                            format!("node {id}: planner policy needs config.policy (an ONNX file)"),
                        );
                        None
                    }
                    ("policy", Some(p)) => {
                        Some(self.existing(&format!("{at}.policy"), id, "config.policy", p))
                    }
                    (_, Some(_)) => {
                        self.at(
                            &format!("{at}.policy"),
                            format!(
                                "node {id}: config.policy is only for planner: policy (planner \
                                 is {})",
                                c.planner
                            ),
                        );
                        None
                    }
                    (_, None) => None,
                };
                Some(NodeConfig::GlobalPlanner {
                    planner: c.planner,
                    policy,
                })
            }
            Operator::LocalPlanner => {
                let c: LocalPlannerConfig = self.typed(k, id, op, value)?;
                let search_policies = c
                    .search_policies
                    .iter()
                    .enumerate()
                    .map(|(j, p)| {
                        self.existing(
                            &format!("{at}.search_policies[{j}]"),
                            id,
                            "search policy",
                            p,
                        )
                    })
                    .collect();
                let transit_policy = c.transit_policy.as_deref().map(|p| {
                    self.existing(&format!("{at}.transit_policy"), id, "transit policy", p)
                });
                Some(NodeConfig::LocalPlanner {
                    search_policies,
                    transit_policy,
                    guard: c.guard,
                })
            }
            Operator::LowLevelControl => {
                let c: LowLevelConfig = self.typed(k, id, op, value)?;
                if !BACKENDS.contains(&c.backend.as_str()) {
                    self.at(
                        &format!("{at}.backend"),
                        format!(
                            "node {id}: config.backend \"{}\" is not one of {}",
                            c.backend,
                            BACKENDS.join(", ")
                        ),
                    );
                }
                if let Some(t) = c.setpoint_timeout_s {
                    self.positive(
                        &format!("{at}.setpoint_timeout_s"),
                        id,
                        "config.setpoint_timeout_s",
                        t,
                    );
                }
                let backend = match (c.backend.as_str(), c.mavlink) {
                    ("mavlink", Some(m)) => self.mavlink(&format!("{at}.mavlink"), id, &m).map_or(
                        crate::model::Backend::Simulator,
                        |(address, anchor, link)| crate::model::Backend::Mavlink {
                            address,
                            anchor,
                            link: Box::new(link),
                        },
                    ),
                    ("mavlink", None) => {
                        self.at(
                            &format!("{at}.backend"),
                            format!(
                                "node {id}: backend mavlink needs config.mavlink.address (for example udpin:0.0.0.0:14540 for PX4 SITL)"
                            ),
                        );
                        crate::model::Backend::Simulator
                    }
                    (_, Some(_)) => {
                        self.at(
                            &format!("{at}.mavlink"),
                            format!("node {id}: config.mavlink is only for backend: mavlink"),
                        );
                        crate::model::Backend::Simulator
                    }
                    _ => crate::model::Backend::Simulator,
                };
                Some(NodeConfig::LowLevelControl {
                    setpoint_timeout_s: c.setpoint_timeout_s,
                    backend,
                })
            }
            Operator::FleetSimulator => {
                let c: SimulatorConfig = self.typed(k, id, op, value)?;
                let trace = self.trace(&at, id, c.trace);
                Some(NodeConfig::FleetSimulator { trace })
            }
            Operator::SwarmVehicle => {
                let MapManagerConfig {} = self.typed(k, id, op, value)?;
                Some(NodeConfig::SwarmVehicle)
            }
            Operator::GroundStation => {
                let c: GroundStationConfig = self.typed(k, id, op, value)?;
                self.positive(
                    &format!("{at}.print_every_s"),
                    id,
                    "config.print_every_s",
                    c.print_every_s,
                );
                Some(NodeConfig::GroundStation {
                    print_every_s: c.print_every_s,
                })
            }
        }
    }
}
