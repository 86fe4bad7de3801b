//! Writes (or checks) the golden actions of the shipped policies: `policies/golden/NAME.json`
//! for each `policies/NAME.onnx` (docs/policy-format.md, "Deterministic inference").
//!
//! ```text
//! cargo run -p scoutflow-policy --example golden              # write every file
//! cargo run -p scoutflow-policy --example golden -- --check   # compare, write nothing
//! cargo run -p scoutflow-policy --example golden -- policies/search-iris-dart.onnx
//! ```
//!
//! The observations of each policy, 32 of them: the low and the high edge of every range of
//! the sidecar's layout, states a vehicle meets (search: four poses in the Case 1 room, half of
//! it explored in two; transit: three poses of a Case 2 transit), then draws within the ranges
//! from a fixed generator, up to 32. Outputs are computed on the exact path (a policy that
//! would fall back to tract is refused). `--check` runs the same comparison as the test
//! `crates/policy/tests/golden.rs`. Exits 1 on any refusal or drift.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use scoutflow_map::load_map;
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_policy::golden::{Golden, edge_observations, uniform_observations};
use scoutflow_policy::{Inference, Policy, PolicyKind};
use scoutflow_world::{
    Exploration, TransitCells, World, WorldConfig, search_observation, transit_observation,
};

/// Golden observations per policy.
const CASES: usize = 32;
/// Seed of the uniform draws (the same for every policy).
const SEED: u64 = 17;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Observations a vehicle meets, computed by the world model (empty when the map cannot be
/// read: the uniform draws fill up).
fn real_states(kind: PolicyKind) -> Result<Vec<(String, Vec<f32>)>, String> {
    let vel = |vx: f64, vy: f64, w: f64| BodyVelocity {
        vx_mps: vx,
        vy_mps: vy,
        yaw_rate_radps: w,
    };
    let pose = |x: f64, y: f64, yaw: f64| Pose2 {
        x_m: x,
        y_m: y,
        yaw_rad: yaw,
    };
    match kind {
        PolicyKind::Search => {
            let map = load_map(&repo().join("maps/case1-empty.yaml")).map_err(|e| e.to_string())?;
            let world = World::new(map, WorldConfig::default());
            let mut half = Exploration::new(&world);
            for k in 0..10 {
                half.mark_seen(&world, [1.0 + k as f64 * 0.5, 1.0 + k as f64 * 0.2]);
                half.mark_seen(&world, [1.0, 1.0 + k as f64 * 0.9]);
            }
            let fresh = Exploration::new(&world);
            let cases = [
                ("start", &fresh, pose(5.0, 5.0, 0.0), vel(0.0, 0.0, 0.0)),
                ("corner", &fresh, pose(0.6, 0.7, 0.8), vel(0.3, -0.1, 0.2)),
                (
                    "half explored",
                    &half,
                    pose(3.0, 6.0, 2.5),
                    vel(0.2, 0.2, -0.3),
                ),
                (
                    "near a wall",
                    &half,
                    pose(9.4, 2.0, -1.2),
                    vel(-0.4, 0.1, 0.0),
                ),
            ];
            Ok(cases
                .into_iter()
                .map(|(what, exp, p, v)| {
                    let obs = search_observation(&world, exp, 0, &p, &v, &[]);
                    (format!("case1-empty room 0, {what}"), obs.to_vec())
                })
                .collect())
        }
        PolicyKind::Transit => {
            let map =
                load_map(&repo().join("maps/case2-transit.yaml")).map_err(|e| e.to_string())?;
            let world = World::new(map, WorldConfig::default());
            let rooms = world.map().rooms.len();
            let from = [5.0, 15.0];
            let target = rooms.saturating_sub(1);
            let path = world
                .transit_path(from, target)
                .map_err(|e| e.to_string())?;
            let cells = TransitCells::new(&path, target);
            let poses = [
                ("start", pose(5.0, 15.0, 0.0), vel(0.0, 0.0, 0.0)),
                ("turned", pose(5.5, 14.0, -1.3), vel(0.3, 0.0, 0.1)),
                ("moving", pose(6.5, 15.5, 0.4), vel(0.45, -0.05, -0.2)),
            ];
            Ok(poses
                .into_iter()
                .map(|(what, p, v)| {
                    let obs = transit_observation(&world, &cells, &p, &v, &[]);
                    (
                        format!("case2-transit to room {target}, {what}"),
                        obs.to_vec(),
                    )
                })
                .collect())
        }
        PolicyKind::Global => Ok(Vec::new()),
    }
}

fn observations(policy: &Policy) -> Vec<(String, Vec<f32>)> {
    let sidecar = policy.sidecar();
    let [low, high] = edge_observations(sidecar);
    let mut cases = vec![("lowest".to_string(), low), ("highest".to_string(), high)];
    match real_states(policy.kind()) {
        Ok(real) => cases.extend(real),
        Err(e) => eprintln!(
            "{}: no real states ({e}); uniform draws instead",
            policy.name()
        ),
    }
    let left = CASES.saturating_sub(cases.len());
    cases.extend(
        uniform_observations(sidecar, left, SEED)
            .into_iter()
            .enumerate()
            .map(|(i, obs)| (format!("uniform {i}"), obs)),
    );
    cases
}

fn golden_path(onnx: &Path) -> PathBuf {
    let name = onnx
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    repo().join("policies/golden").join(format!("{name}.json"))
}

fn run(onnx: &Path, check: bool) -> Result<String, String> {
    let policy = Policy::load_with(onnx, Inference::Exact).map_err(|e| e.to_string())?;
    let path = golden_path(onnx);
    if check {
        let golden = Golden::read(&path).map_err(|e| e.to_string())?;
        let drift = golden.check(&policy);
        if drift.is_empty() {
            return Ok(format!(
                "ok {}: {} cases bit for bit",
                policy.name(),
                golden.cases.len()
            ));
        }
        return Err(drift.join("\n"));
    }
    let golden = Golden::compute(&policy, &observations(&policy)).map_err(|e| e.to_string())?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    std::fs::write(&path, golden.to_json()).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(format!(
        "wrote {} ({} cases)",
        path.display(),
        golden.cases.len()
    ))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        eprintln!("usage: golden [--check] [POLICY.onnx ...] (default: every policies/*.onnx)");
        return ExitCode::from(2);
    }
    let check = args.iter().any(|a| a == "--check");
    let mut files: Vec<PathBuf> = args
        .iter()
        .filter(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .collect();
    if files.is_empty() {
        let dir = repo().join("policies");
        match std::fs::read_dir(&dir) {
            Ok(entries) => {
                files = entries
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|e| e == "onnx"))
                    .collect();
                files.sort();
            }
            Err(e) => {
                eprintln!("{}: {e}", dir.display());
                return ExitCode::FAILURE;
            }
        }
    }
    let mut failed = 0;
    for f in &files {
        match run(f, check) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("{}: {e}", f.display());
                failed += 1;
            }
        }
    }
    if failed > 0 {
        eprintln!("{failed} of {} policies failed", files.len());
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
