#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The demo `dataflow.yaml` and the good graphs in `tests/graphs/` load, with the transports the
//! rule gives; overrides apply; configs, external programs and line numbers come out right.

use std::path::{Path, PathBuf};

use scoutflow_graph::{
    ClockMode, Graph, InputRole, MachineRole, MsgType, NodeConfig, Operator, Overrides, PoseKind,
    Program, RestartPolicy, Transport, load_graph, parse_graph,
};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn demo_path() -> PathBuf {
    root().join("dataflow.yaml")
}

fn demo_text() -> String {
    std::fs::read_to_string(demo_path()).unwrap()
}

fn demo() -> Graph {
    load_graph(&demo_path(), &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Parse `text` as if it were the demo file (same folder for relative paths).
fn parse(text: &str) -> Result<Graph, scoutflow_graph::GraphError> {
    parse_graph(text, &demo_path(), &Overrides::default())
}

/// The demo text with `old` replaced by `new` (which must occur).
fn demo_with(old: &str, new: &str) -> String {
    let text = demo_text();
    assert!(text.contains(old), "the demo has no {old:?}");
    text.replacen(old, new, 1)
}

const SHM0: Transport = Transport::SharedMemory { vehicle: 0 };

#[test]
fn the_demo_graph_loads() {
    let g = demo();
    assert_eq!(g.mission, "demo");
    assert_eq!(g.clock.mode, ClockMode::Lockstep);
    assert_eq!(g.clock.source, "simulator");
    assert_eq!(g.clock.dt_s, 0.05);
    assert_eq!(g.world.map, root().join("maps/case3-four-rooms.yaml"));
    assert_eq!(g.world.start, 0);
    assert_eq!(g.world.model, "iris");
    assert_eq!(g.world.pose, PoseKind::Clean);
    assert_eq!(g.world.seed, 0);
    assert_eq!(g.world.time_limit_s, 1800.0);
    assert_eq!(g.world.threshold, 0.5);
    assert_eq!(g.world.view_radius_m, 1.0);
    assert_eq!(g.network.listen, "tcp/127.0.0.1:7447");
    assert_eq!(g.map.name, "case3-four-rooms");
    assert_eq!(g.map.rooms.len(), 4);
    assert_eq!(g.dir, root());
    assert_eq!(g.path, demo_path());

    let machines: Vec<(&str, MachineRole, Option<u32>)> = g
        .machines
        .iter()
        .map(|m| (m.id.as_str(), m.role, m.vehicle))
        .collect();
    assert_eq!(
        machines,
        [
            ("ground", MachineRole::Ground, None),
            ("uav0", MachineRole::Vehicle, Some(0))
        ]
    );
    assert_eq!(g.vehicles(), [0]);

    let nodes: Vec<(&str, Operator, &str, RestartPolicy)> = g
        .nodes
        .iter()
        .map(|n| (n.id.as_str(), n.operator, n.machine.as_str(), n.restart))
        .collect();
    assert_eq!(
        nodes,
        [
            (
                "simulator",
                Operator::Simulator,
                "uav0",
                RestartPolicy::OnFailure
            ),
            (
                "map-manager",
                Operator::MapManager,
                "uav0",
                RestartPolicy::OnFailure
            ),
            (
                "local-planner",
                Operator::LocalPlanner,
                "uav0",
                RestartPolicy::OnFailure
            ),
            (
                "low-level-control",
                Operator::LowLevelControl,
                "uav0",
                RestartPolicy::OnFailure
            ),
            (
                "global-planner",
                Operator::GlobalPlanner,
                "ground",
                RestartPolicy::OnFailure
            ),
            (
                "ground-station",
                Operator::GroundStation,
                "ground",
                RestartPolicy::OnFailure
            ),
        ]
    );
    for n in &g.nodes {
        assert_eq!(n.program, Program::BuiltIn);
        assert_eq!(n.max_restarts, 3);
        // Every input of the operator is present, every output listed.
        let mut got: Vec<&str> = n.inputs.iter().map(|i| i.name.as_str()).collect();
        let mut want: Vec<&str> = n.operator.inputs().iter().map(|p| p.name).collect();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "{}", n.id);
        let outs: Vec<&str> = n.operator.outputs().iter().map(|p| p.name).collect();
        assert_eq!(n.outputs, outs, "{}", n.id);
    }
    assert_eq!(
        g.node("global-planner").unwrap().config,
        NodeConfig::GlobalPlanner {
            planner: "exact".into(),
            policy: None
        }
    );
    assert_eq!(
        g.node("simulator").unwrap().config,
        NodeConfig::Simulator { trace: None }
    );
    assert_eq!(
        g.node("local-planner").unwrap().config,
        NodeConfig::LocalPlanner {
            search_policies: vec![],
            transit_policy: None,
            guard: false
        }
    );
    assert_eq!(
        g.node("low-level-control").unwrap().config,
        NodeConfig::LowLevelControl {
            setpoint_timeout_s: None,
            backend: scoutflow_graph::Backend::Simulator,
        }
    );
    assert_eq!(
        g.node("ground-station").unwrap().config,
        NodeConfig::GroundStation {
            print_every_s: 10.0
        }
    );
    assert_eq!(
        g.node("map-manager").unwrap().config,
        NodeConfig::MapManager
    );
}

#[test]
fn the_demo_edges_have_the_expected_transports() {
    let g = demo();
    let edges: Vec<(String, String, MsgType, Transport)> = g
        .edges()
        .into_iter()
        .map(|e| {
            (
                format!("{}/{}", e.from_node, e.output),
                format!("{}.{}", e.to_node, e.input),
                e.ty,
                e.transport,
            )
        })
        .collect();
    let want = [
        (
            "low-level-control/command",
            "simulator.command",
            MsgType::VelocitySetpoint,
            SHM0,
        ),
        (
            "map-manager/status",
            "simulator.status",
            MsgType::MapStatus,
            SHM0,
        ),
        ("simulator/pose", "map-manager.pose", MsgType::Pose, SHM0),
        (
            "global-planner/plan",
            "map-manager.plan",
            MsgType::Plan,
            Transport::Zenoh,
        ),
        (
            "map-manager/observation",
            "local-planner.observation",
            MsgType::Observation,
            SHM0,
        ),
        (
            "local-planner/setpoint",
            "low-level-control.setpoint",
            MsgType::VelocitySetpoint,
            SHM0,
        ),
        (
            "map-manager/global",
            "global-planner.global",
            MsgType::GlobalObservation,
            Transport::Zenoh,
        ),
        (
            "map-manager/progress",
            "ground-station.progress",
            MsgType::VehicleStatus,
            Transport::Zenoh,
        ),
    ];
    let want: Vec<(String, String, MsgType, Transport)> = want
        .into_iter()
        .map(|(a, b, t, tr)| (a.to_string(), b.to_string(), t, tr))
        .collect();
    assert_eq!(edges, want);
}

#[test]
fn edge_lookups() {
    let g = demo();
    let e = g.edge_into("simulator", "command").unwrap();
    assert_eq!(
        (e.from_node.as_str(), e.output.as_str()),
        ("low-level-control", "command")
    );
    assert_eq!(g.edge_into("simulator", "pose"), None);
    assert_eq!(g.edge_into("nobody", "command"), None);

    let from: Vec<String> = g
        .edges_from("map-manager", "status")
        .into_iter()
        .map(|e| e.to_node)
        .collect();
    assert_eq!(from, ["simulator"]);
    assert!(g.edges_from("map-manager", "nothing").is_empty());
    // Every output of the map manager feeds exactly one input in the demo.
    for out in ["observation", "global", "status", "progress"] {
        assert_eq!(g.edges_from("map-manager", out).len(), 1, "{out}");
    }

    assert_eq!(g.machine_of("global-planner").unwrap().id, "ground");
    assert_eq!(g.machine_of("simulator").unwrap().vehicle, Some(0));
    assert!(g.machine_of("nobody").is_none());
    assert!(g.node("nobody").is_none());
    assert_eq!(g.nodes_on("ground").len(), 2);
    assert_eq!(g.nodes_on("uav0").len(), 4);
    // Reply and event inputs are marked as such in the table the launcher reads.
    let mm = g.node("map-manager").unwrap();
    assert_eq!(mm.operator.input("plan").unwrap().role, InputRole::Reply);
}

#[test]
fn lines_of_nodes_and_inputs_point_at_their_text() {
    let text = demo_text();
    let lines: Vec<&str> = text.lines().collect();
    let g = demo();
    for n in &g.nodes {
        assert_eq!(
            lines[n.line - 1].trim(),
            format!("- id: {}", n.id),
            "node {}",
            n.id
        );
        for i in &n.inputs {
            let l = lines[i.line - 1].trim();
            assert!(
                l.starts_with(&format!("{}: {}/{}", i.name, i.node, i.output)),
                "input {} of {}: line {} is {l:?}",
                i.name,
                n.id,
                i.line
            );
        }
    }
}

#[test]
fn the_good_test_graphs_load_with_their_transports() {
    let g = load_graph(
        &root().join("tests/graphs/greedy-onboard.yaml"),
        &Overrides::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.machine_of("global-planner").unwrap().id, "uav0");
    assert_eq!(g.edge_into("map-manager", "plan").unwrap().transport, SHM0);
    assert_eq!(
        g.edge_into("global-planner", "global").unwrap().transport,
        SHM0
    );
    assert_eq!(
        g.edge_into("ground-station", "progress").unwrap().transport,
        Transport::Zenoh
    );
    let zenoh: Vec<String> = g
        .edges()
        .into_iter()
        .filter(|e| e.transport == Transport::Zenoh)
        .map(|e| e.input)
        .collect();
    assert_eq!(zenoh, ["progress"]);
    assert_eq!(
        g.node("global-planner").unwrap().config,
        NodeConfig::GlobalPlanner {
            planner: "greedy".into(),
            policy: None
        }
    );
    assert_eq!(g.network.listen, "udp/127.0.0.1:7449");

    let dir = root().join("tests/graphs");
    let g = load_graph(&dir.join("realtime.yaml"), &Overrides::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.clock.mode, ClockMode::Realtime);
    assert_eq!(g.world.pose, PoseKind::Noisy);
    assert_eq!(g.world.seed, 7);
    assert_eq!(g.world.time_limit_s, 600.0);
    assert_eq!(
        g.node("simulator").unwrap().config,
        NodeConfig::Simulator {
            trace: Some(dir.join("out/realtime-trace.jsonl"))
        }
    );
    assert_eq!(
        g.node("low-level-control").unwrap().config,
        NodeConfig::LowLevelControl {
            setpoint_timeout_s: Some(0.5),
            backend: scoutflow_graph::Backend::Simulator,
        }
    );
    assert_eq!(
        g.node("ground-station").unwrap().config,
        NodeConfig::GroundStation { print_every_s: 2.0 }
    );
    let gs = g.node("ground-station").unwrap();
    assert_eq!((gs.restart, gs.max_restarts), (RestartPolicy::Always, 5));
    let demo = demo();
    let kinds = |g: &Graph| -> Vec<Transport> { g.edges().iter().map(|e| e.transport).collect() };
    assert_eq!(kinds(&g), kinds(&demo));
}

#[test]
fn overrides_replace_the_file_values() {
    // The map override is relative to the current directory (the crate folder under cargo
    // test), not the graph's folder.
    let ov = Overrides {
        mission: Some("night-run".into()),
        map: Some(PathBuf::from("../../maps/case3-hall.yaml")),
        seed: Some(42),
        pose: Some(PoseKind::Noisy),
        listen: Some("udp/0.0.0.0:9000".into()),
        clock_mode: Some(ClockMode::Realtime),
        time_limit_s: Some(60.0),
        vehicles: None,
    };
    let g = load_graph(&demo_path(), &ov).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.mission, "night-run");
    assert_eq!(g.world.map, PathBuf::from("../../maps/case3-hall.yaml"));
    assert_eq!(g.map.name, "case3-hall");
    assert_eq!(g.world.seed, 42);
    assert_eq!(g.world.pose, PoseKind::Noisy);
    assert_eq!(g.network.listen, "udp/0.0.0.0:9000");
    assert_eq!(g.clock.mode, ClockMode::Realtime);
    assert_eq!(g.world.time_limit_s, 60.0);
    // What was not overridden stays.
    assert_eq!(g.clock.dt_s, 0.05);
    assert_eq!(g.world.threshold, 0.5);

    // A bad override is refused, without a line, saying where it came from.
    let ov = Overrides {
        mission: Some("bad mission".into()),
        listen: Some("tcp/localhost".into()),
        time_limit_s: Some(-1.0),
        map: Some(PathBuf::from("no/such/map.yaml")),
        ..Overrides::default()
    };
    let err = load_graph(&demo_path(), &ov).unwrap_err();
    assert_eq!(err.problems.len(), 4, "{err}");
    for p in &err.problems {
        assert_eq!(p.line, None, "{err}");
        assert!(p.message.ends_with("(from the overrides)"), "{err}");
    }
    assert!(err.has(None, "mission name \"bad mission\""), "{err}");
    assert!(err.has(None, "network.listen \"tcp/localhost\""), "{err}");
    assert!(err.has(None, "world.time_limit_s is -1"), "{err}");
    assert!(err.has(None, "cannot read the map file"), "{err}");

    // An override hides a bad value in the file.
    let text = demo_with("mode: lockstep", "mode: warp");
    assert!(parse(&text).is_err());
    let ov = Overrides {
        clock_mode: Some(ClockMode::Lockstep),
        ..Overrides::default()
    };
    assert!(parse_graph(&text, &demo_path(), &ov).is_ok());
}

