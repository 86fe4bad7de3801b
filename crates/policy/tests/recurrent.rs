//! Recurrent local policies: a state input and output beside `obs` and `action`, carried by
//! the caller (or by `OnnxLocalPolicy`), zeros at a room's start, and every disagreement
//! between graph and sidecar refused at load.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::path::{Path, PathBuf};

use common::*;
use prost::Message;
use scoutflow_local_planner::LocalPolicy;
use scoutflow_msg::{BodyVelocity, LocalAction};
use scoutflow_policy::build::{
    DenseLayer, Head, RecurrentCell, mlp_onnx, recurrent_onnx, write_policy_pair,
};
use scoutflow_policy::sidecar::{ObservationBlock, PolicyKind, search_layout};
use scoutflow_policy::{OnnxLocalPolicy, Policy, PolicyError, Sidecar, StateSpec};

const N: usize = 47;
const M: usize = 4;

fn state_spec(size: usize) -> StateSpec {
    StateSpec {
        input: "state".into(),
        output: "state_out".into(),
        size,
    }
}

fn dense(
    inputs: usize,
    outputs: usize,
    f: impl Fn(usize, usize) -> f32,
    bias: &[f32],
) -> DenseLayer {
    DenseLayer {
        inputs,
        outputs,
        weights: (0..outputs)
            .flat_map(|j| (0..inputs).map(move |i| (j, i)))
            .map(|(j, i)| f(j, i))
            .collect(),
        bias: bias.to_vec(),
    }
}

/// `state_out = tanh(W_ih obs + b_ih + W_hh state + b_hh)`, `action = clip(W_o state_out +
/// b_o, -1, 1) * 0.25`; the recurrent weights are large enough that the state matters.
fn cell(m: usize) -> RecurrentCell {
    RecurrentCell {
        input: dense(
            N,
            m,
            |j, i| (((2 * i + 5 * j) % 7) as f32 - 3.0) / 20.0,
            &[0.1, -0.2, 0.3, 0.05, 0.0, 0.0][..m],
        ),
        recurrent: dense(
            m,
            m,
            |j, l| (((j + 2 * l) % 5) as f32 - 2.0) / 2.0,
            &[0.05, 0.1, -0.1, 0.2, 0.0, 0.0][..m],
        ),
        head: dense(
            m,
            3,
            |k, j| (((3 * k + j) % 4) as f32 - 1.5) / 1.5,
            &[0.1, -0.05, 0.0],
        ),
    }
}

fn recurrent_bytes(m: usize) -> Vec<u8> {
    recurrent_onnx(
        "obs",
        "action",
        &state_spec(m),
        &cell(m),
        Head::ClipScale { scale: 0.25 },
    )
    .unwrap()
}

fn recurrent_sidecar(size: Option<usize>) -> Sidecar {
    let mut s = Sidecar::template(PolicyKind::Search, "search-rnn", search_layout(), 3);
    s.state = size.map(state_spec);
    s
}

/// Writes a recurrent graph of state width `graph_m` (or a stateless MLP for `None`) beside a
/// sidecar declaring `sidecar_m`.
fn write_pair(test: &str, graph_m: Option<usize>, sidecar_m: Option<usize>) -> PathBuf {
    let bytes = match graph_m {
        Some(m) => recurrent_bytes(m),
        None => linear_onnx(),
    };
    write_policy_pair(&temp_dir(test), &recurrent_sidecar(sidecar_m), &bytes).unwrap()
}

/// The cell by hand, in f64, rounded to f32 at the end.
fn by_hand(obs: &[f32], state: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let c = cell(M);
    let apply = |l: &DenseLayer, x: &[f64]| -> Vec<f64> {
        (0..l.outputs)
            .map(|j| {
                let row = &l.weights[j * l.inputs..(j + 1) * l.inputs];
                row.iter().zip(x).map(|(w, v)| *w as f64 * v).sum::<f64>() + l.bias[j] as f64
            })
            .collect()
    };
    let obs: Vec<f64> = obs.iter().map(|v| *v as f64).collect();
    let state: Vec<f64> = state.iter().map(|v| *v as f64).collect();
    let next: Vec<f64> = apply(&c.input, &obs)
        .iter()
        .zip(apply(&c.recurrent, &state))
        .map(|(a, b)| (a + b).tanh())
        .collect();
    let action = apply(&c.head, &next)
        .iter()
        .map(|y| (y.clamp(-1.0, 1.0) * 0.25) as f32)
        .collect();
    (action, next.iter().map(|v| *v as f32).collect())
}

