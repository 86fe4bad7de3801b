//! Every bad policy file is refused at load with an error that names the file; nothing panics.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::path::{Path, PathBuf};

use common::*;
use prost::Message;
use scoutflow_policy::build::{DenseLayer, Head, mlp_onnx, write_policy_pair};
use scoutflow_policy::sidecar::{PolicyKind, search_layout};
use scoutflow_policy::{Policy, PolicyError, Sidecar, sha256_hex, sidecar_path};
use serde_json::{Value, json};

/// Loads `path`, expecting a refusal whose message names `named` (a file name).
fn refuse(path: &Path, named: &Path) -> PolicyError {
    let err = Policy::load(path).expect_err("bad policy was accepted");
    let file = named.file_name().unwrap().to_string_lossy().into_owned();
    let msg = err.to_string();
    assert!(msg.contains(&file), "message {msg:?} does not name {file}");
    err
}

fn edit_sidecar(onnx: &Path, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let json_path = sidecar_path(onnx);
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(&json_path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    json_path
}

/// Replaces the ONNX bytes and records their sha256, so that only the bytes are wrong.
fn replace_onnx(onnx: &Path, bytes: &[u8]) {
    std::fs::write(onnx, bytes).unwrap();
    edit_sidecar(onnx, |v| v["sha256"] = json!(sha256_hex(bytes)));
}

fn torch_copy(test: &str) -> PathBuf {
    copy_fixture(TORCH_NAME, &temp_dir(test))
}

#[test]
fn missing_onnx_is_refused() {
    let path = temp_dir("missing-onnx").join("nothing-here.onnx");
    assert!(matches!(
        refuse(&path, &path),
        PolicyError::MissingOnnx { .. }
    ));
}

#[test]
fn missing_sidecar_is_refused() {
    let path = torch_copy("missing-sidecar");
    std::fs::remove_file(sidecar_path(&path)).unwrap();
    let err = refuse(&path, &sidecar_path(&path));
    assert!(matches!(err, PolicyError::MissingSidecar { .. }));
}

#[test]
fn truncated_and_garbage_onnx_are_refused() {
    let path = torch_copy("truncated");
    let full = std::fs::read(&path).unwrap();
    // Every cut that keeps the sha consistent must be refused as bad ONNX, never panic.
    for cut in [
        0,
        1,
        10,
        100,
        full.len() / 3,
        full.len() / 2,
        full.len() - 1,
    ] {
        replace_onnx(&path, &full[..cut]);
        let err = refuse(&path, &path);
        assert!(
            matches!(err, PolicyError::BadOnnx { .. }),
            "cut {cut}: {err}"
        );
    }
    let mut state = 12345u64;
    let garbage: Vec<u8> = (0..4096)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 56) as u8
        })
        .collect();
    replace_onnx(&path, &garbage);
    assert!(matches!(refuse(&path, &path), PolicyError::BadOnnx { .. }));
    replace_onnx(&path, b"this is not an onnx file\n");
    assert!(matches!(refuse(&path, &path), PolicyError::BadOnnx { .. }));
}

#[test]
fn sha_mismatch_is_refused() {
    let path = torch_copy("sha");
    let full = std::fs::read(&path).unwrap();
    std::fs::write(&path, &full[..full.len() - 10]).unwrap();
    let err = refuse(&path, &path);
    let PolicyError::ShaMismatch {
        expected, actual, ..
    } = err
    else {
        panic!("{err}")
    };
    assert_ne!(expected, actual);
}

/// An edit of a sidecar's JSON.
type Edit = Box<dyn Fn(&mut Value)>;