#[test]
fn every_problem_is_collected_with_its_line() {
    let text = demo_with("dt_s: 0.05", "dt_s: 0")
        .replacen("threshold: 0.5", "threshold: 1.5", 1)
        .replacen(
            "command: low-level-control/command",
            "command: low-level-control/cmd",
            1,
        )
        .replacen(
            "machine: ground               # ground only",
            "machine: uav0",
            1,
        );
    let err = parse(&text).unwrap_err();
    let lines: Vec<&str> = text.lines().collect();
    let find = |needle: &str| lines.iter().position(|l| l.contains(needle)).unwrap() + 1;
    assert!(err.has(Some(find("dt_s: 0 ")), "clock.dt_s is 0"), "{err}");
    assert!(
        err.has(Some(find("threshold: 1.5")), "world.threshold is 1.5"),
        "{err}"
    );
    assert!(
        err.has(
            Some(find("command: low-level-control/cmd")),
            "which has no output cmd"
        ),
        "{err}"
    );
    let gs_machine = lines
        .iter()
        .enumerate()
        .skip(find("- id: ground-station"))
        .find(|(_, l)| l.trim() == "machine: uav0")
        .unwrap()
        .0
        + 1;
    assert!(err.has(Some(gs_machine), "role mismatch"), "{err}");
    assert_eq!(err.problems.len(), 4, "{err}");
}

