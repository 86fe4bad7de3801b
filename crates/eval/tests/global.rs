#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The global evaluation: the harness against the env's own solution, the mission's exact
//! planner, a deliberately bad decider, and the shipped global policies.

use std::path::{Path, PathBuf};

use scoutflow_env::{Env, GlobalConfig, GlobalEnv, LocationEncoding, MoveCost};
use scoutflow_eval::{
    FOUR_ROOM_GRAPH_NAMES, GlobalDecider, GlobalOptions, GlobalWorld, PolicyDecider, SolverDecider,
    StateOptions, eval_global, q_from_values, score_decider, score_solver, score_worlds,
    scored_states, tour_values, training_config,
};
use scoutflow_global_planner::GlobalPlannerKind;
use scoutflow_map::load_map;
use scoutflow_policy::Policy;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn policy(name: &str) -> Policy {
    Policy::load(repo().join(format!("policies/{name}.onnx"))).unwrap()
}

fn six_graphs(cfg: GlobalConfig) -> Vec<GlobalWorld> {
    (0..6)
        .map(|k| GlobalWorld::four_room(k, [0, 1, 2, 3], cfg).unwrap())
        .collect()
}

fn office8(cfg: GlobalConfig) -> GlobalWorld {
    GlobalWorld::from_map(load_map(&repo().join("maps/office-8.yaml")).unwrap(), cfg).unwrap()
}

fn distance() -> GlobalConfig {
    GlobalConfig {
        cost: MoveCost::Distance,
        ..GlobalConfig::default()
    }
}

/// The lowest-index unsearched room, wherever the vehicle is: leaves an unsearched current room.
fn lowest_unsearched(env: &GlobalEnv) -> Option<usize> {
    env.state().1.iter().position(|&s| !s)
}

#[test]
fn q_values_from_one_solution_are_the_envs_q_values() {
    for cfg in [GlobalConfig::default(), distance()] {
        for w in six_graphs(cfg) {
            let mut env = w.env.clone();
            let v = env.solve();
            let (states, sampled) = scored_states(4, &StateOptions::default());
            assert!(!sampled);
            for (mask, loc) in states {
                let searched: Vec<bool> = (0..4).map(|r| mask & (1 << r) != 0).collect();
                env.set_state(loc, &searched).unwrap();
                assert_eq!(q_from_values(&env, &v, loc, &searched), env.q_values());
            }
        }
    }
    let mut env = office8(distance()).env;
    let v = env.solve();
    let opts = StateOptions {
        max_exhaustive: 0,
        samples: 50,
        seed: 7,
    };
    for (mask, loc) in scored_states(10, &opts).0 {
        let searched: Vec<bool> = (0..10).map(|r| mask & (1 << r) != 0).collect();
        env.set_state(loc, &searched).unwrap();
        assert_eq!(q_from_values(&env, &v, loc, &searched), env.q_values());
    }
}

#[test]
fn the_four_room_worlds_are_the_graphs_the_env_trains_on() {
    // GlobalEnv::four_room draws graph k at a reset; find a seed for each k (no relabelling).
    let cfg = GlobalConfig::default();
    let mut found = [false; 6];
    for seed in 0..200 {
        let mut env = GlobalEnv::four_room(cfg).unwrap();
        env.reset(Some(seed)).unwrap();
        let k = env.graph_index().unwrap();
        if found[k] {
            continue;
        }
        found[k] = true;
        let mut ours = GlobalWorld::four_room(k, [0, 1, 2, 3], cfg).unwrap().env;
        assert_eq!(ours.adjacency(), env.adjacency());
        for (mask, loc) in scored_states(4, &StateOptions::default()).0 {
            let searched: Vec<bool> = (0..4).map(|r| mask & (1 << r) != 0).collect();
            env.set_state(loc, &searched).unwrap();
            ours.set_state(loc, &searched).unwrap();
            assert_eq!(ours.observation(), env.observation());
            assert_eq!(ours.q_values(), env.q_values());
        }
    }
    assert_eq!(found, [true; 6]);
    // 38 labelled connected graphs on four rooms: 12 + 4 + 3 + 12 + 6 + 1.
    let counts: Vec<usize> = (0..6)
        .map(|k| GlobalWorld::four_room_labellings(k, cfg).unwrap().len())
        .collect();
    assert_eq!(counts, vec![12, 4, 3, 12, 6, 1]);
}