/// Each sidecar edit is refused and names the field.
#[test]
fn invalid_sidecars_are_refused_naming_the_field() {
    let cases: Vec<(&str, Edit)> = vec![
        (
            "format",
            Box::new(|v| v["format"] = json!("scoutflow-policy/2")),
        ),
        ("kind", Box::new(|v| v["kind"] = json!("walk"))),
        ("input.size", Box::new(|v| v["kind"] = json!("transit"))),
        ("input.size", Box::new(|v| v["input"]["size"] = json!(48))),
        ("input.name", Box::new(|v| v["input"]["name"] = json!("x"))),
        ("output.size", Box::new(|v| v["output"]["size"] = json!(4))),
        (
            "output.name",
            Box::new(|v| v["output"]["name"] = json!("logits")),
        ),
        ("output.low", Box::new(|v| v["output"]["low"] = json!(-1.0))),
        (
            "output.high",
            Box::new(|v| drop(v["output"].as_object_mut().unwrap().remove("high"))),
        ),
        (
            "observation",
            Box::new(|v| v["observation"][0]["count"] = json!(35)),
        ),
        (
            "observation[1]",
            Box::new(|v| v["observation"][1]["count"] = json!("eight")),
        ),
        (
            "observation[2].low",
            Box::new(|v| v["observation"][2]["low"] = json!(1.0)),
        ),
        ("sha256", Box::new(|v| v["sha256"] = json!("abc"))),
        (
            "sha256",
            Box::new(|v| drop(v.as_object_mut().unwrap().remove("sha256"))),
        ),
        ("onnx", Box::new(|v| v["onnx"] = json!("other.onnx"))),
        ("room_kinds", Box::new(|v| v["room_kinds"] = json!([]))),
        (
            "room_kinds",
            Box::new(|v| v["room_kinds"] = json!(["kitchen"])),
        ),
        ("seed", Box::new(|v| v["seed"] = json!(0))),
        ("training", Box::new(|v| v["training"] = json!(3))),
    ];
    let path = torch_copy("sidecar-fields");
    let pristine = std::fs::read(sidecar_path(&path)).unwrap();
    for (field, edit) in cases {
        std::fs::write(sidecar_path(&path), &pristine).unwrap();
        let json_path = edit_sidecar(&path, edit);
        match refuse(&path, &json_path) {
            PolicyError::InvalidSidecar { field: f, .. } => assert_eq!(f, field),
            other => panic!("{field}: {other}"),
        }
    }
    // An unknown key is named; one that cannot stand as a name (the fuzzer's `{"":null}`)
    // is named quoted, on the object.
    std::fs::write(sidecar_path(&path), &pristine).unwrap();
    let json_path = edit_sidecar(&path, Box::new(|v: &mut Value| v["colour"] = json!("red")));
    assert!(matches!(
        refuse(&path, &json_path),
        PolicyError::InvalidSidecar { field, reason, .. } if field == "colour" && reason == "is not a sidecar field"
    ));
    for key in ["", "a\nb"] {
        let key: &'static str = key;
        std::fs::write(sidecar_path(&path), &pristine).unwrap();
        let json_path = edit_sidecar(&path, Box::new(move |v: &mut Value| v[key] = json!(null)));
        match refuse(&path, &json_path) {
            PolicyError::InvalidSidecar { field, reason, .. } => {
                assert_eq!(field, "(json)");
                assert!(reason.contains(&format!("{key:?}")), "{reason}");
            }
            other => panic!("{key:?}: {other}"),
        }
    }
    std::fs::write(sidecar_path(&path), b"{ \"format\": ").unwrap();
    assert!(matches!(
        refuse(&path, &sidecar_path(&path)),
        PolicyError::InvalidSidecar { field, .. } if field == "(json)"
    ));
    std::fs::write(sidecar_path(&path), [0xff, 0xfe, 0x00]).unwrap();
    assert!(matches!(
        refuse(&path, &sidecar_path(&path)),
        PolicyError::InvalidSidecar { .. }
    ));
}

fn linear(inputs: usize, outputs: usize) -> DenseLayer {
    DenseLayer {
        inputs,
        outputs,
        weights: vec![0.01; inputs * outputs],
        bias: vec![0.0; outputs],
    }
}

/// A search sidecar (47 in, 3 out) beside an ONNX file of other sizes or names.
fn write_mismatched(test: &str, input: &str, output: &str, n_in: usize, n_out: usize) -> PathBuf {
    let dir = temp_dir(test);
    let onnx = mlp_onnx(
        input,
        output,
        &[linear(n_in, n_out)],
        Head::ClipScale { scale: 0.25 },
    )
    .unwrap();
    let sidecar = Sidecar::template(PolicyKind::Search, "mismatch", search_layout(), 3);
    write_policy_pair(&dir, &sidecar, &onnx).unwrap()
}