#[test]
fn policies_resolve_against_the_graph_folder() {
    let text = demo_with(
        "      planner: exact ",
        "      planner: policy\n      policy: policies/global-4room.onnx\n     ",
    )
    .replacen(
        "    # config: {search_policies: [policies/search-iris-general.onnx], transit_policy: policies/transit.onnx}",
        "    config: {search_policies: [policies/search-iris-general.onnx], transit_policy: policies/transit.onnx}",
        1,
    );
    // The collision-prevention filter is a flag of the same config (off unless given).
    let guarded = text.replacen(
        "transit_policy: policies/transit.onnx}",
        "transit_policy: policies/transit.onnx, guard: true}",
        1,
    );
    let g = parse(&guarded).unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(
        g.node("local-planner").unwrap().config,
        NodeConfig::LocalPlanner { guard: true, .. }
    ));
    let err = parse(&text.replacen(
        "transit_policy: policies/transit.onnx}",
        "transit_policy: policies/transit.onnx, guard: 1}",
        1,
    ))
    .unwrap_err();
    assert!(err.to_string().contains("guard"), "{err}");
    let g = parse(&text).unwrap_or_else(|e| panic!("{e}"));
    let r = root();
    assert_eq!(
        g.node("global-planner").unwrap().config,
        NodeConfig::GlobalPlanner {
            planner: "policy".into(),
            policy: Some(r.join("policies/global-4room.onnx"))
        }
    );
    assert_eq!(
        g.node("local-planner").unwrap().config,
        NodeConfig::LocalPlanner {
            search_policies: vec![r.join("policies/search-iris-general.onnx")],
            transit_policy: Some(r.join("policies/transit.onnx")),
            guard: false
        }
    );
    // A policy with another planner is refused.
    let text = demo_with(
        "      planner: exact ",
        "      policy: policies/global-4room.onnx\n      planner: greedy ",
    );
    let err = parse(&text).unwrap_err();
    assert!(
        err.has(
            Some(err.problems[0].line.unwrap()),
            "only for planner: policy"
        ),
        "{err}"
    );
}

