//! The deterministic inference path: every shipped policy runs on it and agrees with tract
//! within 1e-5; each supported operator (and the GRU cell the trainer exports in plain
//! operators) agrees with tract; an unsupported operator falls back to tract and says so;
//! batches give the same bits as single rows; broken files never panic.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::f32::consts::PI;
use std::path::{Path, PathBuf};

use common::*;
use prost::Message;
use scoutflow_policy::golden::uniform_observations;
use scoutflow_policy::sidecar::{ObservationBlock, PolicyKind, search_layout};
use scoutflow_policy::{Inference, Policy, PolicyError, Sidecar, StateSpec, sha256_hex};
use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::{Dimension, dimension};

/// Largest accepted |exact - tract|.
const TOLERANCE: f32 = 1e-5;

fn shipped() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../policies");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "onnx"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    files
}

/// 260 draws within the sidecar's ranges and 40 from a range twice as wide (saturation).
fn observations(sidecar: &Sidecar) -> Vec<f32> {
    let mut wide = sidecar.clone();
    for b in &mut wide.observation {
        let half = (b.high - b.low) / 2.0;
        b.low -= half;
        b.high += half;
    }
    let mut rows = uniform_observations(sidecar, 260, 1);
    rows.extend(uniform_observations(&wide, 40, 2));
    rows.concat()
}

/// Largest |a - b| / max(1, |b|).
fn max_rel_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f32::max)
}

fn assert_same_bits(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.to_bits(), y.to_bits(), "{what}: value {i}: {x} vs {y}");
    }
}

#[test]
fn every_shipped_policy_runs_exact_and_matches_tract() {
    let mut report = Vec::new();
    for path in shipped().iter().chain(&[
        fixtures_dir().join(format!("{TORCH_NAME}.onnx")),
        fixtures_dir().join(format!("{RUST_NAME}.onnx")),
    ]) {
        let exact = Policy::load(path).unwrap();
        assert_eq!(
            exact.inference(),
            Inference::Exact,
            "{}: {:?}",
            path.display(),
            exact.fallback_reason()
        );
        assert_eq!(exact.fallback_reason(), None);
        let tract = Policy::load_with(path, Inference::Tract).unwrap();
        assert_eq!(tract.inference(), Inference::Tract);
        assert_eq!(tract.fallback_reason(), None);

        let obs = observations(exact.sidecar());
        let n = exact.input_size();
        let batch = obs.len() / n;
        let ours = exact.act_batch(&obs, batch).unwrap();
        let theirs = tract.act_batch(&obs, batch).unwrap();
        let diff = max_abs_diff(&ours, &theirs);
        assert!(
            diff <= TOLERANCE,
            "{}: exact and tract differ by {diff:e}",
            exact.name()
        );
        // Row by row: the same bits as the batch on the exact path; tract's batch-1 plan too
        // agrees within the tolerance.
        let k = exact.output_size();
        for (i, row) in obs.chunks_exact(n).enumerate().step_by(7) {
            let one = exact.act(row).unwrap();
            assert_same_bits(&one, &ours[i * k..(i + 1) * k], exact.name());
            let t = tract.act(row).unwrap();
            assert!(
                max_abs_diff(&one, &t) <= TOLERANCE,
                "{}: row {i}",
                exact.name()
            );
        }
        report.push(format!(
            "{:32} {batch} observations, max |exact - tract| {diff:.2e}",
            exact.name()
        ));
    }
    println!("{}", report.join("\n"));
}

// --- graphs written here ---------------------------------------------------------------------

fn info(name: &str, features: usize) -> pb::ValueInfoProto {
    let dim = |value| Dimension {
        value: Some(value),
        ..Default::default()
    };
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: 1,
                shape: Some(pb::TensorShapeProto {
                    dim: vec![
                        dim(dimension::Value::DimParam("batch".into())),
                        dim(dimension::Value::DimValue(features as i64)),
                    ],
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn f32s(name: &str, dims: &[i64], data: Vec<f32>) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: 1,
        float_data: data,
        ..Default::default()
    }
}

/// An int64 tensor in `raw_data`, as torch writes them.
fn i64s(name: &str, data: &[i64]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: vec![data.len() as i64],
        data_type: 7,
        raw_data: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ..Default::default()
    }
}

