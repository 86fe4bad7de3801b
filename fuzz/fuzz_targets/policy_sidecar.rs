//! Policy sidecars (`NAME.json` beside `NAME.onnx`) through the parse and checks of
//! `scoutflow_policy::Policy::load`: `Sidecar::from_json_str`, then `Sidecar::validate`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    scoutflow_fuzz::sidecar::parse_and_check(data);
});
