//! Both fixture routes load and compute what they should: the torch export matches
//! onnxruntime within 1e-5, the Rust-written graph matches hand-computed actions.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use common::*;
use scoutflow_policy::{Policy, PolicyKind, sha256_hex};

const TOLERANCE: f32 = 1e-5;

#[test]
fn torch_fixture_matches_onnxruntime_batched_and_one_by_one() {
    let policy = Policy::load(fixtures_dir().join(format!("{TORCH_NAME}.onnx"))).unwrap();
    assert_eq!(policy.kind(), PolicyKind::Search);
    assert_eq!((policy.input_size(), policy.output_size()), (47, 3));
    let expected = Expected::load();
    let ort = expected.onnxruntime(TORCH_NAME).unwrap();
    assert_eq!(expected.observations.len(), 64);
    let flat_obs: Vec<f32> = expected.observations.concat();
    let flat_ort: Vec<f32> = ort.concat();

    let batched = policy.act_batch(&flat_obs, 64).unwrap();
    let err_batch = max_abs_diff(&batched, &flat_ort);
    assert!(
        err_batch <= TOLERANCE,
        "batch 64: max abs error {err_batch}"
    );

    let mut err_single = 0.0f32;
    for (obs, want) in expected.observations.iter().zip(&ort) {
        let got = policy.act(obs).unwrap();
        err_single = err_single.max(max_abs_diff(&got, want));
    }
    assert!(
        err_single <= TOLERANCE,
        "batch 1: max abs error {err_single}"
    );
    println!("tract vs onnxruntime max abs error: batch 64 {err_batch:e}, batch 1 {err_single:e}");

    // The fixture saturates some outputs: the clip is part of the graph.
    assert!(batched.iter().all(|v| v.abs() <= 0.25));
    assert!(batched.iter().any(|v| (v.abs() - 0.25).abs() < 1e-7));
}

/// The hand-computed actions of the Rust fixture (`W[j][i] = ((3i + 7j) mod 11 - 5) / 100`,
/// `b = [0.1, -0.2, 0.05]`, then clip(-1, 1) * 0.25); sums worked out in the docs of each case.
fn hand_cases() -> Vec<(Vec<f32>, [f32; 3])> {
    let mut e0 = vec![0.0; 47];
    e0[0] = 2.0;
    vec![
        // y = b: [0.1, -0.2, 0.05] * 0.25.
        (vec![0.0; 47], [0.025, -0.05, 0.0125]),
        // x0 = 2: W[.][0] = [-0.05, 0.02, -0.02], y = [0, -0.16, 0.01].
        (e0, [0.0, -0.04, 0.0025]),
        // all 10: row sums of W are [-0.06, 0.04, 0.03] (only i = 44..46 survive the
        // 11-cycles), y = [-0.5, 0.2, 0.35].
        (vec![10.0; 47], [-0.125, 0.05, 0.0875]),
        // all 100: y = [-5.9, 3.8, 3.05], every component clipped.
        (vec![100.0; 47], [-0.25, 0.25, 0.25]),
    ]
}

#[test]
fn rust_written_fixture_gives_hand_computed_actions() {
    for (label, path) in [
        (
            "committed",
            fixtures_dir().join(format!("{RUST_NAME}.onnx")),
        ),
        ("fresh", write_linear(&temp_dir("rust-fresh"))),
    ] {
        let policy = Policy::load(&path).unwrap();
        assert_eq!(policy.name(), RUST_NAME);
        for (obs, want) in hand_cases() {
            let got = policy.act(&obs).unwrap();
            let err = max_abs_diff(&got, &want);
            assert!(err < 1e-6, "{label}: {got:?} vs {want:?}");
        }
        let batch: Vec<f32> = hand_cases().into_iter().flat_map(|c| c.0).collect();
        let want: Vec<f32> = hand_cases().into_iter().flat_map(|c| c.1).collect();
        assert!(max_abs_diff(&policy.act_batch(&batch, 4).unwrap(), &want) < 1e-6);
    }
}

#[test]
fn rust_written_fixture_is_reproducible_and_matches_onnxruntime() {
    let bytes = linear_onnx();
    assert_eq!(bytes, linear_onnx(), "encoding is deterministic");
    if std::env::var_os("SCOUTFLOW_REGEN_FIXTURES").is_some() {
        write_linear(&fixtures_dir());
    }
    let committed = std::fs::read(fixtures_dir().join(format!("{RUST_NAME}.onnx"))).unwrap();
    assert_eq!(
        sha256_hex(&committed),
        sha256_hex(&bytes),
        "committed fixture is stale"
    );

    // make_fixtures.py stores onnxruntime's outputs of this graph when it finds the file.
    let expected = Expected::load();
    let ort = expected.onnxruntime(RUST_NAME).unwrap();
    let policy = Policy::load(fixtures_dir().join(format!("{RUST_NAME}.onnx"))).unwrap();
    let got = policy
        .act_batch(&expected.observations.concat(), 64)
        .unwrap();
    let err = max_abs_diff(&got, &ort.concat());
    assert!(err <= TOLERANCE, "max abs error {err}");
    println!("{RUST_NAME}: tract vs onnxruntime max abs error {err:e}");
}
