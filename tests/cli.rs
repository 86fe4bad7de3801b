//! End-to-end tests of the `scoutflow` command line: the real binary on the shipped maps.
// Helpers outside `#[test]` functions are test code too; clippy.toml only covers `#[test]` bodies.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scoutflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scoutflow"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the scoutflow binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

#[test]
fn four_room_mission_searches_every_room_without_collision() {
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case3-four-rooms.yaml",
        "--planner",
        "scripted",
        "--model",
        "iris",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = json(&out);
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["completed"], true);
    let rooms = s["rooms"].as_array().unwrap();
    assert_eq!(rooms.len(), 4);
    for r in rooms {
        let pct = r["area_pct"].as_f64().unwrap();
        assert!(pct >= 50.0, "room {} only {pct}% searched", r["id"]);
    }
    let sim = s["sim_time_s"].as_f64().unwrap();
    let bound = s["bound_s"].as_f64().unwrap();
    assert!(
        sim > bound,
        "no run beats the kinematic bound: {sim} vs {bound}"
    );
    assert!(s["wall_time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn same_seed_same_trace_byte_for_byte() {
    let (a, b) = (tmp("det-a.jsonl"), tmp("det-b.jsonl"));
    for path in [&a, &b] {
        let out = scoutflow(&[
            "run",
            "--map",
            "maps/case3-four-rooms.yaml",
            "--noisy",
            "--seed",
            "7",
            "--trace",
            path.to_str().unwrap(),
        ]);
        assert!(
            out.status.code().is_some(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ta.len() > 10_000, "trace too short: {} bytes", ta.len());
    assert!(ta == tb, "two runs with seed 7 wrote different traces");
    // A different seed draws different noise.
    let c = tmp("det-c.jsonl");
    scoutflow(&[
        "run",
        "--map",
        "maps/case3-four-rooms.yaml",
        "--noisy",
        "--seed",
        "8",
        "--trace",
        c.to_str().unwrap(),
    ]);
    assert!(
        std::fs::read(&c).unwrap() != ta,
        "seed 8 wrote the same trace as seed 7"
    );
}

#[test]
fn render_draws_a_run_and_a_bare_map() {
    let trace = tmp("render.jsonl");
    let png = tmp("render.png");
    scoutflow(&[
        "run",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--time-limit",
        "60",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    let out = scoutflow(&[
        "render",
        "--map",
        "maps/case1-one-obstacle.yaml",
        "--trace",
        trace.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let bare = tmp("bare.png");
    let out = scoutflow(&[
        "render",
        "--map",
        "maps/case2-transit.yaml",
        "--out",
        bare.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A trace of another map is refused, naming both.
    let out = scoutflow(&[
        "render",
        "--map",
        "maps/case1-empty.yaml",
        "--trace",
        trace.to_str().unwrap(),
        "--out",
        bare.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is of map"));
}

#[test]
fn check_map_summarises_good_maps_and_fails_on_bad_ones() {
    let out = scoutflow(&["check-map", "maps/case1-empty.yaml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1 rooms") && text.contains("400"), "{text}");
    let bad = tmp("bad.yaml");
    std::fs::write(&bad, "name: x\nrooms: []\nstarts: []\n").unwrap();
    let out = scoutflow(&["check-map", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!out.stderr.is_empty());
}

#[test]
fn bad_command_lines_are_refused_with_a_message() {
    for args in [
        &["run", "--model", "quadrotor"][..],
        &["run", "--threshold", "1.5"][..],
        &["run", "--map", "maps/no-such-map.yaml"][..],
        &["run", "--map", "maps/case1-empty.yaml", "--start", "99"][..],
    ] {
        let out = scoutflow(args);
        assert!(!out.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !err.is_empty() && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn eval_cases_print_their_json_rows() {
    let out = scoutflow(&[
        "eval",
        "case1",
        "--trials",
        "2",
        "--json",
        "--scripted-only",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["case"], "case1");
    let rows = v["rows"].as_array().unwrap();
    // The scripted planner and the lane search in both environments, clean and noisy.
    assert_eq!(rows.len(), 8);
    let names: Vec<&str> = rows.iter().filter_map(|r| r["policy"].as_str()).collect();
    assert_eq!(names.iter().filter(|n| **n == "scripted").count(), 4);
    assert_eq!(names.iter().filter(|n| **n == "lanes").count(), 4);
    for r in rows {
        for key in [
            "policy",
            "environment",
            "pose",
            "trials",
            "mean_time_s",
            "mean_area_pct",
            "collisions",
            "time_to_90_s",
            "bound_s",
            "bound_90_s",
            "area_ci",
            "collision_rate",
            "stack",
        ] {
            assert!(r.get(key).is_some(), "row lacks {key}: {r}");
        }
        assert_eq!(r["trials"], 2);
        // The whole 10 m x 10 m room at r = 1 m: a 2.71 m swath at the iris model's top speed.
        let (full, b90) = (
            r["bound_s"].as_f64().unwrap(),
            r["bound_90_s"].as_f64().unwrap(),
        );
        assert!(full > 30.0 && b90 > 25.0 && b90 < full, "{r}");
        // The default seeds are the evaluation block's.
        assert!(r["seeds"][0].as_u64().unwrap() >= 1_000_000, "{r}");
    }
    let out = scoutflow(&[
        "eval",
        "case2",
        "--trials",
        "2",
        "--json",
        "--scripted-only",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["case"], "case2");
    for r in v["rows"].as_array().unwrap() {
        for key in ["pose", "trials", "reached", "mean_time_s"] {
            assert!(r.get(key).is_some(), "row lacks {key}: {r}");
        }
    }
    let out = scoutflow(&["eval", "case1", "--trials", "0"]);
    assert!(!out.status.success());
}

#[test]
fn eval_one_policy_prints_its_table_and_writes_its_figures() {
    // What the retired case1_policy example did: one shipped policy, one room kind, tuning seeds.
    let figures = tmp("eval-case1-policy.json");
    let _ = std::fs::remove_file(&figures);
    let out = scoutflow(&[
        "eval",
        "case1",
        "--policy",
        "policies/search-iris-cover-obstacle.onnx",
        "--rooms",
        "one-obstacle",
        "--trials",
        "1",
        "--seed",
        "1000",
        "--figures",
        figures.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("| search-iris-cover-obstacle | one-obstacle |"))
        .collect();
    assert_eq!(rows.len(), 2, "a clean and a noisy row only: {stdout}");
    assert!(
        !stdout.contains("| scripted |"),
        "no baseline rows: {stdout}"
    );
    assert!(stdout.contains("search-iris-cover-obstacle: collisions in all cells:"));
    let text = std::fs::read_to_string(&figures).expect("--figures writes its file");
    let v: serde_json::Value = serde_json::from_str(&text).expect("--figures is JSON");
    assert_eq!(v["case"], "case1");
    assert_eq!(v["seed"], 1000);
    assert_eq!(v["trials_per_cell"], 1);
    assert_eq!(v["rows"].as_array().unwrap().len(), 2);
    for r in v["rows"].as_array().unwrap() {
        assert_eq!(r["environment"], "one-obstacle");
        assert!(r["mean_area_pct"].as_f64().unwrap() > 0.0, "{r}");
    }
    // Bad input is refused by name, never with a panic.
    for (bad, names) in [
        (vec!["eval", "case1", "--rooms", "attic"], "--rooms"),
        (vec!["eval", "case2", "--rooms", "empty"], "--rooms"),
        (vec!["eval", "case1", "--wall", "0.5"], "--wall"),
        (
            vec!["eval", "case1", "--policy", "policies/transit-dart.onnx"],
            "--policy",
        ),
        (vec!["eval", "cover", "--wall=0", "--trials", "1"], "--wall"),
    ] {
        let out = scoutflow(&bad);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad:?} was accepted");
        assert!(stderr.contains(names), "{bad:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{bad:?}: {stderr}");
    }
}

#[test]
fn shipped_policies_fly_and_a_broken_one_is_refused() {
    // A shipped learned policy runs a mission through the ONNX runtime.
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case1-empty.yaml",
        "--search-policy",
        "policies/search-iris-dart.onnx",
        "--threshold",
        "1",
        "--time-limit",
        "30",
        "--json",
    ]);
    assert!(
        out.status.code().is_some(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = json(&out);
    assert_eq!(s["planner"], "search-iris-dart");
    assert!(s["rooms"][0]["area_pct"].as_f64().unwrap() > 10.0, "{s}");
    // A truncated copy is refused before any mission starts, naming the file.
    let dir = tmp("broken-policy");
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read("policies/search-iris-dart.onnx").unwrap();
    std::fs::write(dir.join("search-iris-dart.onnx"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::copy(
        "policies/search-iris-dart.json",
        dir.join("search-iris-dart.json"),
    )
    .unwrap();
    let bad = dir.join("search-iris-dart.onnx");
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case1-empty.yaml",
        "--search-policy",
        bad.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("search-iris-dart") && out.stdout.is_empty(),
        "{err}"
    );
}

#[test]
fn a_swarm_run_shares_the_rooms_and_survives_a_lost_vehicle() {
    let pic = tmp("swarm-x4.png");
    let out = scoutflow(&[
        "run",
        "--map",
        "maps/case3-four-rooms.yaml",
        "--vehicles",
        "4",
        "--noisy",
        "--seed",
        "5",
        "--kill",
        "2@15",
        "--picture",
        pic.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = json(&out);
    assert_eq!(s["completed"], true);
    assert_eq!(s["vehicles"], 4);
    assert_eq!(s["collisions_static"], 0);
    assert_eq!(s["collisions_vehicle"], 0);
    let per = s["per_vehicle"].as_array().unwrap();
    assert_eq!(per[2]["killed"], true);
    // The three others searched all four rooms among them.
    let mut rooms: Vec<u64> = per
        .iter()
        .flat_map(|v| v["searched"].as_array().unwrap().iter())
        .map(|r| r.as_u64().unwrap())
        .collect();
    rooms.sort_unstable();
    rooms.dedup();
    assert_eq!(rooms, vec![0, 1, 2, 3]);
    let kept = s["killed_cells_kept"].as_array().unwrap();
    assert_eq!(
        kept[0], kept[1],
        "the lost vehicle's cells stay in every map"
    );
    assert_eq!(&std::fs::read(&pic).unwrap()[1..4], b"PNG");
    // Bad swarm command lines are refused with the reason.
    let bad = scoutflow(&["run", "--map", "maps/case1-empty.yaml", "--vehicles", "2"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("start poses"));
    let bad = scoutflow(&["run", "--kill", "one@two"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("not a vehicle number"));
}

#[test]
fn lanes_search_a_room_for_a_small_camera() {
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--map",
            "maps/case1-empty.yaml",
            "--view-radius",
            "0.5",
            "--threshold",
            "0.9",
            "--time-limit",
            "180",
            "--json",
        ];
        args.extend_from_slice(extra);
        let out = scoutflow(&args);
        assert!(
            out.status.success() || out.status.code() == Some(2),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        json(&out)
    };
    let lanes = run(&["--lanes"]);
    let scripted = run(&[]);
    assert_eq!(lanes["planner"], "lanes");
    assert_eq!(lanes["collisions"], 0);
    assert_eq!(lanes["completed"], true, "{lanes}");
    let area = |s: &serde_json::Value| s["rooms"][0]["area_pct"].as_f64().unwrap();
    assert!(
        area(&lanes) > area(&scripted) + 5.0,
        "lanes {} % against scripted {} %",
        area(&lanes),
        area(&scripted)
    );
}

#[test]
fn collect_writes_the_same_data_set_on_1_and_2_threads_and_refuses_bad_flags() {
    let mut bins = Vec::new();
    for threads in ["1", "2"] {
        let prefix = tmp(&format!("collect/search-obstacle-t{threads}"));
        let p = prefix.to_str().unwrap();
        let out = scoutflow(&[
            "collect",
            "search-obstacle",
            "--out",
            p,
            "--episodes",
            "4",
            "--seed",
            "1",
            "--noise",
            "0.06",
            "--threads",
            threads,
            "--p-obstacle",
            "0.85",
            "--shipped-every",
            "3",
            "--label",
            "target",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert!(err.contains("collect: 4/4 episodes, elapsed"), "{err}");
        let header: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(prefix.with_extension("json")).unwrap())
                .unwrap();
        assert_eq!(header["format"], "scoutflow-dart-target/1");
        assert_eq!(header["episodes"], 4);
        assert!(
            header["command"]
                .as_str()
                .unwrap()
                .starts_with("scoutflow collect search-obstacle --out"),
            "{header}"
        );
        bins.push(std::fs::read(prefix.with_extension("bin")).unwrap());
    }
    assert!(
        !bins[0].is_empty() && bins[0] == bins[1],
        "1 and 2 threads differ"
    );
    let prefix = tmp("collect/bad");
    let p = prefix.to_str().unwrap();
    for (args, words) in [
        (
            &["collect", "search", "--out", p, "--episodes", "0"][..],
            "--episodes",
        ),
        (
            &["collect", "search", "--out", p, "--noise", "-1"][..],
            "--noise",
        ),
        (
            &["collect", "cover", "--out", p, "--beta", "0.5"][..],
            "--learner",
        ),
        (
            &["collect", "dagger", "--out", p, "--learner", "no-such.json"][..],
            "no-such.json",
        ),
        (
            &["collect", "search", "--out", p, "--maps", "no-such-dir"][..],
            "--maps",
        ),
        (
            &["collect", "search-lanes", "--out", p, "--axis", "diagonal"][..],
            "--axis",
        ),
        (&["collect", "walk", "--out", p][..], "walk"),
    ] {
        let out = scoutflow(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} was accepted");
        assert!(
            err.contains(words) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn eval_rooms_flies_held_out_generated_rooms_and_draws_the_worst_trial() {
    let dir = tmp("eval-rooms");
    let _ = std::fs::remove_dir_all(&dir);
    let out = scoutflow(&[
        "eval",
        "rooms",
        "--trials",
        "4",
        "--scripted-only",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Rooms of the held-out block, each flown clean and noisy by both classical planners.
    assert!(
        stdout.contains("from map seed 1000000 (held-out block"),
        "{stdout}"
    );
    for row in ["| scripted | clean | 4 |", "| lanes | noisy | 4 |"] {
        assert!(stdout.contains(row), "no {row:?}: {stdout}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("rooms.json")).unwrap()).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    // The lane search is compared with the scripted planner room by room; the scripted rows
    // are not compared with themselves.
    assert!(rows[0]["vs_scripted"].is_null());
    assert_eq!(rows[2]["vs_scripted"]["n"], 4);
    let kinds: u64 = v["rooms_by_kind"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_u64().unwrap())
        .sum();
    assert_eq!(kinds, 4);
    for name in [
        "worst-scripted-clean.png",
        "worst-scripted-noisy.png",
        "worst-lanes-clean.png",
        "worst-lanes-noisy.png",
    ] {
        let png = std::fs::read(dir.join("rooms").join(name)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}");
    }
    // --map-seed is the rooms case's alone.
    let out = scoutflow(&["eval", "case1", "--map-seed", "7"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("--map-seed"),
        "{stderr}"
    );
}

#[test]
fn train_refuses_a_broken_chain_config_by_name_before_any_work() {
    let dir = tmp("train-chain");
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string("policies/configs/search-iris-world.toml").unwrap();
    for (edit, words) in [
        (
            good.replace("--seed 1 --noise", "--out /tmp/x --seed 1 --noise"),
            &["[[collect]] 1 args", "`--out` is set by scoutflow train"][..],
        ),
        (
            good.replace("first_seed = 101", "first_seed = 101\nbetas = [1]"),
            &["unknown field `betas`"][..],
        ),
        (
            good.replace("args = \"rooms --map-seed", "args = \"swarm --map-seed"),
            &["[check] args", "`swarm`"][..],
        ),
        (
            good.replace("beta = [0.5, 0.3, 0.2, 0.1]", "beta = [0.5, 3.0]"),
            &["[dagger] beta: each in [0, 1]"][..],
        ),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, edit).unwrap();
        let out = scoutflow(&[
            "train",
            path.to_str().unwrap(),
            "--python",
            "/nonexistent/python",
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{words:?} accepted");
        for w in words {
            assert!(stderr.contains(w), "{w:?} not in {stderr}");
        }
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    // The good config gets as far as the interpreter, which is named.
    let out = scoutflow(&[
        "train",
        "policies/configs/search-iris-world.toml",
        "--python",
        "/nonexistent/python",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("/nonexistent/python"), "{stderr}");
    let out = scoutflow(&[
        "train",
        "policies/configs/search-iris-world.toml",
        "--steps",
        "10",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--steps and --seed are for the RL configs"),
        "{stderr}"
    );
}

#[test]
fn eval_case3_breaks_each_mission_down_and_writes_its_traces() {
    let dir = tmp("case3-traces");
    let _ = std::fs::remove_dir_all(&dir);
    let out = scoutflow(&[
        "eval",
        "case3",
        "--scripted-only",
        "--launched-world",
        "none",
        "--noisy-trials",
        "1",
        "--breakdown",
        "--per-trial",
        "--traces",
        dir.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Three worlds, a clean and a noisy mission each: a breakdown and a trace of every one.
    let breakdowns: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("### scripted "))
        .collect();
    assert_eq!(breakdowns.len(), 6, "{stdout}");
    for b in &breakdowns {
        assert!(
            b.contains("= idle 0.0 + search") && b.contains("+ transit"),
            "{b}"
        );
    }
    assert!(stdout.contains("| search | r"), "{stdout}");
    let traces = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(traces, 6);
    let first =
        std::fs::read_to_string(dir.join("scripted-case3-hall-clean-1030000.jsonl")).unwrap();
    assert!(
        first.starts_with("{\"type\":\"header\""),
        "{}",
        &first[..80]
    );
    let out = scoutflow(&["eval", "case1", "--breakdown"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("--breakdown"),
        "{stderr}"
    );
}

#[test]
fn graph_draws_the_demo_graph_and_refuses_a_broken_one() {
    let png = tmp("graph.png");
    let _ = std::fs::remove_file(&png);
    let out = scoutflow(&["graph", "dataflow.yaml", "--png", png.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("flowchart LR"), "{text}");
    // One arrow per edge of the demo graph, each with its transport.
    assert_eq!(text.matches("(shared memory)\"|").count(), 5, "{text}");
    assert_eq!(text.matches("(zenoh)\"|").count(), 3, "{text}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // A broken graph: the loader's message, with the file and line, and no picture.
    let bad = tmp("broken-graph.yaml");
    std::fs::write(
        &bad,
        std::fs::read_to_string("dataflow.yaml")
            .unwrap()
            .replace("pose: simulator/pose", "pose: simulator/nowhere"),
    )
    .unwrap();
    let png2 = tmp("broken-graph.png");
    let _ = std::fs::remove_file(&png2);
    let out = scoutflow(&[
        "graph",
        bad.to_str().unwrap(),
        "--png",
        png2.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken-graph.yaml:") && err.contains("nowhere"),
        "{err}"
    );
    assert!(!png2.exists());
}

#[test]
fn logs_of_a_folder_that_is_no_run_folder_say_so() {
    let dir = tmp("not-a-run");
    std::fs::create_dir_all(&dir).unwrap();
    let out = scoutflow(&["logs", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("has no logs/ folder") && err.contains("--run-dir"),
        "{err}"
    );
}
