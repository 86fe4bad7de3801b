//! Bytes from the autopilot into the MAVLink backend: the `mavlink` crate splits them into
//! frames, `OffboardMachine` acts on them (`scoutflow_fuzz::mavlink` lists the properties).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(init: scoutflow_fuzz::mavlink::write_seeds_if_asked(), |data: &[u8]| {
    let _ = scoutflow_fuzz::mavlink::run(data);
});
