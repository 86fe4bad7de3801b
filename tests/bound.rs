//! A bound is a bound (SPEC.md "Kinematic lower bound"): every evaluation case (1, 2, 3, the
//! swarm, the generalisation rooms), clean and noisy, every planner stack (the scripted planner,
//! the lane search, every shipped search and transit policy, each alone and guarded, the learned
//! Case 3 stack, the greedy global planner), and no trial that reached its goal may beat its
//! `bound_s` (Case 1: no trial may reach 90 % of the room before its bound to 90 %).
//!
//! `SCOUTFLOW_BOUND_TRIALS=N` flies N trials a cell (default 1, what CI flies); the sweep of
//! record (docs/measurements.md) ran it with more. The test prints how many trials it checked.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use scoutflow_eval::{
    CASE3_SEED, Case1Options, Case2Options, Case3Options, Contender, Trial, eval_case1, eval_case2,
    eval_case3, lanes_contender, scripted_contender,
};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::guard::GuardConfig;
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_map::{RoomKind, load_map};
use scoutflow_policy::{OnnxLocalPolicy, Policy, PolicyKind};
use scoutflow_runner::{MissionConfig, SwarmConfig, run_swarm};
use scoutflow_vehicle::{Limits, PoseNoise};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn trials() -> usize {
    std::env::var("SCOUTFLOW_BOUND_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1)
}

fn policies(kind: PolicyKind) -> Vec<Policy> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("policies"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "onnx"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| Policy::load(f).unwrap())
        .filter(|p| p.kind() == kind)
        .collect()
}

/// A contender of one policy: a search policy searches its room kinds (the scripted planner
/// transits); a transit policy transits (the scripted planner searches).
fn contender(policy: Policy) -> Contender {
    let limits = Limits::default();
    let is_search = policy.kind() == PolicyKind::Search;
    Contender {
        name: policy.name().to_string(),
        room_kinds: if is_search {
            policy.sidecar().room_kinds.clone()
        } else {
            vec![RoomKind::Empty, RoomKind::OneObstacle]
        },
        make: Box::new(move || {
            let onnx = OnnxLocalPolicy::new(policy.clone()).map_err(|e| e.to_string())?;
            Ok(if is_search {
                LocalPlanner::new(
                    limits,
                    Box::new(onnx),
                    Box::new(ScriptedTransit::new(limits)),
                )
            } else {
                LocalPlanner::new(
                    limits,
                    Box::new(ScriptedSearch::new(limits)),
                    Box::new(onnx),
                )
            })
        }),
    }
}

/// Each contender alone, then guarded.
fn with_guards(make: &dyn Fn() -> Vec<Contender>) -> Vec<Contender> {
    let mut all = make();
    all.extend(
        make()
            .into_iter()
            .map(|c| c.guarded(GuardConfig::default())),
    );
    all
}

/// Trials checked, and the one that came closest to its bound (time over bound, which trial).
#[derive(Default)]
struct Tally {
    checked: usize,
    tightest: Option<(f64, String)>,
}

impl Tally {
    /// Counts one trial that took `time_s` against `bound_s` (`None`: it did not reach its goal).
    fn count(&mut self, time_s: Option<f64>, bound_s: f64, label: impl FnOnce() -> String) {
        self.checked += 1;
        if let Some(t) = time_s.filter(|_| bound_s > 0.0) {
            let ratio = t / bound_s;
            if self.tightest.as_ref().is_none_or(|(r, _)| ratio < *r) {
                self.tightest = Some((ratio, label()));
            }
        }
    }
}

/// Fails, naming the trial, if it reached its goal faster than its bound.
fn check(trial: &Trial, tally: &mut Tally) {
    if let (Some(t90), Some(b90)) = (trial.time_to_90_s, trial.bound_90_s) {
        assert!(
            t90 >= b90,
            "{} {} {} seed {}: 90 % at {t90:.2} s, before its bound {b90:.2} s",
            trial.policy,
            trial.environment,
            trial.pose,
            trial.seed
        );
    }
    if trial.completed {
        assert!(
            trial.time_s >= trial.bound_s,
            "{} {} {} seed {}: done at {:.2} s, before its bound {:.2} s",
            trial.policy,
            trial.environment,
            trial.pose,
            trial.seed,
            trial.time_s,
            trial.bound_s
        );
    }
    let label = || {
        format!(
            "{} {} {} seed {}",
            trial.policy, trial.environment, trial.pose, trial.seed
        )
    };
    match (trial.time_to_90_s, trial.bound_90_s) {
        (Some(t90), Some(b90)) => tally.count(Some(t90), b90, label),
        _ => tally.count(
            trial.completed.then_some(trial.time_s),
            trial.bound_s,
            label,
        ),
    }
}

