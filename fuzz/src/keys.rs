//! Zenoh keys of received samples (`MissionKeys::vehicle_of`): the sender chooses the key, and
//! the vehicle read from it is what `check_delta`, `check_claim` and `check_pose` compare the
//! payload's sender with (and what an access-control rule on `uav/<id>/**` is written against).

use scoutflow_transport::MissionKeys;

/// A key that `vehicle_of` reads as vehicle `v` names `v` the way the key builders write it:
/// `scoutflow/<mission>/uav/<v>` or below it, with `<v>` in its canonical decimal form (no
/// sign, no leading zero), so that one vehicle has one key and a rule on that key covers it.
pub fn vehicle_of(mission: &str, keys: &MissionKeys, key: &str) {
    if let Some(v) = keys.vehicle_of(key) {
        let prefix = format!("scoutflow/{mission}/uav/{v}");
        assert!(
            key == prefix || key.starts_with(&format!("{prefix}/")),
            "key {key:?} is read as vehicle {v}, whose keys are {prefix}/..."
        );
    }
}

/// Every per-vehicle key the builders make reads back as its vehicle; the mission-wide keys
/// name none.
pub fn builders(keys: &MissionKeys, v: u32) {
    for key in [
        keys.status(v),
        keys.map(v),
        keys.plan(v),
        keys.alive(v),
        keys.swarm_delta(v),
        keys.swarm_claim(v),
        keys.swarm_pose(v),
        keys.vehicle_map(v),
    ] {
        assert_eq!(keys.vehicle_of(&key), Some(v), "{key}");
    }
    for key in [keys.swarm_map(), keys.command(), keys.state()] {
        assert_eq!(keys.vehicle_of(&key), None, "{key}");
    }
}
