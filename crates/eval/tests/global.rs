#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The global evaluation: the exact plan as yardstick, gaps against a rollout simulated step by
//! step, the planners, deliberately bad deciders, the shipped global policies, policies that
//! cannot represent a world, and the report.

use std::path::{Path, PathBuf};

use scoutflow_env::{Env, GlobalConfig, GlobalEnv, MoveCost};
use scoutflow_eval::{
    FOUR_ROOM_GRAPH_NAMES, GlobalDecider, GlobalEvalError, GlobalOptions, GlobalWorld,
    PolicyDecider, SolverDecider, eval_global, q_from_values, score_decider, score_solver,
    score_worlds, scored_states, tour_values,
};
use scoutflow_global_planner::{GlobalObservation, GlobalPlanner, GlobalPlannerKind};
use scoutflow_map::load_map;
use scoutflow_policy::Policy;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn policy(name: &str) -> Policy {
    Policy::load(repo().join(format!("policies/{name}.onnx"))).unwrap()
}

fn six_graphs() -> Vec<GlobalWorld> {
    (0..6)
        .map(|k| GlobalWorld::four_room(k, [0, 1, 2, 3]).unwrap())
        .collect()
}

fn map_world(name: &str) -> GlobalWorld {
    GlobalWorld::from_map(&load_map(&repo().join(format!("maps/{name}.yaml"))).unwrap()).unwrap()
}

fn opts(cost: MoveCost) -> GlobalOptions {
    GlobalOptions {
        maps_dir: repo().join("maps"),
        cost,
        ..GlobalOptions::default()
    }
}

fn searched_of(n: usize, mask: usize) -> Vec<bool> {
    (0..n).map(|r| mask & (1 << r) != 0).collect()
}

/// The lowest-index unsearched room, wherever the vehicle is: leaves an unsearched current room.
fn lowest_unsearched(_: &GlobalWorld, _: usize, searched: &[bool]) -> Option<usize> {
    searched.iter().position(|&s| !s)
}

/// Transit flown, metres, by `planner` from (`loc`, `searched`) until every room is searched,
/// stepped one macro action at a time (a move charged the shortest transit); `None` if it
/// stops or takes more than 100 actions.
fn simulate(
    w: &GlobalWorld,
    planner: &GlobalPlanner,
    loc: usize,
    searched: &[bool],
) -> Option<f64> {
    let (mut loc, mut searched, mut flown) = (loc, searched.to_vec(), 0.0);
    for _ in 0..100 {
        if searched.iter().all(|&s| s) {
            return Some(flown);
        }
        let obs = GlobalObservation {
            location: loc,
            searched: searched.clone(),
        };
        let a = planner.decide(&obs).unwrap()?;
        if a == loc {
            assert!(!searched[a], "the planners never search a room twice");
            searched[a] = true;
        } else {
            flown += w.closure()[loc][a];
            loc = a;
        }
    }
    None
}

#[test]
fn the_four_room_worlds_are_the_graphs_the_env_trains_on() {
    // GlobalEnv::four_room draws graph k at a reset; find a seed for each k (no relabelling).
    let mut found = [false; 6];
    for seed in 0..200 {
        let mut env = GlobalEnv::four_room(GlobalConfig::default()).unwrap();
        env.reset(Some(seed)).unwrap();
        let k = env.graph_index().unwrap();
        if std::mem::replace(&mut found[k], true) {
            continue;
        }
        let ours = GlobalWorld::four_room(k, [0, 1, 2, 3]).unwrap();
        assert_eq!(ours.adjacency, env.adjacency());
        assert_eq!(ours.name, FOUR_ROOM_GRAPH_NAMES[k]);
        // A hop is 10 m; the env's distance-aware cost charges 0.1 per hop.
        for a in 0..4 {
            for b in (0..4).filter(|&b| b != a) {
                let hops = ours.dist[a][b] / 10.0;
                assert!((1.0..=3.0).contains(&hops));
                let cost = GlobalConfig {
                    cost: MoveCost::Distance,
                    ..GlobalConfig::default()
                };
                let mut d = GlobalEnv::four_room(cost).unwrap();
                d.reset(Some(seed)).unwrap();
                assert!((d.move_cost(a, b).unwrap() - 0.1 * hops).abs() < 1e-12);
            }
        }
    }
    assert_eq!(found, [true; 6]);
    // 38 labelled connected graphs on four rooms: 12 + 4 + 3 + 12 + 6 + 1.
    let counts: Vec<usize> = (0..6)
        .map(|k| GlobalWorld::four_room_labellings(k).unwrap().len())
        .collect();
    assert_eq!(counts, vec![12, 4, 3, 12, 6, 1]);
    assert_eq!(scored_states(4).count(), 60);
    assert!(scored_states(4).all(|(m, l)| m < 15 && l < 4));
}

