//! Zenoh keys of received samples into `MissionKeys::vehicle_of` (the sender picks the key).
//!
//! Input: byte 0 is the length of a mission name taken from the bytes after it (a name the
//! keys refuse falls back to `fuzz`), byte 1 a vehicle id for the key builders, the rest the key.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scoutflow_fuzz::keys::{builders, vehicle_of};
use scoutflow_transport::MissionKeys;

fuzz_target!(init: scoutflow_fuzz::seeds::write_if_asked("offboard_keys"), |data: &[u8]| {
    let [len, v, rest @ ..] = data else {
        return;
    };
    let len = usize::from(*len % 40).min(rest.len());
    let (name, key) = rest.split_at(len);
    let named = std::str::from_utf8(name)
        .ok()
        .and_then(|m| MissionKeys::new(m).ok().map(|k| (m.to_string(), k)));
    let (mission, keys) = named.unwrap_or_else(|| {
        ("fuzz".to_string(), MissionKeys::new("fuzz").expect("a valid mission name"))
    });
    builders(&keys, u32::from(*v) * 16_777_259);
    if let Ok(key) = std::str::from_utf8(key) {
        vehicle_of(&mission, &keys, key);
    }
});
