//! Golden actions: every shipped policy (`policies/*.onnx`) has `policies/golden/NAME.json`,
//! and reproduces its outputs there bit for bit on the exact inference path. A failure names
//! the policy, the case and both values; after a retrained policy (or a deliberate change of
//! the exact path's arithmetic) rewrite the files with
//! `cargo run -p scoutflow-policy --example golden` (docs/policy-format.md).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

use std::path::{Path, PathBuf};

use scoutflow_policy::golden::{COMMAND, Golden};
use scoutflow_policy::{Inference, Policy};

fn policies_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../policies")
}

/// The stems of `dir/*.ext`, sorted (none when `dir` does not exist).
fn names(dir: &Path, ext: &str) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn every_shipped_policy_has_a_golden_file_and_every_golden_file_a_policy() {
    let policies = names(&policies_dir(), "onnx");
    let golden = names(&policies_dir().join("golden"), "json");
    let missing: Vec<&String> = policies.iter().filter(|p| !golden.contains(p)).collect();
    assert!(
        missing.is_empty(),
        "policies without a golden file in policies/golden/: {missing:?}; write them with `{COMMAND}`"
    );
    let orphans: Vec<&String> = golden.iter().filter(|g| !policies.contains(g)).collect();
    assert!(
        orphans.is_empty(),
        "golden files without a policy in policies/: {orphans:?}"
    );
}

#[test]
fn shipped_policies_reproduce_their_golden_outputs_bit_for_bit() {
    let mut drift = Vec::new();
    let mut checked = 0;
    for name in names(&policies_dir(), "onnx") {
        let golden_path = policies_dir().join("golden").join(format!("{name}.json"));
        if !golden_path.exists() {
            continue; // the other test names it
        }
        let golden = Golden::read(&golden_path).unwrap();
        assert!(
            golden.cases.len() >= 32,
            "{name}: {} cases",
            golden.cases.len()
        );
        let policy = Policy::load(policies_dir().join(format!("{name}.onnx"))).unwrap();
        assert_eq!(
            policy.inference(),
            Inference::Exact,
            "{name} runs on tract: {:?}",
            policy.fallback_reason()
        );
        drift.extend(golden.check(&policy));
        // A batch of every case gives the same bits as the cases one by one (stateless ones;
        // the check above ran them one by one).
        if !policy.is_recurrent() {
            let obs: Vec<f32> = golden
                .cases
                .iter()
                .flat_map(|c| c.obs.decode().unwrap())
                .collect();
            let want: Vec<f32> = golden
                .cases
                .iter()
                .flat_map(|c| c.output.decode().unwrap())
                .collect();
            let got = policy.act_batch(&obs, golden.cases.len()).unwrap();
            for (i, (w, g)) in want.iter().zip(&got).enumerate() {
                if w.to_bits() != g.to_bits() {
                    drift.push(format!(
                        "policy {name} batch of {}: value {i} is {:08x} ({g:e}), golden {:08x} ({w:e})",
                        golden.cases.len(),
                        g.to_bits(),
                        w.to_bits()
                    ));
                }
            }
        }
        checked += 1;
    }
    assert!(
        drift.is_empty(),
        "{} values drifted from the golden files (the exact path must give the same bits on \
         every CPU; if the change is deliberate, rewrite them with `{COMMAND}`):\n{}",
        drift.len(),
        drift.join("\n")
    );
    assert!(checked >= 10, "only {checked} policies checked");
}