#[test]
fn office_8_distances_break_the_triangle_inequality_and_the_plan_goes_through_rooms() {
    let w = map_world("office-8");
    // Transit distances run from a room's anchor to the first cell inside the target room, so
    // a detour through a room skips the leg from its door to its anchor. (Issue 18: the paths
    // are planned with the vehicle's real clearance, no longer L1 on 0.5 m cells, so the
    // lengths are no longer multiples of 0.5 m; measured.)
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
    let (d50, d06, d56) = (w.dist[5][0], w.dist[0][6], w.dist[5][6]);
    assert!(
        close(d50, 16.939863) && close(d06, 4.65) && close(d56, 22.639863),
        "{:?}",
        (d50, d06, d56)
    );
    // Through room 0 it is 21.59 m; the closure finds a shorter chain still.
    assert!(d50 + d06 < d56);
    assert!(close(w.closure()[5][6], 20.847126), "{}", w.closure()[5][6]);
    // The straight-to-unsearched optimum (Held-Karp over the distances as given, the solver
    // before the closure) is longer than the exact plan's in many states: that solver was not
    // optimal for the distances it was given.
    let (mut longer, mut states) = (0, 0);
    for (mask, loc) in scored_states(10) {
        let mut searched = searched_of(10, mask);
        searched[loc] = true;
        let todo: Vec<usize> = (0..10).filter(|&r| !searched[r]).collect();
        let best = w.plan().remaining(loc, &searched).unwrap();
        assert_eq!(best.unreached, 0);
        let direct = direct_held_karp(&w.dist, loc, &todo);
        assert!(best.transit_m <= direct + 1e-9);
        longer += usize::from(best.transit_m < direct - 1e-9);
        states += 1;
    }
    assert_eq!(states, 10 * 1023);
    assert_eq!(longer, 4992, "measured");
}