#[test]
fn an_external_program_is_resolved_and_must_be_executable() {
    let dir = std::env::temp_dir().join(format!("scoutflow-graph-ext-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("bin")).unwrap();
    let map = root().join("maps/case3-four-rooms.yaml");
    std::fs::write(dir.join("bin/planner"), "#!/bin/sh\nexit 0\n").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(
            dir.join("bin/planner"),
            std::fs::Permissions::from_mode(0o755),
        )
        .unwrap();
    }
    let text = demo_with(
        "    crate: scoutflow-local-planner",
        "    path: ./bin/planner\n    interface: local-planner",
    )
    .replacen(
        "map: maps/case3-four-rooms.yaml",
        &format!("map: {}", map.display()),
        1,
    );
    let graph_path = dir.join("dataflow.yaml");
    let g =
        parse_graph(&text, &graph_path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    let lp = g.node("local-planner").unwrap();
    assert_eq!(lp.operator, Operator::LocalPlanner);
    assert_eq!(lp.program, Program::External(dir.join("./bin/planner")));
    assert_eq!(g.world.map, map, "an absolute map path stays as it is");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(
            dir.join("bin/planner"),
            std::fs::Permissions::from_mode(0o644),
        )
        .unwrap();
        let err = parse_graph(&text, &graph_path, &Overrides::default()).unwrap_err();
        assert!(err.to_string().contains("is not executable"), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_transport_rule() {
    // Two vehicles: the map manager on uav0, the global planner on uav1. Same role, different
    // machines: Zenoh.
    let text = demo_with(
        "    vehicle: 0                    # required for role vehicle, unique, forbidden for ground\n",
        "    vehicle: 0\n  - id: uav1\n    role: vehicle\n    vehicle: 1\n",
    )
    .replacen(
        "    machine: ground               # ground or vehicle; on uav0, global and plan would use shared memory",
        "    machine: uav1",
        1,
    );
    let g = parse(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.vehicles(), [0, 1]);
    assert_eq!(
        g.edge_into("map-manager", "plan").unwrap().transport,
        Transport::Zenoh
    );
    assert_eq!(g.edge_into("map-manager", "pose").unwrap().transport, SHM0);
    assert_eq!(
        g.transport("global-planner", "global-planner", MsgType::Plan),
        Transport::SharedMemory { vehicle: 1 }
    );
    // Same vehicle, but a type without a shared-memory form: Zenoh.
    assert_eq!(
        g.transport("map-manager", "simulator", MsgType::VehicleStatus),
        Transport::Zenoh
    );
    // Same machine, but the ground: Zenoh.
    assert_eq!(
        g.transport("ground-station", "ground-station", MsgType::Plan),
        Transport::Zenoh
    );
}

#[test]
fn node_ids_are_free_and_the_operator_comes_from_the_crate() {
    let text = demo_text()
        .replace("global-planner/plan", "brain/plan")
        .replacen("  - id: global-planner", "  - id: brain", 1);
    let g = parse(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.node("brain").unwrap().operator, Operator::GlobalPlanner);
    assert_eq!(
        g.edge_into("map-manager", "plan").unwrap().from_node,
        "brain"
    );
}

#[test]
fn a_reply_input_closes_no_loop_but_a_trigger_input_does() {
    // map-manager -> global-planner -> map-manager runs through the reply input `plan`: the
    // demo is accepted although that loop avoids the clock source.
    let g = demo();
    assert_eq!(
        g.node("map-manager")
            .unwrap()
            .operator
            .input("plan")
            .unwrap()
            .role,
        InputRole::Reply
    );
    // Low-level control fed by its own command: a loop of trigger inputs without the clock.
    let text = demo_with(
        "      setpoint: local-planner/setpoint     # velocity-setpoint (trigger)",
        "      setpoint: low-level-control/command",
    );
    let err = parse(&text).unwrap_err();
    let line = text
        .lines()
        .position(|l| l.trim() == "setpoint: low-level-control/command")
        .unwrap()
        + 1;
    assert_eq!(err.problems.len(), 1, "{err}");
    assert!(
        err.has(
            Some(line),
            "cycle low-level-control -> low-level-control has no clock"
        ),
        "{err}"
    );
}

#[test]
fn the_edge_table_in_the_demo_comments_is_true() {
    let g = demo();
    let table: Vec<String> = demo_text()
        .lines()
        .filter_map(|l| l.strip_prefix("#   "))
        .filter(|l| l.contains(" -> ") && l.contains('/'))
        .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect();
    let edges: Vec<String> = g
        .edges()
        .iter()
        .map(|e| {
            let how = match e.transport {
                Transport::SharedMemory { .. } => "shared memory",
                Transport::Zenoh => "zenoh",
                Transport::InProcess => "in memory",
            };
            format!(
                "{}/{} -> {}.{} {} {how}",
                e.from_node, e.output, e.to_node, e.input, e.ty
            )
        })
        .collect();
    assert_eq!(table, edges);
}

#[test]
fn the_mavlink_graph_differs_from_the_demo_only_in_the_backend_and_the_clock() {
    let g = load_graph(
        &root().join("tests/graphs/mavlink.yaml"),
        &Overrides::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.clock.mode, ClockMode::Realtime);
    assert_eq!(
        g.node("low-level-control").unwrap().config,
        NodeConfig::LowLevelControl {
            setpoint_timeout_s: None,
            backend: scoutflow_graph::Backend::Mavlink {
                address: "udpin:0.0.0.0:14540".into(),
                anchor: scoutflow_graph::MavlinkAnchor::Start,
                link: Box::default(),
            },
        }
    );
    let demo = demo();
    let ids = |g: &Graph| g.nodes.iter().map(|n| n.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&g), ids(&demo));
    let edges = |g: &Graph| {
        g.edges()
            .into_iter()
            .map(|e| (e.input, e.transport))
            .collect::<Vec<_>>()
    };
    assert_eq!(edges(&g), edges(&demo));
}

#[test]
fn every_documented_mavlink_field_is_read_from_the_graph() {
    // The mavlink graph with every field of config.mavlink set; each arrives in the link's
    // configuration.
    let text: String = std::fs::read_to_string(root().join("tests/graphs/mavlink.yaml"))
        .unwrap()
        .lines()
        .filter(|l| {
            !["hold_altitude_m:", "takeover_modes:", "takeoff:"]
                .iter()
                .any(|k| l.trim_start().starts_with(k))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let block = "        anchor: start                  # the autopilot's first pose is the map's start pose";
    assert!(text.contains(block), "the demo's anchor line moved");
    let text = text.replace(
        block,
        "        anchor: {local_frame_at: {x_m: 1.0, y_m: 2.0, yaw_rad: 0.5}}
        hold_altitude_m: 2.2
        vertical_speed_mps: 0.3
        takeover_modes: [loiter, altitude]
        takeoff: true
        takeoff_timeout_s: 12
        target_system: 3
        failsafe: {link_timeout_s: 2.0}
        resume_after_failsafe: false",
    );
    let g = parse_graph(
        &text,
        &root().join("tests/graphs/mavlink.yaml"),
        &Overrides::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let NodeConfig::LowLevelControl {
        backend:
            scoutflow_graph::Backend::Mavlink {
                address,
                anchor,
                link,
            },
        ..
    } = &g.node("low-level-control").unwrap().config
    else {
        panic!("not a mavlink backend");
    };
    assert_eq!(address, "udpin:0.0.0.0:14540");
    assert_eq!(
        *anchor,
        scoutflow_graph::MavlinkAnchor::Fixed(scoutflow_mavlink::WorldAnchor::LocalFrameAt(
            scoutflow_msg::Pose2::new(1.0, 2.0, 0.5)
        ))
    );
    assert_eq!(link.hold_altitude_m, 2.2);
    assert_eq!(link.vertical_speed_mps, 0.3);
    assert_eq!(
        link.takeover_modes,
        [
            scoutflow_mavlink::TakeoverMode::Hold,
            scoutflow_mavlink::TakeoverMode::Altitude
        ]
    );
    assert!(link.takeoff && !link.resume_after_failsafe);
    assert_eq!(
        (link.takeoff_timeout_s, link.target_system),
        (12.0, Some(3))
    );
    assert_eq!(
        (link.failsafe.link_timeout_s, link.failsafe.hold_after_s),
        (2.0, 1.5)
    );
}

/// The shipped fleet graph: its vehicle template replicated, `{*}` fanned in, the override.
#[test]
fn the_fleet_graph_replicates_its_vehicle_template() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../dataflow-fleet.yaml");
    let g = load_graph(&path, &Overrides::default()).unwrap();
    assert_eq!(g.fleet, Some(4));
    let ids: Vec<&str> = g.nodes.iter().map(|n| n.id.as_str()).collect();
    assert_eq!(
        ids,
        ["simulator", "vehicle0", "vehicle1", "vehicle2", "vehicle3"]
    );
    assert_eq!(g.vehicles(), [0, 1, 2, 3]);
    assert_eq!(g.nodes_of(Operator::SwarmVehicle).len(), 4);
    // Every vehicle reports to the simulator; each hears the three others, not itself.
    let from: Vec<String> = g
        .edges_into("simulator", "report")
        .into_iter()
        .map(|e| e.from_node)
        .collect();
    assert_eq!(from, ["vehicle0", "vehicle1", "vehicle2", "vehicle3"]);
    let peers: Vec<String> = g
        .edges_into("vehicle2", "peers")
        .into_iter()
        .map(|e| e.from_node)
        .collect();
    assert_eq!(peers, ["vehicle0", "vehicle1", "vehicle3"]);
    // A replica is found at its template's line, and every fleet edge goes over Zenoh.
    assert_eq!(
        g.node("vehicle3").unwrap().line,
        g.node("vehicle0").unwrap().line
    );
    assert!(g.edges().iter().all(|e| e.transport == Transport::Zenoh));
    // --vehicles overrides the file's count; a graph without a fleet refuses it.
    let two = Overrides {
        vehicles: Some(2),
        ..Overrides::default()
    };
    let g = load_graph(&path, &two).unwrap();
    assert_eq!(g.nodes.len(), 3);
    assert_eq!(g.edges_into("vehicle1", "peers").len(), 1);
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../dataflow.yaml");
    let e = load_graph(&demo, &two).unwrap_err().to_string();
    assert!(e.contains("has no `fleet:` section"), "{e}");
    // A fleet flies in realtime too.
    let g = load_graph(
        &path,
        &Overrides {
            clock_mode: Some(scoutflow_graph::ClockMode::Realtime),
            ..Overrides::default()
        },
    )
    .unwrap();
    assert_eq!(g.clock.mode, scoutflow_graph::ClockMode::Realtime);
}
