//! Golden actions: fixed observations of a policy and its exact outputs, as f32 bit patterns,
//! kept beside the shipped policies in `policies/golden/NAME.json` (docs/policy-format.md,
//! "Deterministic inference").
//!
//! The exact inference path promises the same bits on every CPU; a golden file is how that
//! promise is checked: the test `crates/policy/tests/golden.rs` runs every shipped policy on its
//! golden observations and fails on any bit of drift. `cargo run -p scoutflow-policy
//! --example golden` writes the files (after a policy is retrained, or when the exact path's
//! arithmetic is changed on purpose).

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::PolicyError;
use crate::exact::Inference;
use crate::runtime::{Policy, sha256_hex};
use crate::sidecar::Sidecar;

/// The `format` of a golden file.
pub const FORMAT: &str = "scoutflow-policy-golden/1";

/// The command that writes the golden files (recorded in each).
pub const COMMAND: &str = "cargo run -p scoutflow-policy --example golden";

/// A vector of f32 values: the bits (8 hex digits each, authoritative) and the decimal values
/// beside them (for people; never read back as numbers that matter).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bits {
    /// `f32::to_bits` of each value, as 8 lower-case hex digits.
    pub bits: Vec<String>,
    /// The same values in decimal.
    pub values: Vec<f32>,
}

impl Bits {
    /// The bits and decimal values of `values`.
    pub fn of(values: &[f32]) -> Self {
        Self {
            bits: values
                .iter()
                .map(|v| format!("{:08x}", v.to_bits()))
                .collect(),
            values: values.to_vec(),
        }
    }

    /// The values the bits hold, or which entry is not 8 hex digits.
    pub fn decode(&self) -> Result<Vec<f32>, String> {
        self.bits
            .iter()
            .enumerate()
            .map(|(i, b)| {
                if b.len() != 8 {
                    return Err(format!("bits[{i}] {b:?} is not 8 hex digits"));
                }
                u32::from_str_radix(b, 16)
                    .map(f32::from_bits)
                    .map_err(|_| format!("bits[{i}] {b:?} is not 8 hex digits"))
            })
            .collect()
    }
}

/// One golden observation and what the policy gave for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Where the observation comes from (`uniform 3`, `lowest`, `case1-empty room 0 pose 2`).
    pub source: String,
    /// The observation (`input.size` values).
    pub obs: Bits,
    /// A recurrent policy's state before the step (`state.size` values).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<Bits>,
    /// The policy's output (`output.size` values).
    pub output: Bits,
    /// A recurrent policy's next state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state_out: Option<Bits>,
}

/// A golden file: `policies/golden/NAME.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Golden {
    /// Exactly [`FORMAT`].
    pub format: String,
    /// The policy's name (the sidecar's `name`).
    pub policy: String,
    /// The sha256 of the ONNX file the outputs were computed from.
    pub onnx_sha256: String,
    /// The engine that computed them: always `"exact"`.
    pub inference: String,
    /// How the file was written ([`COMMAND`]).
    pub command: String,
    /// The observations and outputs.
    pub cases: Vec<Case>,
}

