#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Case 3 in process: rows, determinism, the JSON form, the summary's JSON form, the markdown and
//! the pictures.

use std::path::{Path, PathBuf};

use scoutflow_eval::{
    CASE3_SEED, CASE3_WORLDS, Case3Options, Case3Report, Case3Row, EvalError, PaperReference,
    case3_pictures, eval_case3, scripted_contender,
};
use scoutflow_map::load_map;
use scoutflow_runner::{MissionConfig, run_mission};
use scoutflow_vehicle::{Limits, PoseNoise};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn paper() -> PaperReference {
    PaperReference::load(&repo().join("data/paper/walker2019.json")).unwrap()
}

fn one_world(noisy_seeds: Vec<u64>, time_limit_s: f64) -> Case3Options {
    Case3Options {
        maps_dir: repo().join("maps"),
        noisy_seeds,
        worlds: vec!["case3-four-rooms".to_string()],
        time_limit_s,
        ..Case3Options::default()
    }
}

fn run(opts: &Case3Options) -> Case3Report {
    let mut seen = Vec::new();
    let report = eval_case3(opts, &[scripted_contender(Limits::default())], &mut |r| {
        seen.push(r.clone())
    })
    .unwrap();
    assert_eq!(seen, report.rows, "progress sees every row, in order");
    report
}

#[test]
fn four_rooms_rows_are_right_deterministic_and_serialize() {
    let opts = one_world(vec![CASE3_SEED + 1], 1800.0);
    let report = run(&opts);
    assert_eq!(report.case, "case3");
    assert_eq!(report.model, "iris");
    assert_eq!(report.rows.len(), 2);
    assert_eq!(report.summaries.len(), 2);
    let poses: Vec<(&str, u64)> = report
        .rows
        .iter()
        .map(|r| (r.pose.as_str(), r.seed))
        .collect();
    assert_eq!(poses, [("clean", CASE3_SEED), ("noisy", CASE3_SEED + 1)]);
    assert!(
        scoutflow_runner::seeds::is_evaluation_seed(CASE3_SEED),
        "case 3 flies held-out seeds"
    );
    for (r, (world, s)) in report.rows.iter().zip(&report.summaries) {
        assert_eq!(r.world, "case3-four-rooms");
        assert_eq!(world, "case3-four-rooms");
        assert_eq!(r.runner, "in-process");
        assert_eq!(r.planner, "scripted");
        assert_eq!(r.global_planner, "exact");
        assert_eq!(
            r.stack,
            "search=scripted-search transit=scripted-transit global=exact"
        );
        assert_eq!(r.outcome, "completed");
        // The truth decides: every room was at 50 % true area when it was declared searched.
        assert!(r.true_at_declaration(50.0), "{r:?}");
        assert_eq!(r.rooms.len(), 4);
        assert!(r.bound_s > 0.0 && r.bound_s.is_finite(), "{r:?}");
        assert_eq!(r.collisions, 0, "{r:?}");
        assert!(r.completed, "{r:?}");
        let t = r.time_s.unwrap();
        assert_eq!(t, s.sim_time_s);
        assert!(t >= r.bound_s, "faster than the lower bound: {r:?}");
        assert!((r.ratio.unwrap() - t / r.bound_s).abs() < 1e-12, "{r:?}");
        // Every room reached 50 % by the end, and the last one at the mission's end.
        assert!(s.rooms.iter().all(|room| room.searched_at_s.is_some()));
        // The JSON form of the summary gives the same row.
        let json = serde_json::to_value(s).unwrap();
        assert_eq!(
            &Case3Row::from_summary_json("in-process", &json, world).unwrap(),
            r
        );
    }
    // Same options, same rows.
    let again = run(&opts);
    assert_eq!(again.rows, report.rows);

    let v: serde_json::Value =
        serde_json::from_str(&serde_json::to_string(&report).unwrap()).unwrap();
    let obj = v.as_object().unwrap();
    assert_eq!(obj["case"], "case3");
    assert_eq!(obj["model"], "iris");
    assert!(!obj.contains_key("summaries"));
    let rows = obj["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        for key in [
            "world",
            "pose",
            "runner",
            "seed",
            "time_s",
            "bound_s",
            "ratio",
            "collisions",
            "completed",
        ] {
            assert!(row.get(key).is_some(), "row lacks {key}: {row}");
        }
        assert!(row["time_s"].is_f64());
    }
}

#[test]
fn summary_json_gives_the_same_row_and_missing_fields_are_named() {
    let map = load_map(&repo().join("maps/case3-hall.yaml")).unwrap();
    let mut cfg = MissionConfig::new(map);
    cfg.time_limit_s = 8.0;
    cfg.noise = PoseNoise::default();
    cfg.seed = 77;
    let s = run_mission(&cfg, None).unwrap();
    assert!(!s.completed, "8 s cannot search three rooms");
    let row = Case3Row::from_summary("launched", &s, "case3-hall");
    assert_eq!(row.time_s, None, "not completed: no time");
    assert_eq!(row.ratio, None);
    assert_eq!(row.pose, "noisy");
    assert_eq!(row.seed, 77);
    assert!(!row.meets_goal());
    let mut json = serde_json::to_value(&s).unwrap();
    assert_eq!(
        Case3Row::from_summary_json("launched", &json, "case3-hall").unwrap(),
        row
    );

    json.as_object_mut().unwrap().remove("sim_time_s");
    let err = Case3Row::from_summary_json("launched", &json, "case3-hall").unwrap_err();
    assert!(err.to_string().contains("\"sim_time_s\""), "{err}");
    let err = Case3Row::from_summary_json("launched", &serde_json::json!([1, 2]), "case3-hall")
        .unwrap_err();
    assert!(err.to_string().contains("is missing"), "{err}");
}

