//! The JSON sidecar that travels with every policy ONNX file (`docs/policy-format.md`).
//!
//! Parsing is strict: unknown fields are refused, and every problem is reported with the path of
//! the offending field (`output.size`, `observation[1].count`) so that a refusal is actionable.

use scoutflow_map::RoomKind;
use scoutflow_msg::{HAZARD_RAYS, SEARCH_OBS_LEN, SECTORS, TRANSIT_OBS_LEN};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The only sidecar format this runtime reads.
pub const FORMAT: &str = "scoutflow-policy/1";
/// Bound of every local action component (SPEC.md).
pub const LOCAL_ACTION_BOUND: f64 = 0.25;
/// Number of outputs of a local (search or transit) policy.
pub const LOCAL_ACTION_LEN: usize = 3;

/// What a policy decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// Local search of one room (observation 47, action 3).
    Search,
    /// Local transit along the transit sub-map (observation 48, action 3).
    Transit,
    /// Global choice of the next room (logits, one per room).
    Global,
}

impl PolicyKind {
    /// The kind's name as written in sidecars.
    pub fn as_str(self) -> &'static str {
        match self {
            PolicyKind::Search => "search",
            PolicyKind::Transit => "transit",
            PolicyKind::Global => "global",
        }
    }

    /// Whether the kind produces a [`scoutflow_msg::LocalAction`].
    pub fn is_local(self) -> bool {
        !matches!(self, PolicyKind::Global)
    }
}

/// The graph's input: name and feature count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// Tensor name in the ONNX graph (`obs`).
    pub name: String,
    /// Features per observation.
    pub size: usize,
}

/// The graph's output: name, size and (for local policies) bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Tensor name in the ONNX graph (`action` or `logits`).
    pub name: String,
    /// Values per observation (3, or the number of rooms).
    pub size: usize,
    /// Smallest value the graph produces (local: -0.25; absent for logits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub low: Option<f64>,
    /// Largest value the graph produces (local: 0.25; absent for logits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub high: Option<f64>,
}

/// The memory of a recurrent local policy: a second graph input and output that carry a vector
/// of `size` values from one step to the next (all zeros when a room or transit begins).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// Graph input that takes the state before the step (`state`), `[batch, size]`.
    pub input: String,
    /// Graph output that gives the state after the step (`state_out`), `[batch, size]`.
    pub output: String,
    /// Values of the state vector (>= 1).
    pub size: usize,
}

/// One block of the observation vector, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationBlock {
    /// Block name (`hazard`, `sector`, `bearing`, `velocity`, ...).
    pub name: String,
    /// Number of consecutive values.
    pub count: usize,
    /// Smallest value of each entry.
    pub low: f64,
    /// Largest value of each entry.
    pub high: f64,
}

/// The parsed sidecar (`NAME.json` beside `NAME.onnx`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// Always [`FORMAT`].
    pub format: String,
    /// Policy name, used in reports.
    pub name: String,
    /// What the policy decides.
    pub kind: PolicyKind,
    /// File name of the ONNX file (no directory).
    pub onnx: String,
    /// Lower-case hex sha256 of the ONNX file.
    pub sha256: String,
    /// Graph input.
    pub input: InputSpec,
    /// Graph output.
    pub output: OutputSpec,
    /// Observation layout; the counts sum to `input.size`.
    pub observation: Vec<ObservationBlock>,
    /// Recurrent local policies: the state input and output (absent for stateless policies).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<StateSpec>,
    /// Search policies: the room kinds the policy is meant for (non-empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub room_kinds: Vec<RoomKind>,
    /// How it was trained (free-form object, or null).
    #[serde(default)]
    pub training: Value,
    /// Evaluation figures (free-form object, or null until `scoutflow eval` fills it).
    #[serde(default)]
    pub evaluation: Value,
}

/// One problem with a sidecar: the field path and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SidecarIssue {
    /// Path of the field (`output.size`, `observation[0].count`, `(json)` for the text itself).
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

fn issue(field: impl Into<String>, reason: impl Into<String>) -> SidecarIssue {
    SidecarIssue {
        field: field.into(),
        reason: reason.into(),
    }
}

