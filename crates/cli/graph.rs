//! `scoutflow graph FILE`: the dataflow graph drawn, as mermaid text and as a PNG.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use scoutflow_graph::{Graph, MachineRole, Overrides, Transport, load_graph, program_label};
use scoutflow_render::palette::Rgba;
use scoutflow_render::{Cluster, Diagram, DiagramEdge, DiagramNode, EdgeStyle, render_diagram};

/// Draw a graph file (the help text is the `Graph` command's in `main.rs`).
#[derive(clap::Args, Debug)]
pub struct GraphArgs {
    /// The graph file (`dataflow.yaml`); it is checked first, as `launch` checks it.
    pub graph: PathBuf,
    /// Write the picture here (PNG): one column per machine, one box per node, each edge an
    /// arrow labelled with its ports and type, solid blue over iceoryx2 shared memory, dashed
    /// orange over Zenoh.
    #[arg(long, value_name = "FILE.png")]
    pub png: Option<PathBuf>,
    /// Write the mermaid text here instead of printing it (paste it in a markdown file between
    /// ```mermaid fences: GitHub and most editors draw it).
    #[arg(long, value_name = "FILE.mmd")]
    pub mermaid: Option<PathBuf>,
}

/// Shared memory's colour in the picture.
const SHM: EdgeStyle = EdgeStyle {
    color: Rgba::rgb(30, 100, 235),
    dashed: false,
};
/// Zenoh's.
const ZENOH: EdgeStyle = EdgeStyle {
    color: Rgba::rgb(214, 110, 20),
    dashed: true,
};
/// An in-memory edge's (one process group).
const IN_PROCESS: EdgeStyle = EdgeStyle {
    color: Rgba::rgb(40, 150, 60),
    dashed: false,
};

/// Runs `scoutflow graph`.
pub fn run(args: &GraphArgs) -> anyhow::Result<ExitCode> {
    let graph = load_graph(&args.graph, &Overrides::default())?;
    let text = graph.mermaid();
    match &args.mermaid {
        Some(path) => {
            std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
            eprintln!("wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    if let Some(path) = &args.png {
        let png = render_diagram(&diagram(&graph)).context("drawing the graph")?;
        std::fs::write(path, png).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The picture of a graph: vehicle machines first (in file order), then the ground.
pub fn diagram(graph: &Graph) -> Diagram {
    let mut machines: Vec<_> = graph.machines.iter().collect();
    machines.sort_by_key(|m| m.role == MachineRole::Ground);
    let clusters = machines
        .iter()
        .map(|m| Cluster {
            title: match m.vehicle {
                Some(v) => format!("machine {} (vehicle {v})", m.id),
                None => format!("machine {} ({})", m.id, m.role.name()),
            },
            nodes: graph
                .nodes
                .iter()
                .filter(|n| n.machine == m.id)
                .map(|n| DiagramNode {
                    id: n.id.clone(),
                    detail: program_label(graph, n),
                })
                .collect(),
        })
        .collect();
    let edges = graph
        .edges()
        .into_iter()
        .map(|e| DiagramEdge {
            label: if e.output == e.input {
                format!("{} ({})", e.output, e.ty.name())
            } else {
                format!("{} -> {} ({})", e.output, e.input, e.ty.name())
            },
            style: match e.transport {
                Transport::SharedMemory { .. } => SHM,
                Transport::Zenoh => ZENOH,
                Transport::InProcess => IN_PROCESS,
            },
            from: e.from_node,
            to: e.to_node,
        })
        .collect();
    Diagram {
        title: format!(
            "{}: mission {}, clock {} at {} s",
            graph.path.display(),
            graph.mission,
            graph.clock.mode.name(),
            graph.clock.dt_s
        ),
        clusters,
        edges,
        legend: vec![
            ("iceoryx2 shared memory (same vehicle)".into(), SHM),
            ("Zenoh (across machines)".into(), ZENOH),
            ("in memory (one process group)".into(), IN_PROCESS),
        ],
    }
}
