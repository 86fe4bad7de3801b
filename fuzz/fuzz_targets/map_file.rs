//! Map files into `scoutflow_map::parse_map`: never a panic; a map that loads obeys every rule
//! of `maps/README.md`; its `MapSpec` serialized to YAML parses again to the same map (or the
//! same problems).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Some(text) = scoutflow_fuzz::text(data) {
        scoutflow_fuzz::map::parse_and_check(text);
    }
});