#[derive(Clone)]
enum A {
    Int(&'static str, i64),
    Float(&'static str, f32),
    Tensor(&'static str, Box<pb::TensorProto>),
}

fn attribute(a: A) -> pb::AttributeProto {
    use pb::attribute_proto::AttributeType as T;
    match a {
        A::Int(name, i) => pb::AttributeProto {
            name: name.into(),
            r#type: T::Int as i32,
            i,
            ..Default::default()
        },
        A::Float(name, f) => pb::AttributeProto {
            name: name.into(),
            r#type: T::Float as i32,
            f,
            ..Default::default()
        },
        A::Tensor(name, t) => pb::AttributeProto {
            name: name.into(),
            r#type: T::Tensor as i32,
            t: Some(*t),
            ..Default::default()
        },
    }
}

/// A graph under construction.
#[derive(Default)]
struct Graph {
    nodes: Vec<pb::NodeProto>,
    inits: Vec<pb::TensorProto>,
    seed: u64,
}

impl Graph {
    fn op(&mut self, op: &str, inputs: &[&str], output: &str, attrs: Vec<A>) -> String {
        self.nodes.push(pb::NodeProto {
            op_type: op.into(),
            name: format!("/{op}_{}", self.nodes.len()),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            attribute: attrs.into_iter().map(attribute).collect(),
            ..Default::default()
        });
        output.into()
    }

    fn init(&mut self, t: pb::TensorProto) -> String {
        let name = t.name.clone();
        self.inits.push(t);
        name
    }

    fn next(&mut self) -> f32 {
        self.seed = self
            .seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    fn random(&mut self, name: &str, dims: &[i64], scale: f32) -> String {
        let n: i64 = dims.iter().product();
        let data = (0..n).map(|_| self.next() * scale).collect();
        self.init(f32s(name, dims, data))
    }

    /// A torch-style linear layer (`transB = 1`) from `x` (k values) to `n` values.
    fn linear(&mut self, x: &str, k: usize, n: usize, out: &str) -> String {
        let w = self.random(
            &format!("{out}.weight"),
            &[n as i64, k as i64],
            1.0 / (k as f32).sqrt(),
        );
        let b = self.random(&format!("{out}.bias"), &[n as i64], 0.3);
        self.op("Gemm", &[x, &w, &b], out, vec![A::Int("transB", 1)])
    }

    fn scalar(&mut self, name: &str, v: f32) -> String {
        let t = f32s(name, &[], vec![v]);
        self.op("Constant", &[], name, vec![A::Tensor("value", Box::new(t))])
    }

    /// `x[:, start..end]`, Slice with constant int64 inputs (the TorchScript export's form).
    fn slice(&mut self, x: &str, start: i64, end: i64, out: &str) -> String {
        let s = self.init(i64s(&format!("{out}.starts"), &[start]));
        let e = self.init(i64s(&format!("{out}.ends"), &[end]));
        let a = self.init(i64s(&format!("{out}.axes"), &[1]));
        let st = self.init(i64s(&format!("{out}.steps"), &[1]));
        self.op("Slice", &[x, &s, &e, &a, &st], out, vec![])
    }

    fn encode(self, inputs: Vec<pb::ValueInfoProto>, outputs: Vec<pb::ValueInfoProto>) -> Vec<u8> {
        pb::ModelProto {
            ir_version: 8,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: 17,
            }],
            producer_name: "scoutflow-policy tests".into(),
            graph: Some(pb::GraphProto {
                name: "test".into(),
                node: self.nodes,
                initializer: self.inits,
                input: inputs,
                output: outputs,
                ..Default::default()
            }),
            ..Default::default()
        }
        .encode_to_vec()
    }
}

/// Writes a global policy pair (`obs` of `n` values in -2..2, `logits` of `k`).
fn write_global(dir: &Path, name: &str, n: usize, k: usize, graph: Graph) -> PathBuf {
    let layout = vec![ObservationBlock {
        name: "x".into(),
        count: n,
        low: -2.0,
        high: 2.0,
    }];
    let sidecar = Sidecar::template(PolicyKind::Global, name, layout, k);
    let bytes = graph.encode(vec![info("obs", n)], vec![info("logits", k)]);
    scoutflow_policy::build::write_policy_pair(dir, &sidecar, &bytes).unwrap()
}

fn compare_with_tract(path: &Path) -> f32 {
    let exact = Policy::load(path).unwrap();
    assert_eq!(
        exact.inference(),
        Inference::Exact,
        "{}: {:?}",
        path.display(),
        exact.fallback_reason()
    );
    let tract = Policy::load_with(path, Inference::Tract).unwrap();
    let obs = observations(exact.sidecar());
    let batch = obs.len() / exact.input_size();
    let ours = exact.act_batch(&obs, batch).unwrap();
    let theirs = tract.act_batch(&obs, batch).unwrap();
    let diff = max_rel_diff(&ours, &theirs);
    assert!(diff <= TOLERANCE, "{}: differ by {diff:e}", path.display());
    diff
}

/// One small graph per operator form the exact path supports, each compared with tract.
#[test]
fn each_supported_operator_matches_tract() {
    type Build = Box<dyn Fn(&mut Graph) -> String>;
    let n = 6;
    let cases: Vec<(&str, usize, Build)> = vec![
        (
            "tanh-relu",
            5,
            Box::new(|g: &mut Graph| {
                let h = g.linear("obs", 6, 5, "l0");
                let t = g.op("Tanh", &[&h], "t", vec![]);
                let r = g.op("Relu", &[&h], "r", vec![]);
                g.op("Add", &[&t, &r], "logits", vec![])
            }),
        ),
        (
            "leaky-sigmoid",
            5,
            Box::new(|g: &mut Graph| {
                let h = g.linear("obs", 6, 5, "l0");
                let l = g.op("LeakyRelu", &[&h], "l", vec![A::Float("alpha", 0.2)]);
                g.op("Sigmoid", &[&l], "logits", vec![])
            }),
        ),
        (
            "exp-log-abs-sqrt",
            6,
            Box::new(|g: &mut Graph| {
                let a = g.op("Abs", &["obs"], "a", vec![]);
                let one = g.scalar("one", 1.0);
                let a1 = g.op("Add", &[&a, &one], "a1", vec![]);
                let l = g.op("Log", &[&a1], "l", vec![]);
                let s = g.op("Sqrt", &[&a], "s", vec![]);
                let e = g.op("Exp", &[&l], "e", vec![]);
                let ls = g.op("Sub", &[&s, &e], "ls", vec![]);
                g.op("Neg", &[&ls], "logits", vec![])
            }),
        ),
        (
            "div-reciprocal",
            6,
            Box::new(|g: &mut Graph| {
                let a = g.op("Abs", &["obs"], "a", vec![]);
                let half = g.scalar("half", 0.5);
                let d = g.op("Add", &[&a, &half], "d", vec![]);
                let r = g.op("Reciprocal", &[&d], "r", vec![]);
                let c = g.random("c", &[6], 2.0);
                let q = g.op("Div", &["obs", &c], "q", vec![]);
                let three = g.scalar("three", 3.0);
                let p = g.op("Div", &[&three, &d], "p", vec![]);
                let s = g.op("Add", &[&r, &q], "s", vec![]);
                g.op("Sub", &[&s, &p], "logits", vec![])
            }),
        ),
        (
            "matmul",
            4,
            Box::new(|g: &mut Graph| {
                let w = g.random("w", &[6, 4], 0.5);
                g.op("MatMul", &["obs", &w], "logits", vec![])
            }),
        ),
        (
            "gemm-alpha-beta-transb0-scalar-bias",
            4,
            Box::new(|g: &mut Graph| {
                let w = g.random("w", &[6, 4], 0.5);
                let b = g.random("b", &[1], 1.0);
                g.op(
                    "Gemm",
                    &["obs", &w, &b],
                    "logits",
                    vec![A::Float("alpha", 0.5), A::Float("beta", 2.0)],
                )
            }),
        ),
        (
            "gemm-no-bias-wide",
            40,
            Box::new(|g: &mut Graph| {
                let w = g.random("w", &[40, 6], 0.5);
                g.op("Gemm", &["obs", &w], "logits", vec![A::Int("transB", 1)])
            }),
        ),
        (
            "gather-flatten-identity",
            3,
            Box::new(|g: &mut Graph| {
                let f = g.op("Flatten", &["obs"], "f", vec![A::Int("axis", 1)]);
                let i = g.op("Identity", &[&f], "i", vec![]);
                let idx = g.init(i64s("idx", &[5, 0, -2]));
                g.op("Gather", &[&i, &idx], "logits", vec![A::Int("axis", 1)])
            }),
        ),
        (
            "slice-negative-step",
            3,
            Box::new(|g: &mut Graph| {
                let s = g.init(i64s("s", &[-1]));
                let e = g.init(i64s("e", &[i64::MIN]));
                let a = g.init(i64s("a", &[-1]));
                let st = g.init(i64s("st", &[-2]));
                g.op("Slice", &["obs", &s, &e, &a, &st], "logits", vec![])
            }),
        ),
        (
            "broadcast-column-concat",
            13,
            Box::new(|g: &mut Graph| {
                let c0 = g.slice("obs", 0, 1, "c0");
                let sum = g.op("Add", &["obs", &c0], "sum", vec![]);
                let prod = g.op("Mul", &[&c0, "obs"], "prod", vec![]);
                g.op(
                    "Concat",
                    &[&sum, &prod, &c0],
                    "logits",
                    vec![A::Int("axis", 1)],
                )
            }),
        ),
        (
            "folded-constants-row-broadcast",
            6,
            Box::new(|g: &mut Graph| {
                let a = g.random("a", &[1, 6], 1.0);
                let b = g.random("b", &[1, 6], 1.0);
                let ab = g.op("Mul", &[&a, &b], "ab", vec![]);
                let t = g.op("Tanh", &[&ab], "tab", vec![]);
                g.op("Sub", &["obs", &t], "logits", vec![])
            }),
        ),
        (
            "sin-cos-large",
            12,
            Box::new(|g: &mut Graph| {
                let k = g.scalar("k", 100.0 * PI);
                let p = g.op("Mul", &["obs", &k], "p", vec![]);
                let s = g.op("Sin", &[&p], "s", vec![]);
                let c = g.op("Cos", &[&p], "c", vec![]);
                g.op("Concat", &[&s, &c], "logits", vec![A::Int("axis", -1)])
            }),
        ),
        (
            "clip-one-sided",
            6,
            Box::new(|g: &mut Graph| {
                let lo = g.scalar("lo", -0.5);
                g.op("Clip", &["obs", &lo, ""], "logits", vec![])
            }),
        ),
        (
            "clip-min-above-max",
            6,
            Box::new(|g: &mut Graph| {
                let (lo, hi) = (g.scalar("lo", 0.5), g.scalar("hi", -0.5));
                g.op("Clip", &["obs", &lo, &hi], "logits", vec![])
            }),
        ),
    ];
    let dir = temp_dir("ops");
    for (name, k, build) in cases {
        let mut g = Graph {
            seed: name.len() as u64,
            ..Default::default()
        };
        let out = build(&mut g);
        assert_eq!(out, "logits");
        let path = write_global(&dir, name, n, k, g);
        let diff = compare_with_tract(&path);
        println!("{name:40} max relative |exact - tract| {diff:.2e}");
    }
}

/// The recurrent imitator as `scoutflow.memory` exports it: normalisation, periodic ray
/// features, a tanh encoder, the GRU cell in plain operators (Gemm, Slice, Sigmoid, Tanh, Mul,
/// `1 - z`), a head on `[e, h']`, then the target-velocity step. State carried over 20 steps.
#[test]
fn gru_cell_in_plain_operators_runs_exact_and_matches_tract() {
    let m = 8;
    let mut g = Graph {
        seed: 7,
        ..Default::default()
    };
    let mean = g.random("normalizer.mean", &[47], 2.0);
    let inv_std = g.random("normalizer.inv_std", &[47], 1.0);
    let c = g.op("Sub", &["obs", &mean], "/normalizer/Sub", vec![]);
    let x = g.op("Mul", &[&c, &inv_std], "/normalizer/Mul", vec![]);
    let (lo, hi) = (g.scalar("lo", -10.0), g.scalar("hi", 10.0));
    let x = g.op("Clip", &[&x, &lo, &hi], "/normalizer/Clip", vec![]);
    let rays = g.slice("obs", 0, 36, "/Slice");
    let k = g.scalar("period", 2.0 * PI / 1.0);
    let phase = g.op("Mul", &[&rays, &k], "/Mul", vec![]);
    let s = g.op("Sin", &[&phase], "/Sin", vec![]);
    let co = g.op("Cos", &[&phase], "/Cos", vec![]);
    let feats = g.op("Concat", &[&x, &s, &co], "/Concat", vec![A::Int("axis", 1)]);
    let e = g.linear(&feats, 47 + 72, 16, "encoder");
    let e = g.op("Tanh", &[&e], "/Tanh", vec![]);
    let gi = g.linear(&e, 16, 3 * m, "gru.ih");
    let gh = g.linear("state", m, 3 * m, "gru.hh");
    let m_ = m as i64;
    let gi_r = g.slice(&gi, 0, m_, "gi_r");
    let gi_z = g.slice(&gi, m_, 2 * m_, "gi_z");
    let gi_n = g.slice(&gi, 2 * m_, i64::MAX, "gi_n");
    let gh_r = g.slice(&gh, 0, m_, "gh_r");
    let gh_z = g.slice(&gh, m_, 2 * m_, "gh_z");
    let gh_n = g.slice(&gh, 2 * m_, 3 * m_, "gh_n");
    let r = g.op("Add", &[&gi_r, &gh_r], "r0", vec![]);
    let r = g.op("Sigmoid", &[&r], "r", vec![]);
    let z = g.op("Add", &[&gi_z, &gh_z], "z0", vec![]);
    let z = g.op("Sigmoid", &[&z], "z", vec![]);
    let rn = g.op("Mul", &[&r, &gh_n], "rn", vec![]);
    let nn = g.op("Add", &[&gi_n, &rn], "n0", vec![]);
    let nn = g.op("Tanh", &[&nn], "n", vec![]);
    let one = g.scalar("one", 1.0);
    let omz = g.op("Sub", &[&one, &z], "1-z", vec![]);
    let a = g.op("Mul", &[&omz, &nn], "(1-z)n", vec![]);
    let b = g.op("Mul", &[&z, "state"], "zh", vec![]);
    let h = g.op("Add", &[&a, &b], "state_out", vec![]);
    let cat = g.op("Concat", &[&e, &h], "head.in", vec![A::Int("axis", 1)]);
    let h1 = g.linear(&cat, 16 + m, 32, "head.0");
    let h1 = g.op("Tanh", &[&h1], "head.1", vec![]);
    let raw = g.linear(&h1, 32, 3, "head.2");
    let (m1, p1) = (g.scalar("m1", -1.0), g.scalar("p1", 1.0));
    let goal = g.op("Clip", &[&raw, &m1, &p1], "goal0", vec![]);
    let half = g.scalar("target", 0.5);
    let goal = g.op("Mul", &[&goal, &half], "goal", vec![]);
    let vel = g.slice("obs", 44, 47, "vel");
    let step = g.op("Sub", &[&goal, &vel], "step0", vec![]);
    let gain = g.scalar("gain", 0.35);
    let step = g.op("Mul", &[&step, &gain], "step", vec![]);
    let (lo, hi) = (g.scalar("alo", -0.25), g.scalar("ahi", 0.25));
    g.op("Clip", &[&step, &lo, &hi], "action", vec![]);
    let bytes = g.encode(
        vec![info("obs", 47), info("state", m)],
        vec![info("action", 3), info("state_out", m)],
    );
    let mut sidecar = Sidecar::template(PolicyKind::Search, "search-gru", search_layout(), 3);
    sidecar.state = Some(StateSpec {
        input: "state".into(),
        output: "state_out".into(),
        size: m,
    });
    let dir = temp_dir("gru");
    let path = scoutflow_policy::build::write_policy_pair(&dir, &sidecar, &bytes).unwrap();
    let exact = Policy::load(&path).unwrap();
    assert_eq!(
        exact.inference(),
        Inference::Exact,
        "{:?}",
        exact.fallback_reason()
    );
    let tract = Policy::load_with(&path, Inference::Tract).unwrap();
    let obs = uniform_observations(&sidecar, 20, 3);
    let (mut s_exact, mut s_tract) = (vec![0.0; m], vec![0.0; m]);
    let mut worst = 0.0f32;
    for o in &obs {
        let (a1, n1) = exact.act_with_state(o, &s_exact).unwrap();
        let (a2, n2) = tract.act_with_state(o, &s_tract).unwrap();
        worst = worst
            .max(max_abs_diff(&a1, &a2))
            .max(max_abs_diff(&n1, &n2));
        (s_exact, s_tract) = (n1, n2);
    }
    assert!(
        worst <= TOLERANCE,
        "GRU: exact and tract differ by {worst:e}"
    );
    assert!(
        s_exact.iter().any(|v| v.abs() > 0.05),
        "the state moved: {s_exact:?}"
    );
    // A batch of rows from their own states gives the bits of the rows one by one.
    let states = uniform_observations(&sidecar, 20, 4)
        .into_iter()
        .map(|r| r[..m].iter().map(|v| v / 6.0 - 0.5).collect::<Vec<f32>>())
        .collect::<Vec<_>>();
    let (batch_out, batch_state) = exact
        .act_batch_with_state(&obs.concat(), &states.concat(), 20)
        .unwrap();
    for (i, (o, s)) in obs.iter().zip(&states).enumerate() {
        let (a, n) = exact.act_with_state(o, s).unwrap();
        assert_same_bits(&a, &batch_out[i * 3..(i + 1) * 3], "GRU batch action");
        assert_same_bits(&n, &batch_state[i * m..(i + 1) * m], "GRU batch state");
    }
    println!("GRU cell, 20 steps: max |exact - tract| {worst:.2e}");
}

#[test]
fn an_unsupported_operator_falls_back_to_tract_and_says_which() {
    let dir = temp_dir("fallback");
    let mut g = Graph::default();
    let h = g.linear("obs", 6, 4, "l0");
    g.op("Softmax", &[&h], "logits", vec![A::Int("axis", 1)]);
    let path = write_global(&dir, "global-softmax", 6, 4, g);
    let policy = Policy::load(&path).unwrap();
    assert_eq!(policy.inference(), Inference::Tract);
    assert_eq!(policy.inference().to_string(), "tract");
    let why = policy.fallback_reason().unwrap();
    assert!(why.contains("Softmax"), "{why}");
    // tract runs it: the outputs are a distribution.
    let out = policy.act(&[0.5, -1.0, 0.0, 2.0, 1.0, -0.3]).unwrap();
    assert!((out.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{out:?}");

    match Policy::load_with(&path, Inference::Exact) {
        Err(PolicyError::NotExact {
            op,
            reason,
            path: p,
        }) => {
            assert_eq!(op, "Softmax");
            assert!(reason.contains("not supported"), "{reason}");
            assert_eq!(p, path);
        }
        other => panic!("{other:?}"),
    }
}

/// Random byte flips of the torch fixture, the sidecar's sha256 kept consistent: every load
/// either refuses or gives a policy that acts (or errs) without panicking.
#[test]
fn corrupted_graphs_never_panic() {
    let dir = temp_dir("corrupt");
    let path = copy_fixture(TORCH_NAME, &dir);
    let full = std::fs::read(&path).unwrap();
    let sidecar_path = scoutflow_policy::sidecar_path(&path);
    let sidecar_text = std::fs::read_to_string(&sidecar_path).unwrap();
    let original = sha256_hex(&full);
    let mut state = 99u64;
    let mut next = |n: usize| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize % n
    };
    let (mut loaded, mut exact) = (0, 0);
    for _ in 0..150 {
        let mut bytes = full.clone();
        for _ in 0..1 + next(3) {
            let at = next(bytes.len());
            bytes[at] ^= 1 << next(8);
        }
        std::fs::write(&path, &bytes).unwrap();
        std::fs::write(
            &sidecar_path,
            sidecar_text.replace(&original, &sha256_hex(&bytes)),
        )
        .unwrap();
        if let Ok(p) = Policy::load(&path) {
            loaded += 1;
            exact += usize::from(p.inference() == Inference::Exact);
            let _ = p.act(&[1.0; 47]);
            let _ = p.act_batch(&[1.0; 47 * 3], 3);
        }
    }
    println!("{loaded} of 150 corrupted files loaded, {exact} on the exact path");
}