fn observation(seed: usize) -> Vec<f32> {
    (0..N)
        .map(|i| (((i * 7 + seed * 13) % 17) as f32 - 8.0) * 0.05)
        .collect()
}

#[test]
fn recurrent_policy_loads_and_matches_the_hand_computation() {
    let policy = Policy::load(write_pair("hand", Some(M), Some(M))).unwrap();
    assert!(policy.is_recurrent());
    assert_eq!(policy.state_size(), M);
    assert_eq!((policy.input_size(), policy.output_size()), (N, 3));

    let mut state = vec![0.0; M];
    for step in 0..5 {
        let obs = observation(step);
        let (action, next) = policy.act_with_state(&obs, &state).unwrap();
        let (want_action, want_next) = by_hand(&obs, &state);
        let (da, ds) = (
            max_abs_diff(&action, &want_action),
            max_abs_diff(&next, &want_next),
        );
        assert!(
            da <= 1e-6,
            "step {step}: action {action:?} vs {want_action:?}"
        );
        assert!(ds <= 1e-6, "step {step}: state {next:?} vs {want_next:?}");
        state = next;
    }
    assert!(state.iter().any(|v| v.abs() > 0.1), "{state:?}");

    // `act` is the first step of a room: the zero state, the action only.
    let obs = observation(0);
    let (first, _) = policy.act_with_state(&obs, &[0.0; M]).unwrap();
    assert_eq!(policy.act(&obs).unwrap(), first);

    // A batch of 3 (symbolic plan) equals the rows one by one.
    let obs: Vec<f32> = (0..3).flat_map(observation).collect();
    let states: Vec<f32> = (0..3 * M).map(|i| (i as f32 * 0.37).sin()).collect();
    let (actions, nexts) = policy.act_batch_with_state(&obs, &states, 3).unwrap();
    for r in 0..3 {
        let (a, s) = policy
            .act_with_state(&obs[r * N..(r + 1) * N], &states[r * M..(r + 1) * M])
            .unwrap();
        assert!(max_abs_diff(&a, &actions[r * 3..(r + 1) * 3]) <= 1e-6);
        assert!(max_abs_diff(&s, &nexts[r * M..(r + 1) * M]) <= 1e-6);
    }
    assert_eq!(policy.act_batch(&obs, 3).unwrap().len(), 9);
}

