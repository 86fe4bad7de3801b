//! Graph files (`dataflow.yaml`) into `scoutflow_graph::parse_graph`: never a panic; a graph
//! that validates obeys every rule of the format; a refusal is well formed.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Some(text) = scoutflow_fuzz::text(data) {
        scoutflow_fuzz::graph::parse_and_check(text);
    }
});
