//! Graph files (`scoutflow_graph::parse_graph`): what a graph that validates promises, and
//! what a refusal looks like.
//!
//! The map the graph names is replaced by the overrides with the repository's
//! `maps/case3-four-rooms.yaml` (what every shipped graph flies): the fuzzer must not make the
//! validator read whatever file a mutated `world.map` names (`/dev/zero` would never end). The
//! graph is parsed as if it were the repository's `dataflow.yaml`, so that its relative paths
//! (`path:` binaries, policy files) resolve against real files.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use scoutflow_graph::{
    GraphError, MAX_ID_LEN, MAX_MISSION_LEN, MAX_ROOMS, MODELS, MachineRole, NodeConfig, Operator,
    Overrides, Placement, Transport, parse_graph,
};

/// The map every fuzzed graph flies.
pub const MAP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../maps/case3-four-rooms.yaml");
/// Where the fuzzed graph is taken to live.
pub const GRAPH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../dataflow.yaml");

fn overrides() -> Overrides {
    Overrides {
        map: Some(PathBuf::from(MAP)),
        ..Overrides::default()
    }
}

/// Parses `text` as a graph file; checks a graph against every rule it promises (and that a
/// second parse gives the same graph), or a refusal for being well formed.
pub fn parse_and_check(text: &str) {
    let path = Path::new(GRAPH);
    match parse_graph(text, path, &overrides()) {
        Ok(g) => {
            invariants(&g, text);
            let again = parse_graph(text, path, &overrides()).expect("a second parse refuses");
            assert_eq!(again, g, "two parses of one text differ");
        }
        Err(e) => refusal(&e, text),
    }
}