#[test]
fn wrong_state_length_is_an_error() {
    let path = write_pair("state-length", Some(M), Some(M));
    let policy = Policy::load(&path).unwrap();
    let err = policy
        .act_with_state(&observation(0), &[0.0; 3])
        .unwrap_err();
    assert!(
        matches!(
            err,
            PolicyError::StateLength {
                expected: 4,
                got: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("search-rnn.onnx"), "{err}");
    // A stateless policy takes an empty state and returns one.
    let stateless = Policy::load(write_linear(&temp_dir("state-length-linear"))).unwrap();
    assert_eq!(stateless.state_size(), 0);
    let (a, s) = stateless.act_with_state(&[0.0; N], &[]).unwrap();
    assert_eq!((a.len(), s.len()), (3, 0));
    assert!(matches!(
        stateless.act_with_state(&[0.0; N], &[0.0]).unwrap_err(),
        PolicyError::StateLength {
            expected: 0,
            got: 1,
            ..
        }
    ));
}

#[test]
fn local_policy_carries_the_state_and_reset_zeroes_it() {
    let mut local = OnnxLocalPolicy::load(write_pair("local", Some(M), Some(M))).unwrap();
    assert_eq!(local.state(), &[0.0; M]);
    let setpoint = BodyVelocity::default();
    let obs = observation(1);
    let first = local.act(&obs, &setpoint);
    let (want, want_state) = by_hand(&obs, &[0.0; M]);
    assert!((first.dvx_mps - want[0]).abs() <= 1e-6);
    assert!(max_abs_diff(local.state(), &want_state) <= 1e-6);
    let second = local.act(&obs, &setpoint);
    assert_ne!(first, second, "the state should change the action");
    local.reset();
    assert_eq!(local.state(), &[0.0; M]);
    assert_eq!(local.act(&obs, &setpoint), first);

    // An error: zero action, counted, and the state back to zeros.
    assert_ne!(local.state(), &[0.0; M]);
    assert_eq!(local.act(&[0.0; 48], &setpoint), LocalAction::default());
    assert_eq!(local.error_count(), 1);
    assert_eq!(local.state(), &[0.0; M]);
    assert_eq!(local.act(&obs, &setpoint), first);

    // A stateless policy is unchanged by reset.
    let mut linear = OnnxLocalPolicy::load(write_linear(&temp_dir("local-linear"))).unwrap();
    assert!(linear.state().is_empty());
    let a = linear.act(&obs, &setpoint);
    linear.reset();
    assert_eq!(linear.act(&obs, &setpoint), a);
}

/// Loads `path`, expecting a refusal that names the file of `path` (or its sidecar).
fn refuse(path: &Path, sidecar: bool) -> PolicyError {
    let err = Policy::load(path).expect_err("bad policy was accepted");
    let file = if sidecar {
        "search-rnn.json"
    } else {
        "search-rnn.onnx"
    };
    assert!(err.to_string().contains(file), "{err} does not name {file}");
    err
}

#[test]
fn graph_and_sidecar_state_disagreements_are_refused() {
    // The sidecar declares a state, the graph has none.
    let err = refuse(&write_pair("no-state-graph", None, Some(M)), false);
    match &err {
        PolicyError::ShapeMismatch { what, .. } => assert_eq!(what, "input list", "{err}"),
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("\"state\""), "{err}");

    // The graph has a state, the sidecar none.
    let err = refuse(&write_pair("no-state-sidecar", Some(M), None), false);
    match &err {
        PolicyError::ShapeMismatch { what, got, .. } => {
            assert_eq!(what, "input list", "{err}");
            assert_eq!(got, "[\"obs\", \"state\"]");
        }
        other => panic!("{other}"),
    }
    assert!(
        err.to_string().contains("sidecar declares \"state\""),
        "{err}"
    );

    // The widths differ.
    let err = refuse(&write_pair("state-width", Some(M), Some(M + 1)), false);
    match &err {
        PolicyError::ShapeMismatch {
            what,
            expected,
            got,
            ..
        } => {
            assert_eq!(what, "input \"state\" shape", "{err}");
            assert_eq!(
                (expected.as_str(), got.as_str()),
                ("[batch, 5]", "[batch, 4]")
            );
        }
        other => panic!("{other}"),
    }

    // The state output has another name in the graph.
    let bytes = recurrent_onnx(
        "obs",
        "action",
        &StateSpec {
            output: "memory".into(),
            ..state_spec(M)
        },
        &cell(M),
        Head::ClipScale { scale: 0.25 },
    )
    .unwrap();
    let path =
        write_policy_pair(&temp_dir("state-name"), &recurrent_sidecar(Some(M)), &bytes).unwrap();
    match refuse(&path, false) {
        PolicyError::ShapeMismatch { what, got, .. } => {
            assert_eq!(what, "output list");
            assert_eq!(got, "[\"action\", \"memory\"]");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn fixed_batch_of_one_recurrent_graph_runs_row_by_row() {
    use tract_onnx::pb;
    use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;
    let path = write_pair("fixed-batch", Some(M), Some(M));
    let reference = Policy::load(&path).unwrap();
    let mut model = pb::ModelProto::decode(recurrent_bytes(M).as_slice()).unwrap();
    let graph = model.graph.as_mut().unwrap();
    for v in graph.input.iter_mut().chain(graph.output.iter_mut()) {
        let Some(pb::type_proto::Value::TensorType(t)) = v.r#type.as_mut().unwrap().value.as_mut()
        else {
            panic!()
        };
        t.shape.as_mut().unwrap().dim[0].value = Some(Dim::DimValue(1));
    }
    let bytes = model.encode_to_vec();
    let path = write_policy_pair(
        &temp_dir("fixed-batch-1"),
        &recurrent_sidecar(Some(M)),
        &bytes,
    )
    .unwrap();
    let fixed = Policy::load(&path).unwrap();
    let obs: Vec<f32> = (0..3).flat_map(observation).collect();
    let states: Vec<f32> = (0..3 * M).map(|i| (i as f32 * 0.21).cos()).collect();
    let (a, s) = fixed.act_batch_with_state(&obs, &states, 3).unwrap();
    let (ra, rs) = reference.act_batch_with_state(&obs, &states, 3).unwrap();
    assert!(max_abs_diff(&a, &ra) <= 1e-6 && max_abs_diff(&s, &rs) <= 1e-6);
}

#[test]
fn invalid_state_fields_are_refused_naming_the_field() {
    let global_layout = vec![ObservationBlock {
        name: "rooms".into(),
        count: 5,
        low: 0.0,
        high: 1.0,
    }];
    let mut global = Sidecar::template(PolicyKind::Global, "search-rnn", global_layout, 2);
    global.state = Some(state_spec(M));
    let named = |f: fn(&mut StateSpec)| {
        let mut s = recurrent_sidecar(Some(M));
        f(s.state.as_mut().unwrap());
        s
    };
    let cases: Vec<(&str, Sidecar, &str)> = vec![
        ("state", global, "global"),
        ("state.size", named(|s| s.size = 0), "is 0"),
        (
            "state.input",
            named(|s| s.input = "obs".into()),
            "input.name",
        ),
        (
            "state.input",
            named(|s| s.input = "action".into()),
            "output.name",
        ),
        (
            "state.output",
            named(|s| s.output = "obs".into()),
            "input.name",
        ),
        (
            "state.output",
            named(|s| s.output = "state".into()),
            "state.input",
        ),
        ("state.input", named(|s| s.input = " ".into()), "is empty"),
        (
            "state.output",
            named(|s| s.output = String::new()),
            "is empty",
        ),
    ];
    for (i, (field, sidecar, says)) in cases.into_iter().enumerate() {
        let onnx = if sidecar.kind == PolicyKind::Global {
            let layer = DenseLayer {
                inputs: 5,
                outputs: 2,
                weights: vec![0.1; 10],
                bias: vec![0.0; 2],
            };
            mlp_onnx("obs", "logits", &[layer], Head::Identity).unwrap()
        } else {
            recurrent_bytes(M)
        };
        let path = write_policy_pair(&temp_dir(&format!("field-{i}")), &sidecar, &onnx).unwrap();
        match refuse(&path, true) {
            PolicyError::InvalidSidecar {
                field: f, reason, ..
            } => {
                assert_eq!(f, field, "case {i}: {reason}");
                assert!(reason.contains(says), "case {i}: {reason}");
            }
            other => panic!("case {i}: {other}"),
        }
    }

    // An unknown field inside `state` is refused too.
    let path = write_pair("state-unknown", Some(M), Some(M));
    let json_path = scoutflow_policy::sidecar_path(&path);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    v["state"]["width"] = serde_json::json!(4);
    std::fs::write(&json_path, v.to_string()).unwrap();
    match refuse(&path, true) {
        PolicyError::InvalidSidecar { field, reason, .. } => {
            assert_eq!(field, "state");
            assert!(reason.contains("width"), "{reason}");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn sidecar_with_state_round_trips() {
    let mut s = recurrent_sidecar(Some(M));
    s.onnx = "search-rnn.onnx".into();
    s.sha256 = "ab".repeat(32);
    s.validate().unwrap();
    let text = s.to_json_pretty();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        v["state"],
        serde_json::json!({"input": "state", "output": "state_out", "size": 4})
    );
    assert_eq!(Sidecar::from_json_str(&text).unwrap(), s);

    // Stateless sidecars write no `state` key and read back as before.
    s.state = None;
    let text = s.to_json_pretty();
    assert!(!text.contains("\"state\""), "{text}");
    assert_eq!(Sidecar::from_json_str(&text).unwrap(), s);
}

#[test]
fn state_listed_first_in_the_graph_is_found_by_name() {
    use tract_onnx::pb;
    let mut model = pb::ModelProto::decode(recurrent_bytes(M).as_slice()).unwrap();
    let graph = model.graph.as_mut().unwrap();
    graph.input.reverse();
    graph.output.reverse();
    let bytes = model.encode_to_vec();
    let path =
        write_policy_pair(&temp_dir("reversed"), &recurrent_sidecar(Some(M)), &bytes).unwrap();
    let policy = Policy::load(&path).unwrap();
    let obs = observation(2);
    let state = [0.3, -0.2, 0.1, 0.0];
    let (a, s) = policy.act_with_state(&obs, &state).unwrap();
    let (wa, ws) = by_hand(&obs, &state);
    assert!(max_abs_diff(&a, &wa) <= 1e-6 && max_abs_diff(&s, &ws) <= 1e-6);
}
