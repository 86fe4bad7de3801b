#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `crates/graph/dataflow.schema.json` describes what the loader reads: the same keys at every
//! level (a document with every key loads, and its keys are the schema's), the same names in
//! every enum, the same limits.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use scoutflow_graph::{
    BACKENDS, ClockMode, MAX_ID_LEN, MAX_MISSION_LEN, MODELS, MachineRole, Operator, Overrides,
    PLANNERS, PoseKind, RestartPolicy, mavlink_keys, parse_graph,
};

fn schema() -> Value {
    serde_json::from_str(include_str!("../dataflow.schema.json")).unwrap()
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object()
        .unwrap_or_else(|| panic!("not an object: {v}"))
        .keys()
        .cloned()
        .collect()
}

fn def<'a>(s: &'a Value, name: &str) -> &'a Value {
    let d = &s["$defs"][name];
    assert!(!d.is_null(), "no $defs/{name}");
    d
}

fn enum_of(v: &Value) -> Vec<String> {
    v["enum"]
        .as_array()
        .unwrap_or_else(|| panic!("no enum in {v}"))
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

fn strings<const N: usize>(names: [&str; N]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// A graph with every key the format has, at every level; `bin` is an executable.
fn full(bin: &Path) -> Value {
    let r = root();
    let p = |rel: &str| r.join(rel).display().to_string();
    json!({
        "version": 1,
        "mission": "full",
        "clock": {"mode": "realtime", "source": "simulator", "dt_s": 0.1},
        "world": {
            "map": p("maps/case3-four-rooms.yaml"), "start": 1, "model": "basic", "pose": "noisy",
            "seed": 3, "time_limit_s": 100.0, "threshold": 0.9, "view_radius_m": 1.5
        },
        "network": {"listen": "tcp/127.0.0.1:7447"},
        "fleet": {"vehicles": 1},
        "machines": [
            {"id": "ground", "role": "ground"},
            {"id": "uav0", "role": "vehicle", "vehicle": 0}
        ],
        "nodes": [
            {"id": "simulator", "crate": "scoutflow-simulator", "machine": "uav0",
             "inputs": {"command": "low-level-control/command", "status": "map-manager/status"},
             "outputs": ["pose"], "restart": "always", "max_restarts": 1,
             "config": {"trace": "out/trace.jsonl"}},
            {"id": "map-manager", "crate": "scoutflow-map-manager", "machine": "uav0",
             "group": "onboard",
             "inputs": {"pose": "simulator/pose", "plan": "global-planner/plan"},
             "outputs": ["observation", "global", "status", "progress"], "config": {}},
            {"id": "local-planner", "path": bin.display().to_string(), "interface": "local-planner",
             "machine": "uav0", "inputs": {"observation": "map-manager/observation"},
             "outputs": ["setpoint"],
             "config": {"search_policies": [p("policies/search-iris-general.onnx")],
                        "transit_policy": p("policies/transit.onnx"), "guard": true}},
            {"id": "low-level-control", "crate": "scoutflow-low-level-control", "machine": "uav0",
             "inputs": {"setpoint": "local-planner/setpoint"}, "outputs": ["command"],
             "config": {"backend": "mavlink", "setpoint_timeout_s": 0.5,
                        "mavlink": {
                            "address": "udpin:0.0.0.0:14540", "anchor": "identity",
                            "system_id": 1, "component_id": 191, "target_system": 1,
                            "failsafe": {"hover_after_s": 0.5, "hold_after_s": 1.5,
                                         "link_timeout_s": 3.0},
                            "setpoint_period_s": 0.1, "heartbeat_period_s": 1.0,
                            "prestream_s": 1.0, "command_timeout_s": 0.5,
                            "command_attempts": 5, "confirm_timeout_s": 3.0,
                            "hold_altitude_m": 1.8, "height_reference": "estimate",
                            "vertical_speed_mps": 0.4,
                            "takeover_modes": ["hold", "position", "altitude"],
                            "takeoff": true, "takeoff_timeout_s": 20.0,
                            "resume_after_failsafe": true}}},
            {"id": "global-planner", "crate": "scoutflow-global-planner", "machine": "ground",
             "inputs": {"global": "map-manager/global"}, "outputs": ["plan"],
             "restart": "on-failure",
             "config": {"planner": "policy", "policy": p("policies/global-4room.onnx")}},
            {"id": "ground-station", "crate": "scoutflow-ground-station", "machine": "ground",
             "inputs": {"progress": "map-manager/progress"}, "outputs": [],
             "config": {"print_every_s": 5.0}}
        ]
    })
}

fn executable() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scoutflow-graph-schema-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = dir.join("local-planner");
    std::fs::write(&bin, "#!/bin/sh\n").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    bin
}

#[test]
fn a_document_with_every_key_loads_and_has_the_schema_keys() {
    let bin = executable();
    let doc = full(&bin);
    let text = serde_yaml_ng::to_string(&doc).unwrap();
    let path = root().join("tests/graphs/full.yaml");
    let g = parse_graph(&text, &path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.nodes.len(), 6);
    std::fs::remove_file(&bin).unwrap();

    let s = schema();
    assert_eq!(keys(&doc), keys(&s["properties"]));
    for level in ["clock", "world", "network"] {
        assert_eq!(
            keys(&doc[level]),
            keys(&def(&s, level)["properties"]),
            "{level}"
        );
    }
    let machine_keys: BTreeSet<String> = doc["machines"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(keys)
        .collect();
    assert_eq!(machine_keys, keys(&def(&s, "machine")["properties"]));
    let node_keys: BTreeSet<String> = doc["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(keys)
        .collect();
    assert_eq!(node_keys, keys(&def(&s, "node")["properties"]));

    // Each operator's config: the keys of the full document are the schema's, and the schema
    // picks that config for the operator's crate and interface.
    let config_defs = [
        (Operator::Simulator, "simulatorConfig"),
        (Operator::MapManager, "mapManagerConfig"),
        (Operator::LocalPlanner, "localPlannerConfig"),
        (Operator::LowLevelControl, "lowLevelControlConfig"),
        (Operator::GlobalPlanner, "globalPlannerConfig"),
        (Operator::GroundStation, "groundStationConfig"),
    ];
    for (op, name) in config_defs {
        let node = doc["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["id"] == op.name())
            .unwrap();
        assert_eq!(
            keys(&node["config"]),
            keys(&def(&s, name)["properties"]),
            "{name}"
        );
        assert_eq!(def(&s, name)["additionalProperties"], false, "{name}");
        if op == Operator::LowLevelControl {
            // Every key of config.mavlink: the graph's own and the link's, in the full
            // document, in the schema, and in what the loader takes.
            let m = &def(&s, name)["properties"]["mavlink"];
            assert_eq!(m["additionalProperties"], false);
            let loader: BTreeSet<String> = mavlink_keys().into_iter().collect();
            assert_eq!(keys(&node["config"]["mavlink"]), loader);
            assert_eq!(keys(&m["properties"]), loader);
            assert_eq!(
                keys(&node["config"]["mavlink"]["failsafe"]),
                keys(&m["properties"]["failsafe"]["properties"])
            );
        }
        let pick = &s["$defs"]["configOf"][op.name()];
        assert_eq!(
            pick["then"]["properties"]["config"]["$ref"],
            format!("#/$defs/{name}")
        );
        let branches = pick["if"]["anyOf"].as_array().unwrap();
        assert_eq!(branches[0]["properties"]["crate"]["const"], op.crate_name());
        assert_eq!(branches[1]["properties"]["interface"]["const"], op.name());
    }
}

#[test]
fn every_object_is_closed() {
    let s = schema();
    assert_eq!(s["additionalProperties"], false);
    for name in ["clock", "world", "network", "machine", "node"] {
        assert_eq!(def(&s, name)["additionalProperties"], false, "{name}");
    }
}

#[test]
fn enums_and_limits_match_the_loader() {
    let s = schema();
    assert_eq!(
        enum_of(def(&s, "crate")),
        strings(Operator::ALL.map(Operator::crate_name))
    );
    assert_eq!(
        enum_of(def(&s, "interface")),
        strings(Operator::ALL.map(Operator::name))
    );
    let clock = &def(&s, "clock")["properties"];
    assert_eq!(
        enum_of(&clock["mode"]),
        strings(ClockMode::ALL.map(ClockMode::name))
    );
    let world = &def(&s, "world")["properties"];
    assert_eq!(enum_of(&world["model"]), strings(MODELS));
    assert_eq!(
        enum_of(&world["pose"]),
        strings(PoseKind::ALL.map(PoseKind::name))
    );
    assert_eq!(
        enum_of(&def(&s, "machine")["properties"]["role"]),
        strings(MachineRole::ALL.map(MachineRole::name))
    );
    assert_eq!(
        enum_of(&def(&s, "node")["properties"]["restart"]),
        strings(RestartPolicy::ALL.map(RestartPolicy::name))
    );
    assert_eq!(
        enum_of(&def(&s, "globalPlannerConfig")["properties"]["planner"]),
        strings(PLANNERS)
    );
    assert_eq!(
        enum_of(&def(&s, "lowLevelControlConfig")["properties"]["backend"]),
        strings(BACKENDS)
    );
    assert_eq!(
        def(&s, "mission")["pattern"],
        format!("^[A-Za-z0-9_-]{{1,{MAX_MISSION_LEN}}}$")
    );
    assert_eq!(
        def(&s, "id")["pattern"],
        format!("^([A-Za-z0-9_-]|\\{{v\\}}){{1,{MAX_ID_LEN}}}$")
    );
    assert_eq!(s["properties"]["version"]["const"], 1);
    assert_eq!(
        s["required"],
        json!([
            "version", "mission", "clock", "world", "network", "machines", "nodes"
        ])
    );
}

#[test]
fn schema_defaults_are_the_loader_defaults() {
    let s = schema();
    // The demo leaves out restart/max_restarts/config on most nodes; strip the world's optional
    // fields and the global planner's config to see the loader's defaults.
    let text = std::fs::read_to_string(root().join("dataflow.yaml")).unwrap();
    let text: String = text
        .lines()
        .filter(|l| {
            ![
                "  start:",
                "  model:",
                "  pose:",
                "  seed:",
                "  time_limit_s:",
                "  threshold:",
                "  view_radius_m:",
                "      planner:",
                "    restart:",
                "    max_restarts:",
            ]
            .iter()
            .any(|k| l.starts_with(k))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(!text.contains("\n  seed:") && !text.contains("\n      planner:"));
    let g = parse_graph(&text, &root().join("dataflow.yaml"), &Overrides::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let world = &def(&s, "world")["properties"];
    assert_eq!(world["start"]["default"], json!(g.world.start));
    assert_eq!(world["model"]["default"], json!(g.world.model));
    assert_eq!(world["pose"]["default"], json!(g.world.pose.name()));
    assert_eq!(world["seed"]["default"], json!(g.world.seed));
    assert_eq!(
        world["time_limit_s"]["default"].as_f64(),
        Some(g.world.time_limit_s)
    );
    assert_eq!(
        world["threshold"]["default"].as_f64(),
        Some(g.world.threshold)
    );
    assert_eq!(
        world["view_radius_m"]["default"].as_f64(),
        Some(g.world.view_radius_m)
    );
    let node = &def(&s, "node")["properties"];
    let sim = g.node("simulator").unwrap();
    assert_eq!(node["restart"]["default"], json!(sim.restart.name()));
    assert_eq!(node["max_restarts"]["default"], json!(sim.max_restarts));
    let gp = g.node("global-planner").unwrap();
    assert_eq!(
        gp.config,
        scoutflow_graph::NodeConfig::GlobalPlanner {
            planner: def(&s, "globalPlannerConfig")["properties"]["planner"]["default"]
                .as_str()
                .unwrap()
                .to_string(),
            policy: None
        }
    );
    assert_eq!(
        g.node("ground-station").unwrap().config,
        scoutflow_graph::NodeConfig::GroundStation {
            print_every_s: def(&s, "groundStationConfig")["properties"]["print_every_s"]["default"]
                .as_f64()
                .unwrap()
        }
    );
}

#[test]
fn every_field_docs_mavlink_md_documents_is_a_graph_field_and_back() {
    // The rows of the Configuration table of docs/mavlink.md: `field`, or `a`, `b` in one row.
    let text = std::fs::read_to_string(root().join("docs/mavlink.md")).unwrap();
    let table = text
        .split("\n## Configuration\n")
        .nth(1)
        .and_then(|t| t.split("\n## ").next())
        .expect("a Configuration section");
    let documented: BTreeSet<String> = table
        .lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| l.split('|').nth(1))
        .flat_map(|cell| {
            cell.split(", ")
                .map(|f| f.trim().trim_matches('`').to_string())
                .collect::<Vec<_>>()
        })
        .map(|f| f.split('.').next().unwrap_or_default().to_string())
        .collect();
    let graph: BTreeSet<String> = mavlink_keys().into_iter().collect();
    // `address` is the graph's own (documented under Addresses); `limits` are the mission's.
    for f in &documented {
        assert!(
            graph.contains(f) || f == "limits",
            "docs/mavlink.md documents `{f}`, which config.mavlink does not take"
        );
    }
    for k in &graph {
        assert!(
            documented.contains(k) || k == "address",
            "config.mavlink takes `{k}`, which docs/mavlink.md does not document"
        );
    }
}