fn is_name(s: &str, max: usize) -> bool {
    !s.is_empty()
        && s.len() <= max
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn line_count(text: &str) -> usize {
    crate::yaml_lines(text)
}

/// A refusal has at least one problem, each on one line of text, at a line of the file (or
/// none), ordered by line with the line-less ones last, and never the "bug" catch-all.
fn refusal(e: &GraphError, text: &str) {
    assert!(!e.problems.is_empty(), "refused without a problem");
    let lines = line_count(text);
    let mut last: Option<usize> = Some(0);
    for p in &e.problems {
        assert!(!p.message.is_empty() && !p.message.contains('\n'), "{p:?}");
        assert!(
            !p.message.contains("a bug: please report it"),
            "the validator's catch-all: {p:?}"
        );
        if let Some(l) = p.line {
            assert!(
                (1..=lines + 1).contains(&l),
                "line {l} of a {lines}-line file: {p:?}"
            );
        }
        match (last, p.line) {
            (Some(a), Some(b)) => assert!(a <= b, "problems out of line order"),
            (None, Some(_)) => panic!("a problem with a line after one without"),
            _ => {}
        }
        last = p.line;
    }
    let _ = e.to_string();
}

/// Every rule of the format, checked on the validated graph.
pub fn invariants(g: &scoutflow_graph::Graph, text: &str) {
    let lines = line_count(text);
    assert!(
        is_name(&g.mission, MAX_MISSION_LEN),
        "mission {:?}",
        g.mission
    );
    assert!(g.clock.dt_s.is_finite() && g.clock.dt_s > 0.0 && g.clock.dt_s <= 1.0);
    let source = g.node(&g.clock.source).expect("clock.source is a node");
    assert!(source.operator.clock_capable());

    let w = &g.world;
    assert_eq!(w.map, Path::new(MAP));
    assert!(g.map.rooms.len() <= MAX_ROOMS);
    assert!(
        w.start < g.map.starts.len(),
        "start {} of {}",
        w.start,
        g.map.starts.len()
    );
    assert!(w.time_limit_s.is_finite() && w.time_limit_s > 0.0);
    assert!(w.threshold.is_finite() && w.threshold > 0.0 && w.threshold <= 1.0);
    assert!(w.view_radius_m.is_finite() && w.view_radius_m > 0.0);
    assert!(MODELS.contains(&w.model.as_str()), "model {}", w.model);
    let listen = &g.network.listen;
    assert!(
        listen.starts_with("tcp/") || listen.starts_with("udp/"),
        "listen {listen}"
    );

    let mut machine_ids = BTreeSet::new();
    let mut vehicles = BTreeSet::new();
    for m in &g.machines {
        assert!(is_name(&m.id, MAX_ID_LEN), "machine {:?}", m.id);
        assert!(machine_ids.insert(m.id.as_str()), "machine {} twice", m.id);
        match (m.role, m.vehicle) {
            (MachineRole::Vehicle, Some(v)) => assert!(vehicles.insert(v), "vehicle {v} twice"),
            (MachineRole::Ground, None) => {}
            (role, v) => panic!("machine {} of role {role:?} has vehicle {v:?}", m.id),
        }
    }

    let mut node_ids = BTreeSet::new();
    for n in &g.nodes {
        assert!(is_name(&n.id, MAX_ID_LEN), "node {:?}", n.id);
        assert!(node_ids.insert(n.id.as_str()), "node {} twice", n.id);
        assert!(
            (1..=lines).contains(&n.line),
            "node {} at line {}",
            n.id,
            n.line
        );
        let m = g.machine(&n.machine).expect("a node's machine exists");
        match n.operator.placement() {
            Placement::Vehicle => assert_eq!(m.role, MachineRole::Vehicle, "{}", n.id),
            Placement::Ground => assert_eq!(m.role, MachineRole::Ground, "{}", n.id),
            Placement::Any => {}
        }
        let config_fits = matches!(
            (n.operator, &n.config),
            (Operator::Simulator, NodeConfig::Simulator { .. })
                | (Operator::MapManager, NodeConfig::MapManager)
                | (Operator::GlobalPlanner, NodeConfig::GlobalPlanner { .. })
                | (Operator::LocalPlanner, NodeConfig::LocalPlanner { .. })
                | (
                    Operator::LowLevelControl,
                    NodeConfig::LowLevelControl { .. }
                )
                | (Operator::GroundStation, NodeConfig::GroundStation { .. })
        );
        assert!(
            config_fits,
            "node {} runs {} with {:?}",
            n.id, n.operator, n.config
        );
        let mut outs = BTreeSet::new();
        for o in &n.outputs {
            assert!(n.operator.output(o).is_some(), "{} lists output {o}", n.id);
            assert!(outs.insert(o.as_str()), "{} lists output {o} twice", n.id);
        }
        let names: Vec<&str> = n.inputs.iter().map(|i| i.name.as_str()).collect();
        let mut want: Vec<&str> = n.operator.inputs().iter().map(|p| p.name).collect();
        let mut got = names.clone();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "inputs of node {}", n.id);
        for i in &n.inputs {
            assert!(
                (1..=lines).contains(&i.line),
                "input {} at line {}",
                i.name,
                i.line
            );
            let src = g.node(&i.node).expect("an input's source node exists");
            assert!(
                src.outputs.contains(&i.output),
                "{} does not list {}",
                src.id,
                i.output
            );
            let out_ty = src.operator.output(&i.output).expect("source port").ty;
            let in_ty = n.operator.input(&i.name).expect("input port").ty;
            assert_eq!(
                out_ty, in_ty,
                "edge {}/{} -> {}.{}",
                i.node, i.output, n.id, i.name
            );
        }
    }

    let edges = g.edges();
    assert_eq!(
        edges.len(),
        g.nodes.iter().map(|n| n.inputs.len()).sum::<usize>()
    );
    for e in &edges {
        let (a, b) = (
            g.machine_of(&e.from_node)
                .expect("machine of an edge's source"),
            g.machine_of(&e.to_node)
                .expect("machine of an edge's target"),
        );
        let want = match (a.id == b.id && e.ty.shared_memory(), a.role, a.vehicle) {
            (true, MachineRole::Vehicle, Some(vehicle)) => Transport::SharedMemory { vehicle },
            _ => Transport::Zenoh,
        };
        assert_eq!(e.transport, want, "edge {e:?}");
    }
}
