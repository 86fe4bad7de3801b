//! Check graph files and print what the loader says: `cargo run -p scoutflow-graph --example
//! check_graph -- dataflow.yaml [MORE.yaml...]`. Prints each graph's edges and transports, or
//! every problem as `FILE:LINE: MESSAGE`; exits 1 when some file is refused.

use std::path::Path;
use std::process::ExitCode;

use scoutflow_graph::{Overrides, Transport, load_graph};

fn main() -> ExitCode {
    let mut refused = 0;
    for arg in std::env::args().skip(1) {
        match load_graph(Path::new(&arg), &Overrides::default()) {
            Ok(graph) => {
                println!(
                    "{arg}: mission {}, {} nodes on {} machines, map {} ({} rooms)",
                    graph.mission,
                    graph.nodes.len(),
                    graph.machines.len(),
                    graph.map.name,
                    graph.map.rooms.len()
                );
                for e in graph.edges() {
                    let how = match e.transport {
                        Transport::SharedMemory { vehicle } => {
                            format!("shared memory, vehicle {vehicle}")
                        }
                        Transport::Zenoh => "zenoh".to_string(),
                        Transport::InProcess => "in process".to_string(),
                    };
                    println!(
                        "  {}/{} -> {}.{} ({}): {how}",
                        e.from_node, e.output, e.to_node, e.input, e.ty
                    );
                }
            }
            Err(e) => {
                refused += 1;
                eprintln!("{e}");
            }
        }
    }
    if refused > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