fn direct_held_karp(d: &[Vec<f64>], start: usize, todo: &[usize]) -> f64 {
    let k = todo.len();
    if k == 0 {
        return 0.0;
    }
    let full = (1usize << k) - 1;
    let mut c = vec![f64::INFINITY; (full + 1) * k];
    for j in 0..k {
        c[(1 << j) * k + j] = d[start][todo[j]];
    }
    for m in 1..=full {
        for j in (0..k).filter(|&j| m & (1 << j) != 0) {
            let v = c[m * k + j];
            for nj in (0..k).filter(|&nj| m & (1 << nj) == 0) {
                let at = (m | 1 << nj) * k + nj;
                c[at] = c[at].min(v + d[todo[j]][todo[nj]]);
            }
        }
    }
    (0..k)
        .map(|j| c[full * k + j])
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn q_and_tour_values_agree_with_the_plan() {
    let mut worlds = six_graphs();
    worlds.push(map_world("office-8"));
    for w in &worlds {
        let n = w.rooms();
        for (mask, loc) in scored_states(n) {
            let searched = searched_of(n, mask);
            let v = w.plan().remaining(loc, &searched).unwrap().transit_m;
            let q = q_from_values(w, loc, &searched);
            let t = tour_values(w, loc, &searched);
            let min = |x: &[f64]| x.iter().copied().fold(f64::INFINITY, f64::min);
            assert!((min(&q) - v).abs() < 1e-9, "{} {mask} {loc}", w.name);
            assert!((min(&t) - v).abs() < 1e-9);
            if searched[loc] {
                assert!(
                    q[loc].is_infinite(),
                    "searching a searched room is no progress"
                );
            } else {
                assert_eq!(q[loc], v);
                assert_eq!(t[loc], v, "searching the current room first is always best");
            }
        }
    }
}

#[test]
fn the_exact_planner_has_no_gap_and_an_optimal_action_everywhere() {
    let mut worlds = six_graphs();
    for k in 0..6 {
        worlds.extend(GlobalWorld::four_room_labellings(k).unwrap());
    }
    worlds.push(map_world("office-8"));
    worlds.push(map_world("case3-hall"));
    for cost in [MoveCost::Distance, MoveCost::Paper] {
        for w in &worlds {
            let s = score_solver(
                std::slice::from_ref(w),
                GlobalPlannerKind::Exact,
                &opts(cost),
            )
            .unwrap();
            let n = w.rooms();
            assert_eq!(s.states, n * ((1 << n) - 1), "{}", w.name);
            assert_eq!(s.optimal, s.states, "{} {cost:?}", w.name);
            assert_eq!((s.incomplete, s.with_gap), (0, 0));
            assert_eq!((s.max_gap_s, s.start_max_gap_s), (Some(0.0), Some(0.0)));
            assert!(s.worst.is_none());
            assert_eq!(s.start_states, n);
        }
    }
    // The tabulated planner the evaluation asks decides as the mission's planner does.
    let w = map_world("office-8");
    let mission = GlobalPlanner::new(GlobalPlannerKind::Exact, w.dist.clone()).unwrap();
    let mut table = SolverDecider::new(GlobalPlannerKind::Exact);
    table.prepare(&w).unwrap();
    for (mask, loc) in scored_states(10) {
        let searched = searched_of(10, mask);
        let obs = GlobalObservation {
            location: loc,
            searched: searched.clone(),
        };
        assert_eq!(
            table.decide(&w, loc, &searched),
            mission.decide(&obs).unwrap()
        );
    }
}

#[test]
fn gaps_are_those_of_a_rollout_stepped_one_action_at_a_time() {
    let mut worlds = six_graphs();
    worlds.push(map_world("office-8"));
    worlds.push(map_world("case3-four-rooms-obstacles"));
    let o = opts(MoveCost::Distance);
    for w in &worlds {
        let n = w.rooms();
        let greedy = GlobalPlanner::new(GlobalPlannerKind::Greedy, w.dist.clone()).unwrap();
        let (mut sum, mut max, mut with_gap, mut states) = (0.0f64, 0.0f64, 0, 0);
        for (mask, loc) in scored_states(n) {
            let searched = searched_of(n, mask);
            let flown = simulate(w, &greedy, loc, &searched).unwrap();
            let gap_s = (flown - w.plan().remaining(loc, &searched).unwrap().transit_m) / 0.5;
            assert!(gap_s > -1e-9);
            sum += gap_s;
            max = max.max(gap_s);
            with_gap += usize::from(gap_s > 1e-6);
            states += 1;
        }
        let s = score_solver(std::slice::from_ref(w), GlobalPlannerKind::Greedy, &o).unwrap();
        assert_eq!((s.states, s.incomplete, s.with_gap), (states, 0, with_gap));
        assert!(
            (s.mean_gap_s.unwrap() - sum / states as f64).abs() < 1e-9,
            "{}",
            w.name
        );
        assert!((s.max_gap_s.unwrap() - max).abs() < 1e-9);
    }
}

#[test]
fn greedy_has_a_gap_under_the_distance_cost_that_the_paper_cost_cannot_see() {
    let path = GlobalWorld::four_room(0, [0, 1, 2, 3]).unwrap();
    let d = score_solver(
        std::slice::from_ref(&path),
        GlobalPlannerKind::Greedy,
        &opts(MoveCost::Distance),
    )
    .unwrap();
    // From room 2 of the path 0 - 1 - 2 - 3, nearest first (ties to the lower room) flies
    // 2 1 0 3: 10 + 10 + 30 m; the exact plan 2 3 1 0: 10 + 20 + 10 m. 10 m at 0.5 m/s.
    assert_eq!((d.optimal, d.with_gap, d.incomplete), (59, 2, 0));
    assert_eq!(d.max_gap_s, Some(20.0));
    let worst = d.worst.unwrap();
    assert_eq!((worst.location, worst.searched.len()), (2, 0));
    assert_eq!(worst.route, "2 1 0 3");
    assert_eq!(worst.exact_route, "2 3 1 0");
    assert_eq!(worst.gap_s, Some(20.0));
    // Under the paper's cost every move to an unsearched room ties: greedy is "optimal" in
    // every state, gaps and all.
    let p = score_solver(
        std::slice::from_ref(&path),
        GlobalPlannerKind::Greedy,
        &opts(MoveCost::Paper),
    )
    .unwrap();
    assert_eq!(p.optimal, 60);
    assert_eq!(p.max_gap_s, Some(20.0));
    // Measured (docs/eval/global.md once regenerated after issue 18's transit paths): the
    // larger maps.
    for (name, optimal, mean, max) in [
        ("office-8", 8462, 5.35, 28.19),
        ("floor-12", 3_927_340, 12.54, 81.98),
    ] {
        let w = map_world(name);
        let s = score_solver(
            std::slice::from_ref(&w),
            GlobalPlannerKind::Greedy,
            &opts(MoveCost::Distance),
        )
        .unwrap();
        let n = w.rooms();
        assert_eq!(s.states, n * ((1 << n) - 1));
        assert_eq!((s.optimal, s.incomplete), (optimal, 0), "{name}");
        assert!((s.mean_gap_s.unwrap() - mean).abs() < 0.005, "{name} {s:?}");
        assert!((s.max_gap_s.unwrap() - max).abs() < 0.005, "{name} {s:?}");
    }
}

#[test]
fn the_harness_can_fail() {
    let o = opts(MoveCost::Distance);
    let paper = opts(MoveCost::Paper);
    for w in six_graphs() {
        for cost in [&o, &paper] {
            // Leaving an unsearched current room is never optimal and costs transit.
            let s = score_decider(&w, &mut lowest_unsearched, cost).unwrap();
            assert!(s.optimal < s.states, "{}", w.name);
            assert!(s.with_gap > 0 && s.max_gap_s.unwrap() > 0.0);
            assert_eq!(s.incomplete, 0);
        }
    }
    let w = GlobalWorld::four_room(0, [0, 1, 2, 3]).unwrap();
    // Never decides: every state incomplete, no gap figure.
    let mut none = |_: &GlobalWorld, _: usize, _: &[bool]| -> Option<usize> { None };
    let s = score_decider(&w, &mut none, &o).unwrap();
    assert_eq!((s.optimal, s.incomplete, s.with_gap), (0, 60, 0));
    assert_eq!((s.mean_gap_s, s.max_gap_s), (None, None));
    let worst = s.worst.unwrap();
    assert_eq!(worst.gap_s, None);
    assert_eq!(worst.route, "-> no decision");
    // Always "search here": stuck once the current room is searched.
    let mut here = |_: &GlobalWorld, loc: usize, _: &[bool]| Some(loc);
    let s = score_decider(&w, &mut here, &o).unwrap();
    // Only where the current room is the last one left does it finish.
    assert_eq!((s.incomplete, s.with_gap), (56, 0));
    assert_eq!(s.worst.unwrap().route, "0 -> 0 searched again");
    // Bounces between rooms 0 and 1 once they are searched: a cycle.
    let mut bounce = |_: &GlobalWorld, loc: usize, searched: &[bool]| {
        Some(if !searched[loc] { loc } else { 1 - loc.min(1) })
    };
    let s = score_decider(&w, &mut bounce, &o).unwrap();
    assert!(s.incomplete > 0);
    assert!(s.worst.unwrap().route.ends_with("-> moves in a cycle"));
    // A bad speed is refused.
    let bad = GlobalOptions {
        speed_mps: 0.0,
        ..o.clone()
    };
    assert!(score_decider(&w, &mut none, &bad).is_err());
}

#[test]
fn shipped_global_4room_on_the_six_graphs() {
    let p = policy("global-4room");
    // Measured (docs/eval/global.md), identical raw and masked: trained on the paper's cost,
    // under which every room order ties, it flies orders up to 40 s longer than needed.
    let want = [
        ("path", 50, 10.0, 40.0),
        ("star", 56, 4.6667, 20.0),
        ("cycle", 53, 6.0, 40.0),
        ("paw", 55, 4.0, 20.0),
        ("diamond", 56, 2.6667, 20.0),
        ("K4", 60, 0.0, 0.0),
    ];
    for masked in [false, true] {
        for (w, (name, optimal, mean, max)) in six_graphs().iter().zip(want) {
            let mut d = PolicyDecider::new(p.clone(), masked).unwrap();
            let s = score_decider(w, &mut d, &opts(MoveCost::Distance)).unwrap();
            assert_eq!(d.error_count(), 0);
            assert_eq!(w.name, name);
            assert_eq!(
                (s.states, s.optimal, s.incomplete),
                (60, optimal, 0),
                "{name}"
            );
            assert!((s.mean_gap_s.unwrap() - mean).abs() < 1e-3, "{name} {s:?}");
            assert_eq!(s.max_gap_s, Some(max));
            // Under the paper's cost it is optimal in every state (the old figure).
            let s = score_decider(w, &mut d, &opts(MoveCost::Paper)).unwrap();
            assert_eq!(s.optimal, 60, "{name}");
        }
    }
    // Over the 38 labellings.
    let mut d = PolicyDecider::new(p, true).unwrap();
    let (mut states, mut optimal) = (0, 0);
    for k in 0..6 {
        let ws = GlobalWorld::four_room_labellings(k).unwrap();
        let s = score_worlds(&ws, &mut d, &opts(MoveCost::Distance)).unwrap();
        states += s.states;
        optimal += s.optimal;
        assert_eq!(s.incomplete, 0);
    }
    assert_eq!((states, optimal), (38 * 60, 2053), "measured");
}

#[test]
fn shipped_global_nroom_on_office_8() {
    let p = policy("global-nroom");
    let w = map_world("office-8");
    let mut d = PolicyDecider::new(p, true).unwrap();
    let s = score_decider(&w, &mut d, &opts(MoveCost::Distance)).unwrap();
    assert_eq!(d.error_count(), 0);
    // Measured (docs/eval/global.md once regenerated after issue 18's transit paths): near the
    // exact plan and well ahead of greedy (5.35 s mean, 28.2 s worst). The policy was trained
    // on the old L1 distances; on the new ones it is optimal in 9502 states of 10230 (9891
    // before) and 0.58 s off on average (0.29 before).
    assert_eq!((s.states, s.optimal, s.incomplete), (10 * 1023, 9502, 0));
    assert!((s.mean_gap_s.unwrap() - 0.577).abs() < 0.005, "{s:?}");
    assert!((s.max_gap_s.unwrap() - 33.53).abs() < 0.005, "{s:?}");
    assert!(s.start_max_gap_s.unwrap() <= 3.0, "{s:?}");
}

#[test]
fn a_policy_that_cannot_represent_a_world_is_not_applicable() {
    let four = PolicyDecider::new(policy("global-4room"), true).unwrap();
    let nroom = PolicyDecider::new(policy("global-nroom"), true).unwrap();
    let office = map_world("office-8");
    let path = GlobalWorld::four_room(0, [0, 1, 2, 3]).unwrap();
    assert!(four.applies_to(&path).is_ok());
    assert!(nroom.applies_to(&office).is_ok());
    let why = four.applies_to(&office).unwrap_err();
    assert!(why.contains("4 rooms") && why.contains("10"), "{why}");
    let why = nroom.applies_to(&path).unwrap_err();
    assert!(why.contains("10 rooms") && why.contains("has 4"), "{why}");
    let mut four = four;
    match score_decider(&office, &mut four, &opts(MoveCost::Distance)) {
        Err(GlobalEvalError::NotApplicable { name, world, .. }) => {
            assert_eq!(
                (name.as_str(), world.as_str()),
                ("global-4room", "office-8")
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_report_has_rows_notes_and_serialises() {
    let o = GlobalOptions {
        maps: vec!["office-8".to_string(), "case3-hall".to_string()],
        labellings: false,
        ..opts(MoveCost::Distance)
    };
    let mut seen = 0;
    let report = eval_global(
        &[policy("global-4room"), policy("global-nroom")],
        &o,
        &mut |_| seen += 1,
    )
    .unwrap();
    // Per four-room graph: exact, greedy, global-4room raw and masked, global-nroom n/a; on
    // office-8: exact, greedy, global-4room n/a, global-nroom masked; on case3-hall: exact,
    // greedy and both n/a.
    assert_eq!(report.rows.len(), 6 * 5 + 4 + 4);
    assert_eq!(seen, report.rows.len());
    let na: Vec<_> = report.rows.iter().filter(|r| r.score.is_none()).collect();
    assert_eq!(na.len(), 6 + 1 + 2);
    assert!(
        na.iter()
            .all(|r| r.note.as_deref().unwrap().starts_with("not applicable"))
    );
    let nroom = report
        .rows
        .iter()
        .find(|r| r.policy == "global-nroom" && r.world == "office-8")
        .unwrap();
    assert!(nroom.masked && nroom.score.is_some());
    let json: serde_json::Value = serde_json::to_value(&report).unwrap();
    assert_eq!(json["case"], "global");
    assert_eq!(json["cost"], "distance");
    assert_eq!(json["speed_mps"], 0.5);
    assert_eq!(json["hop_m"], 10.0);
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows[0]["policy"], "exact");
    assert_eq!(rows[0]["world"], "path");
    assert_eq!(rows[0]["states"], 60);
    assert_eq!(rows[1]["max_gap_s"], 20.0);
    assert!(rows[4].get("states").is_none() && rows[4]["note"].is_string());
    let md = report.markdown();
    assert!(md.starts_with("# Global planners and policies against the exact plan\n"));
    assert!(md.contains(
        "| exact | path | 4 | planner | 60 | 60 (100.0 %) | 0.00 | 0.0 | 0 | 0 | 0.00, 0.0 |"
    ));
    assert!(
        md.contains("| greedy | path | 4 | planner | 60 | 59 (98.3 %) | 0.67 | 20.0 | 2 | 0 |")
    );
    assert!(md.contains(
        "| global-nroom | path (4), star (4), cycle (4), paw (4), diamond (4), K4 (4) | not applicable: its observation and logits are for 10 rooms, the world has 4 |"
    ));
    assert_eq!(
        report,
        eval_global(
            &[policy("global-4room"), policy("global-nroom")],
            &o,
            &mut |_| {},
        )
        .unwrap(),
        "deterministic"
    );
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let local = policy("transit");
    let e = PolicyDecider::new(local, true).unwrap_err().to_string();
    assert!(e.contains("transit") && e.contains("global"), "{e}");
    assert!(GlobalWorld::four_room(6, [0, 1, 2, 3]).is_err());
    let e = GlobalWorld::four_room(0, [0, 0, 2, 3]).unwrap_err();
    assert!(e.to_string().contains("permutation"), "{e}");
    let o = GlobalOptions {
        maps: vec!["no-such-map".to_string()],
        ..opts(MoveCost::Distance)
    };
    let e = eval_global(&[], &o, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("no-such-map"), "{e}");
    // A map with more states than allowed gets a row saying so, not a number.
    let o = GlobalOptions {
        maps: vec!["office-8".to_string()],
        four_room: false,
        states: scoutflow_eval::StateOptions { max_states: 1000 },
        ..opts(MoveCost::Distance)
    };
    let r = eval_global(&[], &o, &mut |_| {}).unwrap();
    assert_eq!(r.rows.len(), 1);
    assert!(r.rows[0].score.is_none());
    assert!(r.rows[0].note.as_deref().unwrap().contains("10 rooms"));
}

#[test]
fn docs_eval_global_md_is_what_the_command_writes() {
    // `scoutflow eval global --out docs/eval` runs eval_global with the defaults on every global
    // policy in policies/ (sorted by file name).
    let report = eval_global(
        &[policy("global-4room"), policy("global-nroom")],
        &opts(MoveCost::Distance),
        &mut |_| {},
    )
    .unwrap();
    let committed = std::fs::read_to_string(repo().join("docs/eval/global.md")).unwrap();
    assert!(
        committed == report.markdown(),
        "docs/eval/global.md is stale: run `scoutflow eval global --out docs/eval`"
    );
}