const REQUIRED: [&str; 8] = [
    "format",
    "name",
    "kind",
    "onnx",
    "sha256",
    "input",
    "output",
    "observation",
];
const OPTIONAL: [&str; 4] = ["state", "room_kinds", "training", "evaluation"];

fn take<T: DeserializeOwned>(obj: &Map<String, Value>, key: &str) -> Result<T, SidecarIssue> {
    let v = obj.get(key).cloned().unwrap_or(Value::Null);
    serde_json::from_value(v).map_err(|e| issue(key, format!("is invalid: {e}")))
}

impl Sidecar {
    /// Parses sidecar JSON text, naming the first offending field. Does not [`validate`](Self::validate).
    pub fn from_json_str(text: &str) -> Result<Self, SidecarIssue> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| issue("(json)", format!("is not valid JSON: {e}")))?;
        let Value::Object(obj) = value else {
            return Err(issue("(json)", "is not a JSON object"));
        };
        if let Some(k) = obj
            .keys()
            .find(|k| !REQUIRED.contains(&k.as_str()) && !OPTIONAL.contains(&k.as_str()))
        {
            // A key that cannot stand as a field's name (empty, or with control characters)
            // is named quoted on the object itself.
            if k.is_empty() || k.chars().any(char::is_control) {
                return Err(issue(
                    "(json)",
                    format!("has the key {k:?}, which is not a sidecar field"),
                ));
            }
            return Err(issue(k.as_str(), "is not a sidecar field"));
        }
        if let Some(k) = REQUIRED.iter().find(|k| !obj.contains_key(**k)) {
            return Err(issue(*k, "is missing"));
        }
        let blocks: Vec<Value> = take(&obj, "observation")?;
        let observation = blocks
            .into_iter()
            .enumerate()
            .map(|(i, b)| {
                serde_json::from_value(b)
                    .map_err(|e| issue(format!("observation[{i}]"), format!("is invalid: {e}")))
            })
            .collect::<Result<Vec<ObservationBlock>, _>>()?;
        let state: Option<StateSpec> = take(&obj, "state")?;
        let room_kinds: Option<Vec<RoomKind>> = take(&obj, "room_kinds")?;
        let training: Value = take(&obj, "training")?;
        let evaluation: Value = take(&obj, "evaluation")?;
        for (key, v) in [("training", &training), ("evaluation", &evaluation)] {
            if !(v.is_null() || v.is_object()) {
                return Err(issue(key, "must be an object or null"));
            }
        }
        Ok(Sidecar {
            format: take(&obj, "format")?,
            name: take(&obj, "name")?,
            kind: take(&obj, "kind")?,
            onnx: take(&obj, "onnx")?,
            sha256: take(&obj, "sha256")?,
            input: take(&obj, "input")?,
            output: take(&obj, "output")?,
            observation,
            state,
            room_kinds: room_kinds.unwrap_or_default(),
            training,
            evaluation,
        })
    }

    /// The sidecar as pretty JSON (what the export pipeline writes).
    pub fn to_json_pretty(&self) -> String {
        // Serialising plain data with string keys cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every rule of `docs/policy-format.md` that needs only the sidecar itself.
    pub fn validate(&self) -> Result<(), SidecarIssue> {
        if self.format != FORMAT {
            return Err(issue(
                "format",
                format!("is {:?}, expected {FORMAT:?}", self.format),
            ));
        }
        if self.name.trim().is_empty() {
            return Err(issue("name", "is empty"));
        }
        if self.onnx.is_empty() || self.onnx.contains(['/', '\\']) || !self.onnx.ends_with(".onnx")
        {
            return Err(issue(
                "onnx",
                format!(
                    "is {:?}, expected a bare file name ending in .onnx",
                    self.onnx
                ),
            ));
        }
        if self.sha256.len() != 64 || !self.sha256.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(issue("sha256", "is not 64 hexadecimal digits"));
        }
        self.validate_io()?;
        self.validate_state()?;
        self.validate_layout()?;
        match (self.kind, self.room_kinds.is_empty()) {
            (PolicyKind::Search, true) => Err(issue(
                "room_kinds",
                "is missing or empty (a search policy names the room kinds it is for)",
            )),
            (PolicyKind::Transit | PolicyKind::Global, false) => {
                Err(issue("room_kinds", "is only allowed on search policies"))
            }
            _ => Ok(()),
        }
    }

    fn validate_io(&self) -> Result<(), SidecarIssue> {
        if self.input.name != "obs" {
            return Err(issue(
                "input.name",
                format!(
                    "is {:?}, a policy's input is \"obs\" (SPEC.md)",
                    self.input.name
                ),
            ));
        }
        let expected_in = match self.kind {
            PolicyKind::Search => Some(SEARCH_OBS_LEN),
            PolicyKind::Transit => Some(TRANSIT_OBS_LEN),
            PolicyKind::Global => None,
        };
        match expected_in {
            Some(n) if self.input.size != n => {
                return Err(issue(
                    "input.size",
                    format!(
                        "is {}, a {} policy takes {n}",
                        self.input.size,
                        self.kind.as_str()
                    ),
                ));
            }
            None if self.input.size == 0 => return Err(issue("input.size", "is 0")),
            _ => {}
        }
        let out = &self.output;
        if self.kind.is_local() {
            if out.name != "action" {
                return Err(issue(
                    "output.name",
                    format!("is {:?}, a local policy outputs \"action\"", out.name),
                ));
            }
            if out.size != LOCAL_ACTION_LEN {
                return Err(issue(
                    "output.size",
                    format!("is {}, a local policy outputs {LOCAL_ACTION_LEN}", out.size),
                ));
            }
            let b = LOCAL_ACTION_BOUND;
            for (field, got, want) in [("output.low", out.low, -b), ("output.high", out.high, b)] {
                match got {
                    Some(v) if (v - want).abs() <= 1e-6 => {}
                    _ => {
                        return Err(issue(
                            field,
                            format!("is {got:?}, a local policy's bound is {want}"),
                        ));
                    }
                }
            }
        } else {
            if out.name != "logits" {
                return Err(issue(
                    "output.name",
                    format!("is {:?}, a global policy outputs \"logits\"", out.name),
                ));
            }
            if out.size == 0 {
                return Err(issue("output.size", "is 0 (one logit per room)"));
            }
            if let (Some(lo), Some(hi)) = (out.low, out.high)
                && lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less)
            {
                return Err(issue("output.low", "must be below output.high"));
            }
        }
        Ok(())
    }

    fn validate_state(&self) -> Result<(), SidecarIssue> {
        let Some(state) = &self.state else {
            return Ok(());
        };
        if !self.kind.is_local() {
            return Err(issue(
                "state",
                "is only allowed on local (search or transit) policies, this one is global",
            ));
        }
        if state.size == 0 {
            return Err(issue("state.size", "is 0 (a state has at least one value)"));
        }
        for (field, name) in [
            ("state.input", &state.input),
            ("state.output", &state.output),
        ] {
            if name.trim().is_empty() {
                return Err(issue(field, "is empty"));
            }
            for (other, taken) in [
                ("input.name", &self.input.name),
                ("output.name", &self.output.name),
            ] {
                if name == taken {
                    return Err(issue(
                        field,
                        format!("is {name:?}, the same tensor name as {other}"),
                    ));
                }
            }
        }
        if state.input == state.output {
            return Err(issue(
                "state.output",
                format!("is {:?}, the same tensor name as state.input", state.output),
            ));
        }
        Ok(())
    }

    fn validate_layout(&self) -> Result<(), SidecarIssue> {
        if self.observation.is_empty() {
            return Err(issue("observation", "is empty"));
        }
        for (i, b) in self.observation.iter().enumerate() {
            let at = |f: &str| format!("observation[{i}].{f}");
            if b.name.is_empty() {
                return Err(issue(at("name"), "is empty"));
            }
            if self.observation[..i].iter().any(|o| o.name == b.name) {
                return Err(issue(at("name"), format!("{:?} appears twice", b.name)));
            }
            if b.count == 0 {
                return Err(issue(at("count"), "is 0"));
            }
            if !(b.low.is_finite() && b.high.is_finite() && b.low <= b.high) {
                return Err(issue(
                    at("low"),
                    format!("[{}, {}] is not a finite range", b.low, b.high),
                ));
            }
        }
        let total: usize = self.observation.iter().map(|b| b.count).sum();
        if total != self.input.size {
            return Err(issue(
                "observation",
                format!("counts sum to {total}, input.size is {}", self.input.size),
            ));
        }
        let canonical: &[(&str, usize)] = match self.kind {
            PolicyKind::Search => &[
                ("hazard", HAZARD_RAYS),
                ("sector", SECTORS),
                ("velocity", 3),
            ],
            PolicyKind::Transit => &[
                ("hazard", HAZARD_RAYS),
                ("sector", SECTORS),
                ("bearing", 1),
                ("velocity", 3),
            ],
            PolicyKind::Global => &[],
        };
        if !canonical.is_empty() {
            let got: Vec<(&str, usize)> = self
                .observation
                .iter()
                .map(|b| (b.name.as_str(), b.count))
                .collect();
            if got != canonical {
                return Err(issue(
                    "observation",
                    format!(
                        "layout is {got:?}, a {} observation is {canonical:?} (SPEC.md)",
                        self.kind.as_str()
                    ),
                ));
            }
        }
        Ok(())
    }
}