/// Why a golden file could not be made or read.
#[derive(Debug, thiserror::Error)]
pub enum GoldenError {
    /// The policy could not be loaded on the exact path or could not act.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The golden file is missing or unreadable.
    #[error("golden file {}: {source}", .path.display())]
    Io {
        /// The golden file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The golden file is not a golden file of this format.
    #[error("golden file {}: {reason}", .path.display())]
    Invalid {
        /// The golden file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

impl Golden {
    /// Runs `policy` (which must be on the exact path) on `observations`; a recurrent policy's
    /// state is carried from one observation to the next, from zeros (so the cases are one
    /// rollout).
    pub fn compute(
        policy: &Policy,
        observations: &[(String, Vec<f32>)],
    ) -> Result<Self, GoldenError> {
        if policy.inference() != Inference::Exact {
            return Err(PolicyError::NotExact {
                path: policy.onnx_path().to_path_buf(),
                op: "(policy)".into(),
                reason: policy
                    .fallback_reason()
                    .unwrap_or("it runs on tract")
                    .to_string(),
            }
            .into());
        }
        let bytes = std::fs::read(policy.onnx_path()).map_err(|source| GoldenError::Io {
            path: policy.onnx_path().to_path_buf(),
            source,
        })?;
        let mut state = vec![0.0f32; policy.state_size()];
        let mut cases = Vec::with_capacity(observations.len());
        for (source, obs) in observations {
            let (output, next) = policy.act_with_state(obs, &state)?;
            let recurrent = policy.is_recurrent();
            cases.push(Case {
                source: source.clone(),
                obs: Bits::of(obs),
                state: recurrent.then(|| Bits::of(&state)),
                output: Bits::of(&output),
                state_out: recurrent.then(|| Bits::of(&next)),
            });
            state = next;
        }
        Ok(Self {
            format: FORMAT.into(),
            policy: policy.name().into(),
            onnx_sha256: sha256_hex(&bytes),
            inference: Inference::Exact.as_str().into(),
            command: COMMAND.into(),
            cases,
        })
    }

    /// Reads and parses a golden file.
    pub fn read(path: &Path) -> Result<Self, GoldenError> {
        let text = std::fs::read_to_string(path).map_err(|source| GoldenError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let invalid = |reason: String| GoldenError::Invalid {
            path: path.to_path_buf(),
            reason,
        };
        let golden: Self = serde_json::from_str(&text).map_err(|e| invalid(e.to_string()))?;
        if golden.format != FORMAT {
            return Err(invalid(format!(
                "format is {:?}, expected {FORMAT:?}",
                golden.format
            )));
        }
        Ok(golden)
    }

    /// The file's text: one line per vector, so a diff shows which case moved.
    pub fn to_json(&self) -> String {
        let mut s = String::from("{\n");
        let _ = writeln!(s, "  \"format\": {},", js(&self.format));
        let _ = writeln!(s, "  \"policy\": {},", js(&self.policy));
        let _ = writeln!(s, "  \"onnx_sha256\": {},", js(&self.onnx_sha256));
        let _ = writeln!(s, "  \"inference\": {},", js(&self.inference));
        let _ = writeln!(s, "  \"command\": {},", js(&self.command));
        s.push_str("  \"cases\": [\n");
        for (i, c) in self.cases.iter().enumerate() {
            s.push_str("    {\n");
            let _ = write!(s, "      \"source\": {}", js(&c.source));
            let vectors = [
                ("obs", Some(&c.obs)),
                ("state", c.state.as_ref()),
                ("output", Some(&c.output)),
                ("state_out", c.state_out.as_ref()),
            ];
            for (name, v) in vectors {
                if let Some(v) = v {
                    let _ = write!(
                        s,
                        ",\n      \"{name}\": {{\"bits\": {}, \"values\": {}}}",
                        js(&v.bits),
                        js(&v.values)
                    );
                }
            }
            s.push_str("\n    }");
            s.push_str(if i + 1 < self.cases.len() {
                ",\n"
            } else {
                "\n"
            });
        }
        s.push_str("  ]\n}\n");
        s
    }

    /// Runs `policy` on every case (from the case's own state) and lists every output or
    /// state value whose bits differ from the file's, naming the policy, the case and both
    /// values; also a policy not on the exact path, another sha256, or other sizes. Empty
    /// when the policy reproduces the file bit for bit.
    pub fn check(&self, policy: &Policy) -> Vec<String> {
        let name = policy.name();
        let mut drift = Vec::new();
        if policy.inference() != Inference::Exact {
            drift.push(format!(
                "policy {name}: runs on tract, not on the exact path ({})",
                policy.fallback_reason().unwrap_or("tract asked for")
            ));
            return drift;
        }
        match std::fs::read(policy.onnx_path()) {
            Ok(bytes) if sha256_hex(&bytes) != self.onnx_sha256 => drift.push(format!(
                "policy {name}: the golden file was written for ONNX sha256 {} but the file is {}; \
                 rewrite it with `{COMMAND}` if the policy was retrained",
                self.onnx_sha256,
                sha256_hex(&bytes)
            )),
            Ok(_) => {}
            Err(e) => drift.push(format!("policy {name}: cannot read the ONNX file: {e}")),
        }
        if self.policy != name {
            drift.push(format!(
                "policy {name}: the golden file names policy {:?}",
                self.policy
            ));
        }
        for (i, case) in self.cases.iter().enumerate() {
            let at = format!("policy {name} case {i} ({})", case.source);
            let decode = |what: &str, b: Option<&Bits>| -> Result<Vec<f32>, String> {
                match b {
                    Some(b) => b.decode().map_err(|e| format!("{at}: {what}: {e}")),
                    None => Ok(Vec::new()),
                }
            };
            let inputs = decode("obs", Some(&case.obs)).and_then(|obs| {
                let state = match &case.state {
                    Some(s) => decode("state", Some(s))?,
                    None => vec![0.0; policy.state_size()],
                };
                let want = decode("output", Some(&case.output))?;
                let want_state = decode("state_out", case.state_out.as_ref())?;
                Ok((obs, state, want, want_state))
            });
            let (obs, state, want, want_state) = match inputs {
                Ok(v) => v,
                Err(e) => {
                    drift.push(e);
                    continue;
                }
            };
            let (got, got_state) = match policy.act_with_state(&obs, &state) {
                Ok(v) => v,
                Err(e) => {
                    drift.push(format!("{at}: {e}"));
                    continue;
                }
            };
            let mut compare = |what: &str, want: &[f32], got: &[f32]| {
                if want.len() != got.len() {
                    drift.push(format!(
                        "{at}: {what} has {} values, the golden file {}",
                        got.len(),
                        want.len()
                    ));
                    return;
                }
                for (k, (w, g)) in want.iter().zip(got).enumerate() {
                    if w.to_bits() != g.to_bits() {
                        drift.push(format!(
                            "{at}: {what}[{k}] is {:08x} ({g:e}), golden {:08x} ({w:e})",
                            g.to_bits(),
                            w.to_bits()
                        ));
                    }
                }
            };
            compare("output", &want, &got);
            if case.state_out.is_some() || policy.is_recurrent() {
                compare("state_out", &want_state, &got_state);
            }
        }
        drift
    }
}

/// JSON text of one value of a golden file (strings and numbers: never fails).
fn js<T: Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "null".into())
}

/// `count` observations drawn uniformly within the sidecar's observation ranges (each block's
/// `low..high`), from a fixed generator seeded by `seed`: the same values on every machine.
pub fn uniform_observations(sidecar: &Sidecar, count: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut state = seed ^ 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        // splitmix64
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    (0..count)
        .map(|_| {
            sidecar
                .observation
                .iter()
                .flat_map(|b| std::iter::repeat_n((b.low, b.high), b.count))
                .map(|(low, high)| {
                    let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
                    (low + (high - low) * u) as f32
                })
                .collect()
        })
        .collect()
}

/// Each block's `low` (the first) and `high` (the second) values: the edges of the ranges.
pub fn edge_observations(sidecar: &Sidecar) -> [Vec<f32>; 2] {
    let at = |pick: fn(f64, f64) -> f64| {
        sidecar
            .observation
            .iter()
            .flat_map(|b| std::iter::repeat_n(pick(b.low, b.high) as f32, b.count))
            .collect()
    };
    [at(|l, _| l), at(|_, h| h)]
}
