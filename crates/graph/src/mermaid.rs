//! The graph as mermaid flowchart text (`scoutflow graph FILE`): one subgraph per machine, one
//! box per node, one arrow per edge, labelled with what it carries and how it travels.

use std::fmt::Write as _;

use crate::model::{Graph, MachineRole, Program, Transport};

impl Graph {
    /// The graph as a mermaid `flowchart`: machines are subgraphs, edges over iceoryx2 shared
    /// memory are thick arrows (`==>`), edges over Zenoh dotted ones (`-.->`); every edge is
    /// labelled `output -> input: type (transport)`. Node ids are quoted in labels and replaced
    /// by `n0`, `n1`, ... as mermaid ids, so that any valid node id renders.
    pub fn mermaid(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "flowchart LR");
        let id_of = |node: &str| {
            self.nodes
                .iter()
                .position(|n| n.id == node)
                .map_or_else(|| "missing".to_string(), |i| format!("n{i}"))
        };
        for m in &self.machines {
            let title = match (m.role, m.vehicle) {
                (MachineRole::Vehicle, Some(v)) => format!("{} (vehicle {v})", m.id),
                _ => format!("{} ({})", m.id, m.role.name()),
            };
            let _ = writeln!(
                out,
                "  subgraph {}[\"{}\"]",
                machine_id(&m.id),
                escape(&title)
            );
            for (i, n) in self.nodes.iter().enumerate() {
                if n.machine != m.id {
                    continue;
                }
                let _ = writeln!(
                    out,
                    "    n{i}[\"{}<br/><small>{}</small>\"]",
                    escape(&n.id),
                    escape(&program_label(self, n))
                );
            }
            let _ = writeln!(out, "  end");
        }
        for e in self.edges() {
            let (arrow, how) = match e.transport {
                Transport::SharedMemory { .. } => ("==>", "shared memory"),
                Transport::Zenoh => ("-.->", "zenoh"),
                Transport::InProcess => ("-->", "in process"),
            };
            let _ = writeln!(
                out,
                "  {} {arrow}|\"{} -> {}: {} ({how})\"| {}",
                id_of(&e.from_node),
                escape(&e.output),
                escape(&e.input),
                e.ty.name(),
                id_of(&e.to_node)
            );
        }
        out
    }
}

/// What a node's box says it runs: the built-in crate, or the executable and its interface.
pub fn program_label(graph: &Graph, node: &crate::model::Node) -> String {
    match &node.program {
        Program::BuiltIn => node.operator.crate_name().to_string(),
        Program::External(path) => {
            let shown = path.strip_prefix(&graph.dir).unwrap_or(path);
            format!("{} ({})", shown.display(), node.operator.name())
        }
    }
}

/// A mermaid id for a machine: `m_` and its id with everything but [A-Za-z0-9_] as `_`.
fn machine_id(id: &str) -> String {
    let clean: String = id
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    format!("m_{clean}")
}

/// Text safe inside a quoted mermaid label.
fn escape(s: &str) -> String {
    s.replace('"', "#quot;")
        .replace('<', "#lt;")
        .replace('>', "#gt;")
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::{Overrides, load_graph};

    #[test]
    fn the_demo_graph_in_mermaid_has_every_machine_node_and_edge() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../dataflow.yaml");
        let graph = load_graph(&path, &Overrides::default()).unwrap();
        let text = graph.mermaid();
        assert!(text.starts_with("flowchart LR\n"));
        assert!(text.contains("subgraph m_uav0[\"uav0 (vehicle 0)\"]"));
        assert!(text.contains("subgraph m_ground[\"ground (ground)\"]"));
        for (i, n) in graph.nodes.iter().enumerate() {
            assert!(text.contains(&format!("n{i}[\"{}<br/>", n.id)), "{}", n.id);
        }
        let edges = graph.edges();
        let arrows = text.lines().filter(|l| l.contains("|\"")).count();
        assert_eq!(arrows, edges.len());
        assert!(text.contains("==>|\"pose -> pose: pose (shared memory)\"|"));
        assert!(text.contains("-.->|\"plan -> plan: plan (zenoh)\"|"));
    }
}
