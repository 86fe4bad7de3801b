//! The loaded policies inside the planners' interfaces.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use common::*;
use scoutflow_local_planner::LocalPolicy;
use scoutflow_msg::{BodyVelocity, LocalAction};
use scoutflow_policy::build::{DenseLayer, Head, mlp_onnx, write_policy_pair};
use scoutflow_policy::sidecar::{ObservationBlock, PolicyKind};
use scoutflow_policy::{OnnxGlobalPolicy, OnnxLocalPolicy, Policy, PolicyError, Sidecar};

#[test]
fn local_policy_acts_and_counts_errors_with_zero_action() {
    let path = write_linear(&temp_dir("local-policy"));
    let mut local = OnnxLocalPolicy::load(&path).unwrap();
    assert_eq!(local.name(), RUST_NAME);
    let setpoint = BodyVelocity::default();
    let a = local.act(&[0.0; 47], &setpoint);
    let want = LocalAction {
        dvx_mps: 0.025,
        dvy_mps: -0.05,
        dyaw_rate_radps: 0.0125,
    };
    assert!((a.dvx_mps - want.dvx_mps).abs() < 1e-6);
    assert!((a.dvy_mps - want.dvy_mps).abs() < 1e-6);
    assert!((a.dyaw_rate_radps - want.dyaw_rate_radps).abs() < 1e-6);
    let saturated = local.act(&[100.0; 47], &setpoint);
    assert_eq!(
        (
            saturated.dvx_mps,
            saturated.dvy_mps,
            saturated.dyaw_rate_radps
        ),
        (-0.25, 0.25, 0.25)
    );
    assert_eq!(local.error_count(), 0);

    // A transit-sized observation on a search policy: zero action, one error counted.
    let bad = local.act(&[0.0; 48], &setpoint);
    assert_eq!(bad, LocalAction::default());
    assert_eq!(local.error_count(), 1);
    assert!(
        local
            .last_error()
            .unwrap()
            .contains("48 values, expected 47")
    );
    local.act(&[f32::NAN; 47], &setpoint);
    assert_eq!(local.error_count(), 2);
}

/// A global policy over 4 rooms whose logits equal its first 4 inputs.
fn identity_global(test: &str) -> std::path::PathBuf {
    let mut weights = vec![0.0; 4 * 11];
    for j in 0..4 {
        weights[j * 11 + j] = 1.0;
    }
    let layer = DenseLayer {
        inputs: 11,
        outputs: 4,
        weights,
        bias: vec![0.0; 4],
    };
    let onnx = mlp_onnx("obs", "logits", &[layer], Head::Identity).unwrap();
    let block = |name: &str, count| ObservationBlock {
        name: name.into(),
        count,
        low: 0.0,
        high: 1.0,
    };
    let layout = vec![
        block("adjacency", 6),
        block("location", 1),
        block("searched", 4),
    ];
    let sidecar = Sidecar::template(PolicyKind::Global, "global-4", layout, 4);
    write_policy_pair(&temp_dir(test), &sidecar, &onnx).unwrap()
}

#[test]
fn global_policy_takes_masked_argmax() {
    let mut global = OnnxGlobalPolicy::load(identity_global("global")).unwrap();
    assert_eq!(global.n_rooms(), 4);
    let mut obs = vec![0.0; 11];
    obs[..4].copy_from_slice(&[0.2, 0.9, -0.5, 0.4]);
    assert_eq!(global.decide(&obs), Some(1));
    assert_eq!(
        global.decide_masked(&obs, &[true, false, true, true]),
        Some(3)
    );
    assert_eq!(
        global.decide_masked(&obs, &[false, false, true, false]),
        Some(2)
    );
    assert_eq!(global.decide_masked(&obs, &[false; 4]), None);
    assert_eq!(global.error_count(), 0);
    assert_eq!(global.decide_masked(&obs, &[true; 3]), None);
    assert_eq!(global.decide(&[0.0; 10]), None);
    assert_eq!(global.error_count(), 2);
}

#[test]
fn planners_refuse_the_other_kind() {
    let global = Policy::load(identity_global("kinds")).unwrap();
    let err = OnnxLocalPolicy::new(global).unwrap_err();
    assert!(matches!(&err, PolicyError::InvalidSidecar { field, .. } if field == "kind"));
    assert!(err.to_string().contains("global-4.json"));
    let local = Policy::load(write_linear(&temp_dir("kinds-local"))).unwrap();
    assert!(OnnxGlobalPolicy::new(local).is_err());
}