fn row(world: &str, pose: &str, seed: u64, time_s: Option<f64>, collisions: u32) -> Case3Row {
    let v = serde_json::json!({
        "completed": time_s.is_some(),
        "sim_time_s": time_s.unwrap_or(1800.0),
        "bound_s": 200.0,
        "collisions": collisions,
        "noisy": pose == "noisy",
        "seed": seed,
        "planner": "scripted",
        "global_planner": "exact",
        "stack": "search=scripted-search transit=scripted-transit global=exact",
        "outcome": if time_s.is_some() { "completed" } else { "time-limit" },
        "rooms": [{"id": "a", "searched_at_s": time_s, "true_area_at_declared_pct": time_s.map(|_| 50.5), "area_pct": 51.0}],
    });
    Case3Row::from_summary_json("launched", &v, world).unwrap()
}

#[test]
fn markdown_names_every_world_beside_the_papers_figure_and_states_the_goal() {
    let paper = paper();
    let mut report = Case3Report {
        case: "case3",
        model: "iris".to_string(),
        rows: Vec::new(),
        summaries: Vec::new(),
        view_radius_m: 1.0,
        threshold_pct: 50.0,
        traces: Vec::new(),
    };
    for (i, world) in CASE3_WORLDS.iter().enumerate() {
        report.push(row(world, "clean", 3000, Some(250.0 + 2.0 * i as f64), 0));
        report.push(row(world, "noisy", 3001, Some(270.0), 0));
    }
    assert!(report.meets_goal(), "all within 1.4 x 200 s");
    let md = report.markdown(Some(&paper));
    for world in CASE3_WORLDS {
        assert!(md.contains(world), "{md}");
        for pose in ["clean", "noisy"] {
            let p = paper.case3_row(world, pose).unwrap();
            assert!(
                md.contains(&format!("| {:.1} |", p.time_s)),
                "{world} {pose}: {md}"
            );
        }
    }
    assert!(
        md.contains("| scripted | case3-hall | clean | launched | 1 | 1 | 1 of 1 | 50.5 (a) | 252.0 (1 run) | 200.0 | 1.26 (1 run) | 1.26 | 0/1 (0.0-79.3 %) | 298.8 |"),
        "{md}"
    );
    assert!(
        md.contains("| scripted | 3 | 3 | 3 of 3 (100.0 %) |"),
        "{md}"
    );
    assert!(
        md.contains("- `scripted`: search=scripted-search transit=scripted-transit global=exact"),
        "{md}"
    );
    // The paper's time lands in the JSON rows once attached.
    report.attach_paper(Some(&paper));
    assert_eq!(report.rows[0].paper_time_s, Some(355.0));

    // One slow, one collided, one unfinished mission: the goal is missed and counted.
    report.push(row("case3-hall", "noisy", 3002, Some(300.0), 0));
    report.push(row("case3-hall", "noisy", 3003, Some(210.0), 1));
    report.push(row("case3-hall", "noisy", 3004, None, 0));
    assert!(!report.meets_goal());
    let md = report.markdown(None);
    assert!(md.contains("3 of 9 missions are not completed"), "{md}");
    assert!(
        md.contains("| scripted | case3-hall | noisy | launched | 4 | 3 | 3 of 3 |"),
        "{md}"
    );
}

#[test]
fn bad_options_are_refused_with_the_reason() {
    let mut opts = one_world(vec![], 5.0);
    opts.global_planner = "clever".to_string();
    let err = eval_case3(&opts, &[scripted_contender(Limits::default())], &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("choose exact or greedy"), "{err}");

    let mut opts = one_world(vec![], 5.0);
    opts.worlds = vec!["no-such-world".to_string()];
    let err = eval_case3(&opts, &[scripted_contender(Limits::default())], &mut |_| {}).unwrap_err();
    assert!(matches!(err, EvalError::Map(_)), "{err}");
    assert!(err.to_string().contains("no-such-world.yaml"), "{err}");
}

#[test]
fn pictures_are_one_trajectory_and_one_coverage_chart_per_world() {
    let opts = one_world(vec![CASE3_SEED + 1, CASE3_SEED + 2], 20.0);
    let report = run(&opts);
    assert_eq!(report.rows.len(), 3);
    assert!(
        report
            .rows
            .iter()
            .all(|r| !r.completed && r.time_s.is_none())
    );
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("case3-pictures");
    let _ = std::fs::remove_dir_all(&dir);
    let files = case3_pictures(&report, &repo().join("maps"), &dir).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "coverage-case3-four-rooms.png",
            "trajectory-case3-four-rooms-clean.png"
        ]
    );
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{}", f.display());
        assert!(bytes.len() > 1000, "{}", f.display());
    }
}