#[test]
fn no_trial_of_any_case_beats_its_bound() {
    let n = trials();
    let mut tally = Tally::default();
    let search = || {
        let mut c = vec![
            scripted_contender(Limits::default()),
            lanes_contender(Limits::default(), 1.0),
        ];
        c.extend(policies(PolicyKind::Search).into_iter().map(contender));
        c
    };
    // Case 1, and the generalisation rooms (each set a folder of case 1 rooms).
    let mut dirs = vec![repo().join("maps")];
    let mut sets: Vec<PathBuf> = std::fs::read_dir(repo().join("maps/generalise"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    sets.sort();
    dirs.extend(sets);
    for dir in dirs {
        let opts = Case1Options {
            trials: n,
            maps_dir: dir,
            ..Case1Options::default()
        };
        let report = eval_case1(&with_guards(&search), &opts, &mut |_| {}).unwrap();
        for t in &report.trials {
            check(t, &mut tally);
        }
    }
    // Case 1 at the small camera: the scripted planner, the lanes and the small-camera policy.
    let small = || {
        let mut c = vec![
            scripted_contender(Limits::default()),
            lanes_contender(Limits::default(), 0.5),
        ];
        c.extend(
            policies(PolicyKind::Search)
                .into_iter()
                .filter(|p| p.name() == "search-iris-cover")
                .map(contender),
        );
        c
    };
    let opts = Case1Options {
        trials: n,
        view_radius_m: 0.5,
        maps_dir: repo().join("maps"),
        ..Case1Options::default()
    };
    for t in &eval_case1(&with_guards(&small), &opts, &mut |_| {})
        .unwrap()
        .trials
    {
        check(t, &mut tally);
    }
    // Case 2: the scripted transit and every transit policy.
    let transit = || {
        let mut c = vec![scripted_contender(Limits::default())];
        c.extend(policies(PolicyKind::Transit).into_iter().map(contender));
        c
    };
    let opts = Case2Options {
        trials: 2 * n,
        maps_dir: repo().join("maps"),
        ..Case2Options::default()
    };
    for t in &eval_case2(&with_guards(&transit), &opts, &mut |_| {})
        .unwrap()
        .trials
    {
        check(t, &mut tally);
    }
    // Case 3: the scripted planner (exact and greedy global planners) and the learned stack,
    // alone and guarded.
    let learned = |guard: bool| Contender {
        name: if guard { "learned+guard" } else { "learned" }.to_string(),
        room_kinds: vec![RoomKind::Empty, RoomKind::OneObstacle, RoomKind::General],
        make: Box::new(move || {
            let limits = Limits::default();
            let mut lp = LocalPlanner::new(
                limits,
                Box::new(ScriptedSearch::new(limits)),
                Box::new(OnnxLocalPolicy::load(repo().join("policies/transit-dart.onnx")).unwrap()),
            );
            for f in ["search-iris-dart.onnx", "search-iris-cover-obstacle.onnx"] {
                let p = Policy::load(repo().join("policies").join(f)).unwrap();
                for kind in p.sidecar().room_kinds.clone() {
                    lp.set_search_policy(kind, Box::new(OnnxLocalPolicy::new(p.clone()).unwrap()));
                }
            }
            if guard {
                lp.set_guard(Some(GuardConfig::default()));
            }
            Ok(lp)
        }),
    };
    for global in ["exact", "greedy"] {
        let opts = Case3Options {
            maps_dir: repo().join("maps"),
            noisy_seeds: (1..=n as u64).map(|i| CASE3_SEED + i).collect(),
            global_planner: global.to_string(),
            ..Case3Options::default()
        };
        let stacks = if global == "exact" {
            vec![
                scripted_contender(Limits::default()),
                learned(false),
                learned(true),
            ]
        } else {
            vec![scripted_contender(Limits::default())]
        };
        let report = eval_case3(&opts, &stacks, &mut |_| {}).unwrap();
        for r in &report.rows {
            if let Some(t) = r.time_s {
                assert!(
                    t >= r.bound_s,
                    "case 3 {} {} {} seed {} ({global}): {t:.2} s, before its bound {:.2} s",
                    r.planner,
                    r.world,
                    r.pose,
                    r.seed,
                    r.bound_s
                );
            }
            tally.count(r.time_s, r.bound_s, || {
                format!(
                    "case 3 {} {} {} seed {} ({global})",
                    r.planner, r.world, r.pose, r.seed
                )
            });
        }
    }
    // The swarm: 1, 2, 4 and 8 vehicles on the Case 3 worlds and the larger maps.
    for world in scoutflow_eval::SWARM_WORLDS {
        let map = load_map(&repo().join(format!("maps/{world}.yaml"))).unwrap();
        for vehicles in [1usize, 2, 4, 8] {
            for noisy in [false, true] {
                for i in 0..n as u64 {
                    let mut m = MissionConfig::new(map.clone());
                    m.noise = PoseNoise::when(noisy);
                    m.seed = scoutflow_runner::seeds::EVAL_SEED + 70_000 + i;
                    let cfg = SwarmConfig::new(m, vehicles);
                    let s = run_swarm(&cfg, &|| LocalPlanner::scripted(Limits::default())).unwrap();
                    if s.completed {
                        assert!(
                            s.sim_time_s >= s.bound_s,
                            "swarm {world} x{vehicles} noisy {noisy} seed {}: {:.2} s, before its bound {:.2} s",
                            cfg.mission.seed,
                            s.sim_time_s,
                            s.bound_s
                        );
                    }
                    tally.count(s.completed.then_some(s.sim_time_s), s.bound_s, || {
                        format!(
                            "swarm {world} x{vehicles} noisy {noisy} seed {}",
                            cfg.mission.seed
                        )
                    });
                }
            }
        }
    }
    let checked = tally.checked;
    let (ratio, which) = tally
        .tightest
        .unwrap_or((f64::NAN, "none reached its goal".into()));
    eprintln!(
        "bound test: {checked} trials and missions flown, none beat its bound; the closest took {ratio:.3}x its bound ({which})"
    );
    assert!(checked > 100, "{checked}");
}