fn block(name: &str, count: usize, low: f64, high: f64) -> ObservationBlock {
    ObservationBlock {
        name: name.to_string(),
        count,
        low,
        high,
    }
}

/// Diagonal of a full 10 m x 10 m room: the largest sector distance (SPEC.md).
pub const SECTOR_MAX_M: f64 = 14.142136;

/// The search observation layout (SPEC.md): hazards 0..6 m, sectors, body velocities.
pub fn search_layout() -> Vec<ObservationBlock> {
    vec![
        block("hazard", HAZARD_RAYS, 0.0, 6.0),
        block("sector", SECTORS, 0.0, SECTOR_MAX_M),
        block("velocity", 3, -0.5, 0.5),
    ]
}

/// The transit observation layout (SPEC.md): hazards clipped to 2.5 m, sectors, bearing, velocities.
pub fn transit_layout() -> Vec<ObservationBlock> {
    vec![
        block("hazard", HAZARD_RAYS, 0.0, 2.5),
        block("sector", SECTORS, 0.0, SECTOR_MAX_M),
        block("bearing", 1, -std::f64::consts::PI, std::f64::consts::PI),
        block("velocity", 3, -0.5, 0.5),
    ]
}

impl Sidecar {
    /// A sidecar for a new policy: format, input (`obs`, sized by `observation`), output
    /// (`action` with bounds +-0.25 for local kinds, `logits` of `output_size` for global).
    /// `onnx` and `sha256` are left empty for [`crate::build::write_policy_pair`] to fill;
    /// search policies get `room_kinds = [general]`; `training` and `evaluation` are null; no
    /// `state` (set [`Sidecar::state`] for a recurrent policy).
    pub fn template(
        kind: PolicyKind,
        name: &str,
        observation: Vec<ObservationBlock>,
        output_size: usize,
    ) -> Self {
        let local = kind.is_local();
        Sidecar {
            format: FORMAT.to_string(),
            name: name.to_string(),
            kind,
            onnx: String::new(),
            sha256: String::new(),
            input: InputSpec {
                name: "obs".into(),
                size: observation.iter().map(|b| b.count).sum(),
            },
            output: OutputSpec {
                name: if local { "action" } else { "logits" }.into(),
                size: if local { LOCAL_ACTION_LEN } else { output_size },
                low: local.then_some(-LOCAL_ACTION_BOUND),
                high: local.then_some(LOCAL_ACTION_BOUND),
            },
            observation,
            state: None,
            room_kinds: if kind == PolicyKind::Search {
                vec![RoomKind::General]
            } else {
                Vec::new()
            },
            training: Value::Null,
            evaluation: Value::Null,
        }
    }
}