#[test]
fn states_are_every_non_terminal_state_or_a_seeded_sample() {
    let (all, sampled) = scored_states(4, &StateOptions::default());
    assert!(!sampled);
    assert_eq!(all.len(), 4 * 15);
    assert!(all.iter().all(|&(m, l)| m < 15 && l < 4));
    let opts = StateOptions {
        max_exhaustive: 1000,
        samples: 500,
        seed: 3,
    };
    let (a, sampled) = scored_states(12, &opts);
    assert!(sampled);
    assert_eq!(a.len(), 500);
    assert!(a.windows(2).all(|w| w[0] < w[1]), "distinct and sorted");
    assert!(a.iter().all(|&(m, l)| m < 4095 && l < 12));
    assert_eq!(scored_states(12, &opts).0, a, "same seed, same sample");
    let other = StateOptions { seed: 4, ..opts };
    assert_ne!(scored_states(12, &other).0, a);
}

#[test]
fn the_exact_solver_scores_100_percent_and_a_bad_decider_does_not() {
    let opts = StateOptions::default();
    let mut bad_below_100 = 0;
    for cfg in [GlobalConfig::default(), distance()] {
        for w in six_graphs(cfg) {
            let exact =
                score_solver(std::slice::from_ref(&w), GlobalPlannerKind::Exact, &opts).unwrap();
            assert_eq!((exact.states, exact.optimal), (60, 60), "{}", w.name);
            assert_eq!(exact.tour_optimal, 60);
            assert_eq!(exact.rollout_steps_optimal, exact.rollout_steps);
            assert_eq!(exact.no_action, 0);
            assert!(exact.max_regret <= 1e-9 && exact.worst.is_none());
            assert_eq!((exact.rollouts, exact.incomplete), (4, 0));
            assert!((exact.max_cost_ratio.unwrap() - 1.0).abs() < 1e-5);
            assert!((exact.max_distance_ratio.unwrap() - 1.0).abs() < 1e-9);

            let mut bad = lowest_unsearched;
            let s = score_decider(&w, &mut bad, &opts).unwrap();
            assert_eq!(s.states, 60);
            if s.optimal < s.states {
                bad_below_100 += 1;
                let worst = s.worst.as_ref().unwrap();
                assert!(worst.regret > 1e-6);
                assert!(!worst.optimal.contains(&worst.action.unwrap()));
                assert!(s.mean_regret > 0.0);
            }
        }
    }
    // Leaving an unsearched current room is never optimal, on every graph and cost.
    assert_eq!(bad_below_100, 12);

    // A decider that never decides: every state counted without a decision, no rollout done.
    let w = GlobalWorld::four_room(0, [0, 1, 2, 3], GlobalConfig::default()).unwrap();
    let mut none = |_: &GlobalEnv| None;
    let s = score_decider(&w, &mut none, &opts).unwrap();
    assert_eq!((s.optimal, s.no_action, s.incomplete), (0, 60, 4));
    assert!(s.mean_cost_ratio.is_none());
    assert!(s.worst.unwrap().regret.is_infinite());
}

