//! Shared helpers of the policy runtime's integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use scoutflow_policy::Sidecar;
use scoutflow_policy::build::{DenseLayer, Head, mlp_onnx, write_policy_pair};
use scoutflow_policy::sidecar::{PolicyKind, search_layout};

/// Name of the torch-exported fixture.
pub const TORCH_NAME: &str = "search-mlp-torch";
/// Name of the Rust-written fixture.
pub const RUST_NAME: &str = "search-linear-rust";

/// `tests/policies/` of the repository.
pub fn fixtures_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/policies")
}

/// A fresh, empty temporary directory for one test.
pub fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scoutflow-policy-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The Rust fixture's weights: `W[j][i] = ((3 i + 7 j) mod 11 - 5) / 100`.
pub fn linear_weight(j: usize, i: usize) -> f32 {
    (((3 * i + 7 * j) % 11) as f32 - 5.0) / 100.0
}

/// The Rust fixture's biases.
pub const LINEAR_BIAS: [f32; 3] = [0.1, -0.2, 0.05];

/// The Rust fixture's ONNX bytes: a 47-3 linear layer, then clip(-1, 1) * 0.25.
pub fn linear_onnx() -> Vec<u8> {
    let weights = (0..3)
        .flat_map(|j| (0..47).map(move |i| linear_weight(j, i)))
        .collect();
    let layer = DenseLayer {
        inputs: 47,
        outputs: 3,
        weights,
        bias: LINEAR_BIAS.to_vec(),
    };
    mlp_onnx("obs", "action", &[layer], Head::ClipScale { scale: 0.25 }).unwrap()
}

/// The Rust fixture's sidecar (onnx and sha256 are filled when written).
pub fn linear_sidecar() -> Sidecar {
    let mut s = Sidecar::template(PolicyKind::Search, RUST_NAME, search_layout(), 3);
    s.training = serde_json::json!({
        "algorithm": "none (hand-set weights, a test fixture)",
        "command": "SCOUTFLOW_REGEN_FIXTURES=1 cargo test -p scoutflow-policy --test fixtures",
    });
    s
}

/// Writes the Rust fixture pair into `dir`; returns the ONNX path.
pub fn write_linear(dir: &Path) -> PathBuf {
    write_policy_pair(dir, &linear_sidecar(), &linear_onnx()).unwrap()
}

/// Copies the pair `NAME.onnx` + `NAME.json` from the fixtures into `dir`; returns the ONNX path.
pub fn copy_fixture(name: &str, dir: &Path) -> PathBuf {
    for ext in ["onnx", "json"] {
        let file = format!("{name}.{ext}");
        std::fs::copy(fixtures_dir().join(&file), dir.join(&file)).unwrap();
    }
    dir.join(format!("{name}.onnx"))
}

/// `expected.json`: the observations and, per fixture, onnxruntime's outputs.
pub struct Expected {
    pub observations: Vec<Vec<f32>>,
    pub json: serde_json::Value,
}

impl Expected {
    pub fn load() -> Self {
        let text = std::fs::read_to_string(fixtures_dir().join("expected.json")).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let observations = rows(&json["observations"]);
        Self { observations, json }
    }

    /// onnxruntime's outputs for fixture `name`, if stored.
    pub fn onnxruntime(&self, name: &str) -> Option<Vec<Vec<f32>>> {
        self.json.get(name).map(|f| rows(&f["onnxruntime"]))
    }
}

fn rows(v: &serde_json::Value) -> Vec<Vec<f32>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect()
        })
        .collect()
}

/// Largest absolute difference between two equally long slices.
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}