#[test]
fn graph_shape_and_name_mismatches_are_refused() {
    for (test, input, output, n_in, n_out, what) in [
        (
            "wrong-input-size",
            "obs",
            "action",
            48,
            3,
            "input \"obs\" shape",
        ),
        (
            "wrong-output-size",
            "obs",
            "action",
            47,
            4,
            "output \"action\" shape",
        ),
        ("wrong-input-name", "x", "action", 47, 3, "input name"),
        ("wrong-output-name", "obs", "y", 47, 3, "output name"),
    ] {
        let path = write_mismatched(test, input, output, n_in, n_out);
        match refuse(&path, &path) {
            PolicyError::ShapeMismatch { what: w, .. } => assert_eq!(w, what, "{test}"),
            other => panic!("{test}: {other}"),
        }
    }
}

/// Rewrites the first dimension of the graph's input to `batch`.
fn with_fixed_batch(bytes: &[u8], batch: i64) -> Vec<u8> {
    use tract_onnx::pb;
    use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;
    let mut model = pb::ModelProto::decode(bytes).unwrap();
    let graph = model.graph.as_mut().unwrap();
    for v in graph.input.iter_mut().chain(graph.output.iter_mut()) {
        let Some(pb::type_proto::Value::TensorType(t)) = v.r#type.as_mut().unwrap().value.as_mut()
        else {
            panic!()
        };
        t.shape.as_mut().unwrap().dim[0].value = Some(Dim::DimValue(batch));
    }
    model.encode_to_vec()
}

#[test]
fn fixed_batch_of_one_runs_row_by_row_and_other_fixed_batches_are_refused() {
    let dir = temp_dir("fixed-batch");
    let path = write_linear(&dir);
    let reference = Policy::load(&path).unwrap();
    replace_onnx(&path, &with_fixed_batch(&linear_onnx(), 1));
    let fixed = Policy::load(&path).unwrap();
    let obs: Vec<f32> = (0..3 * 47).map(|i| (i % 13) as f32 * 0.3).collect();
    let rows = fixed.act_batch(&obs, 3).unwrap();
    let batched = reference.act_batch(&obs, 3).unwrap();
    // Kernels for batch 1 and batch 3 sum in another order: equal up to rounding.
    assert!(
        max_abs_diff(&rows, &batched) < 1e-6,
        "{rows:?} vs {batched:?}"
    );

    replace_onnx(&path, &with_fixed_batch(&linear_onnx(), 8));
    match refuse(&path, &path) {
        PolicyError::ShapeMismatch { what, got, .. } => {
            assert_eq!(what, "input \"obs\" batch dimension");
            assert_eq!(got, "[8, 47]");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn wrong_observation_length_and_non_finite_output_are_errors() {
    let path = write_linear(&temp_dir("act-errors"));
    let policy = Policy::load(&path).unwrap();
    let file = path.file_name().unwrap().to_string_lossy().into_owned();
    for (obs, batch) in [(vec![0.0; 46], 1), (vec![0.0; 48], 1), (vec![0.0; 47], 2)] {
        let err = policy.act_batch(&obs, batch).unwrap_err();
        assert!(
            matches!(err, PolicyError::ObservationLength { expected, got, .. }
            if expected == 47 * batch && got == obs.len())
        );
        assert!(err.to_string().contains(&file));
    }
    assert!(policy.act_batch(&[], 0).unwrap().is_empty());

    // A global policy (no clip) passes an infinite observation through to its logits.
    let dir = temp_dir("non-finite");
    let onnx = mlp_onnx("obs", "logits", &[linear(5, 2)], Head::Identity).unwrap();
    let layout = vec![scoutflow_policy::sidecar::ObservationBlock {
        name: "state".into(),
        count: 5,
        low: 0.0,
        high: 1.0,
    }];
    let sidecar = Sidecar::template(PolicyKind::Global, "global-5", layout, 2);
    let path = write_policy_pair(&dir, &sidecar, &onnx).unwrap();
    let policy = Policy::load(&path).unwrap();
    let err = policy
        .act(&[f32::INFINITY, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(
        matches!(err, PolicyError::NonFiniteOutput { index: 0, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("global-5.onnx"));
}