#[test]
fn on_office_8_the_exact_planner_loses_only_where_the_distances_are_not_a_metric() {
    let w = office8(distance());
    // Transit distances run from a room's anchor to the first cell inside the target room, so
    // a detour through a room skips the leg from its door to its anchor: 5 -> 0 -> 6 is
    // 13 + 3.5 m, 5 -> 6 is 21.5 m.
    assert_eq!(
        (w.dist[5][0], w.dist[0][6], w.dist[5][6]),
        (13.0, 3.5, 21.5)
    );
    let opts = StateOptions::default();
    let s = score_solver(std::slice::from_ref(&w), GlobalPlannerKind::Exact, &opts).unwrap();
    assert_eq!(s.states, 10 * 1023);
    assert!(!s.sampled);
    assert_eq!((s.no_action, s.incomplete), (0, 0));
    // Measured (docs/eval/global.md): the env's Q-values prefer such detours in 2133 states;
    // solve()'s own tours do in 793, every one a state whose current room is unsearched (the
    // planner searches it at once; the tour keeps it for a detour later).
    assert_eq!((s.optimal, s.tour_optimal), (8097, 9437));
    let mut env = w.env.clone();
    let v = env.solve();
    let mut exact = SolverDecider::new(GlobalPlannerKind::Exact, w.dist.clone()).unwrap();
    let mut losses = 0;
    for (mask, loc) in scored_states(10, &opts).0 {
        let searched: Vec<bool> = (0..10).map(|r| mask & (1 << r) != 0).collect();
        env.set_state(loc, &searched).unwrap();
        let t = tour_values(&env, &v, loc, &searched);
        let best = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(best, v[mask * 10 + loc], "the tour terms are solve()'s");
        let a = GlobalDecider::decide(&mut exact, &env).unwrap();
        if t[a] < best - 1e-6 {
            losses += 1;
            assert!(!searched[loc] && a == loc);
        }
    }
    assert_eq!(losses, 793);
    // Its rollouts fly the shortest tours that search the start room first: within 4 % of
    // solve()'s optimum, which may come back through the start room.
    assert!((s.mean_cost_ratio.unwrap() - 1.007).abs() < 5e-4);
    assert!(s.max_cost_ratio.unwrap() < 1.04);
    // Greedy (nearest unsearched room) is worse.
    let g = score_solver(std::slice::from_ref(&w), GlobalPlannerKind::Greedy, &opts).unwrap();
    assert!(g.optimal < s.optimal && g.tour_optimal < s.tour_optimal);
    assert!(g.mean_cost_ratio.unwrap() > s.mean_cost_ratio.unwrap() + 0.1);
}

#[test]
fn shipped_global_4room_on_the_six_graphs() {
    let p = policy("global-4room");
    let cfg = training_config(&p).unwrap();
    assert_eq!(cfg.cost, MoveCost::Paper);
    assert_eq!(
        p.sidecar().training["environment"]["exploring_starts"],
        true
    );
    assert_eq!(cfg.location, LocationEncoding::OneHot);
    let opts = StateOptions::default();
    // Measured (docs/eval/global.md): optimal in every one of the 60 states of each graph, raw
    // argmax (as trained) and masked (as missions decide). The index-location policy it
    // replaced missed 4 to 6 a graph, all at room 2.
    for masked in [false, true] {
        for (k, w) in six_graphs(cfg).iter().enumerate() {
            let mut d = PolicyDecider::new(p.clone(), masked).unwrap();
            let s = score_decider(w, &mut d, &opts).unwrap();
            let name = FOUR_ROOM_GRAPH_NAMES[k];
            assert_eq!(d.error_count(), 0);
            assert_eq!((s.states, s.optimal), (60, 60), "{name} masked {masked}");
            assert_eq!(s.tour_optimal, s.optimal, "hop distances are a metric");
            assert!(s.worst.is_none(), "{name}");
            assert!(s.max_regret.abs() < 1e-9);
            // From every start room (nothing searched) it plays optimally all the way.
            assert_eq!((s.rollouts, s.incomplete), (4, 0));
            assert_eq!(
                s.rollout_steps_optimal, s.rollout_steps,
                "{name} masked {masked}"
            );
            assert!((s.max_cost_ratio.unwrap() - 1.0).abs() < 1e-6);
        }
    }
}

#[test]
fn shipped_global_4room_on_every_labelling() {
    let p = policy("global-4room");
    let cfg = training_config(&p).unwrap();
    for (masked, measured) in [(false, 38 * 60), (true, 38 * 60)] {
        let (mut states, mut optimal) = (0, 0);
        for k in 0..6 {
            let ws = GlobalWorld::four_room_labellings(k, cfg).unwrap();
            let mut d = PolicyDecider::new(p.clone(), masked).unwrap();
            let s = score_worlds(&ws, &mut d, &StateOptions::default()).unwrap();
            states += s.states;
            optimal += s.optimal;
            assert_eq!(s.rollout_steps_optimal, s.rollout_steps);
            assert_eq!(s.incomplete, 0);
        }
        assert_eq!((states, optimal), (38 * 60, measured), "masked {masked}");
    }
}

#[test]
fn shipped_global_nroom_on_office_8() {
    let p = policy("global-nroom");
    let cfg = training_config(&p).unwrap();
    assert_eq!(cfg.cost, MoveCost::Distance);
    let w = office8(cfg);
    let mut d = PolicyDecider::new(p, true).unwrap();
    let s = score_decider(&w, &mut d, &StateOptions::default()).unwrap();
    assert_eq!(d.error_count(), 0);
    assert_eq!((s.states, s.no_action, s.incomplete), (10 * 1023, 0, 0));
    // Measured (docs/eval/global.md): near the exact planner (8097 and 9437 of the states;
    // rollouts 1.007x) and better than the greedy one (7435, 7897; 1.131x). Trained with
    // exploring starts and a one-hot location; without them it was 2981, 3453 and 1.501x.
    assert_eq!((s.optimal, s.tour_optimal), (8036, 9104));
    assert!((s.mean_cost_ratio.unwrap() - 1.0117).abs() < 5e-4);
    assert!((s.max_cost_ratio.unwrap() - 1.0385).abs() < 5e-4);
    let g = score_solver(
        std::slice::from_ref(&w),
        GlobalPlannerKind::Greedy,
        &StateOptions::default(),
    )
    .unwrap();
    assert!(g.mean_cost_ratio.unwrap() > s.mean_cost_ratio.unwrap() + 0.1);
}

#[test]
fn the_report_has_rows_skips_maps_no_policy_fits_and_serialises() {
    let opts = GlobalOptions {
        maps_dir: repo().join("maps"),
        maps: vec!["case3-four-rooms".to_string(), "floor-12".to_string()],
        labellings: false,
        ..GlobalOptions::default()
    };
    let mut seen = 0;
    let report = eval_global(&[policy("global-4room")], &opts, &mut |_| seen += 1).unwrap();
    // Six graphs and case3-four-rooms: raw and masked policy rows, exact and greedy; floor-12.
    assert_eq!(report.rows.len(), 7 * 4 + 1);
    assert_eq!(seen, report.rows.len());
    let skipped = report.rows.last().unwrap();
    assert_eq!(skipped.world, "floor-12");
    assert!(skipped.score.is_none() && skipped.note.is_some());
    let json: serde_json::Value = serde_json::to_value(&report).unwrap();
    assert_eq!(json["case"], "global");
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows[0]["policy"], "global-4room");
    assert_eq!(rows[0]["world"], "path");
    assert_eq!(rows[0]["cost"], "paper");
    assert_eq!(rows[0]["states"], 60);
    assert!(rows.last().unwrap().get("states").is_none());
    let md = report.markdown();
    assert_eq!(md.lines().count(), 2 + report.rows.len());
    assert!(md.contains("| exact | path | 4 | paper | raw | 60 | 60 (100.0 %) | 60 (100.0 %) |"));
    assert!(md.contains("| global-4room | path | 4 | paper | masked | 60 | 60 (100.0 %) |"));
    assert!(
        report.policies_optimal(),
        "global-4room is optimal in every state of every world it fits"
    );
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let local = policy("transit");
    let e = PolicyDecider::new(local, true).unwrap_err().to_string();
    assert!(e.contains("transit") && e.contains("global"), "{e}");
    let cfg = GlobalConfig::default();
    assert!(GlobalWorld::four_room(6, [0, 1, 2, 3], cfg).is_err());
    let e = GlobalWorld::four_room(0, [0, 0, 2, 3], cfg).unwrap_err();
    assert!(e.to_string().contains("permutation"), "{e}");
    let opts = GlobalOptions {
        maps_dir: repo().join("maps"),
        maps: vec!["no-such-map".to_string()],
        ..GlobalOptions::default()
    };
    let e = eval_global(&[], &opts, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("no-such-map"), "{e}");
}
