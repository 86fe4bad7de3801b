//! Seed inputs made with the real encoder, so that they follow the wire format as it is now
//! (a new `WIRE_VERSION` or a new field changes them with it). Every target writes its own when
//! `SCOUTFLOW_FUZZ_SEEDS` names a folder (`.ci/fuzz` does that before each run); the copies in
//! `fuzz/corpus/<target>/gen-*` were written the same way.
//!
//! The three message types whose fields are still growing (`VehicleStatus`, `MapUpdate`,
//! `MissionState`) are built from JSON, so that a new field makes this skip one seed (and say
//! so) instead of breaking the fuzz build.

use scoutflow_map::RoomKind;
use scoutflow_msg::{BodyVelocity, GlobalObservation, LocalAction, Pose2};
use scoutflow_transport::probe::{ProbeCommand, ProbePose};
use scoutflow_transport::swarm::NO_ROOM;
use scoutflow_transport::{
    ActionCommand, ClockTick, GlobalObsSample, GlobalPlan, MapStatusSample, MissionCommand,
    MissionKeys, MissionOrder, ObservationSample, PlanSample, PortPayload, PoseSample, SwarmCell,
    SwarmClaim, SwarmDelta, SwarmMap, SwarmPose, TickAck, VelocitySetpoint, WireMessage, encode,
};
use serde_json::json;

/// The environment variable naming the folder to write seeds into.
pub const ENV: &str = crate::SEEDS_ENV;

type Seeds = Vec<(String, Vec<u8>)>;

fn frame<T: WireMessage>(out: &mut Seeds, name: &str, msg: &T) {
    match encode(msg) {
        Ok(f) => out.push((name.to_string(), f)),
        Err(e) => eprintln!("seed {name}: cannot encode: {e}"),
    }
}

fn from_json<T: WireMessage>(out: &mut Seeds, name: &str, value: serde_json::Value) {
    match serde_json::from_value::<T>(value) {
        Ok(msg) => frame(out, name, &msg),
        Err(e) => eprintln!("seed {name} skipped (the message changed shape?): {e}"),
    }
}

/// The seeds of `wire_frames`: one or two frames of every message type it decodes.
pub fn wire_frames() -> Seeds {
    let mut out = Seeds::new();
    let pose = json!({"x_m": 3.25, "y_m": -1.5, "yaw_rad": 0.785});
    let rooms = json!([
        {"room": 0, "explored_m2": 12.5, "total_m2": 100.0, "searched": false},
        {"room": 3, "explored_m2": 51.0, "total_m2": 60.0, "searched": true}
    ]);
    from_json::<scoutflow_transport::VehicleStatus>(
        &mut out,
        "vehicle-status",
        json!({"vehicle_id": 2, "time_s": 41.5, "pose": pose, "mode": "Searching", "room": 3,
               "rooms": rooms, "rays_m": [1.0, 2.5, 6.0, 0.4]}),
    );
    from_json::<scoutflow_transport::VehicleStatus>(
        &mut out,
        "vehicle-status-idle",
        json!({"vehicle_id": 0, "time_s": 0.0, "pose": pose, "mode": "Idle", "room": null,
               "rooms": [], "rays_m": []}),
    );
    from_json::<scoutflow_transport::MapUpdate>(
        &mut out,
        "map-update",
        json!({"vehicle_id": 1, "time_s": 7.25, "location": 2, "searched": [true, false, false],
               "newly_explored": [{"room": 2, "ix": 4, "iy": 7}, {"room": 2, "ix": 5, "iy": 7}]}),
    );
    from_json::<scoutflow_transport::MissionState>(
        &mut out,
        "mission-state",
        json!({"mission": "demo", "time_s": 120.0, "phase": "Running",
               "searched": [true, false, true, false], "vehicles": [0, 1, 2]}),
    );
    from_json::<GlobalPlan>(
        &mut out,
        "global-plan",
        json!({"vehicle_id": 1, "seq": 9, "action": "MoveTo", "target_room": 3}),
    );
    let vel = BodyVelocity::new(0.4, -0.1, 0.2);
    let p = Pose2::new(3.25, -1.5, 0.785);
    frame(
        &mut out,
        "pose-sample",
        &PoseSample::new(2.5, 0, 50, p, vel),
    );
    frame(
        &mut out,
        "setpoint",
        &VelocitySetpoint::new(2.5, 0, 50, vel),
    );
    frame(
        &mut out,
        "clock-tick",
        &ClockTick {
            tick: 50,
            sim_time_s: 2.5,
            dt_s: 0.05,
            last: 0,
            reserved: [0; 7],
        },
    );
    frame(
        &mut out,
        "tick-ack",
        &TickAck {
            tick: 50,
            node_index: 3,
            status: 0,
        },
    );
    let action = LocalAction {
        dvx_mps: 0.1,
        dvy_mps: -0.05,
        dyaw_rate_radps: 0.0,
    };
    frame(&mut out, "action", &ActionCommand::new(2.5, 0, 50, action));
    let obs = GlobalObservation {
        location: 1,
        searched: vec![true, false, false, true],
    };
    if let Some(g) = GlobalObsSample::new(4, 2.5, 0, &obs) {
        frame(&mut out, "global-obs", &g);
    }
    frame(&mut out, "plan-room", &PlanSample::new(4, 0, Some(2)));
    frame(&mut out, "plan-finish", &PlanSample::new(5, 0, None));
    let mut status = MapStatusSample {
        n_rooms: 4,
        mode: 1,
        room: 2,
        action_room: 2,
        ..MapStatusSample::default()
    };
    status.belief_explored[..4].copy_from_slice(&[120, 0, 33, 400]);
    frame(&mut out, "map-status", &status);
    let search = [0.5f32; scoutflow_msg::SEARCH_OBS_LEN];
    let transit = [1.5f32; scoutflow_msg::TRANSIT_OBS_LEN];
    let samples = [
        ("obs-hover", ObservationSample::hover(2.5, 0, 50)),
        (
            "obs-search",
            ObservationSample::search(2.5, 0, 50, RoomKind::OneObstacle, &search),
        ),
        (
            "obs-transit",
            ObservationSample::transit(2.5, 0, 50, &transit),
        ),
    ];
    for (name, s) in samples {
        frame(&mut out, name, &s.to_wire());
    }
    frame(
        &mut out,
        "probe-pose",
        &ProbePose {
            seq: 7,
            time_s: 0.35,
            pose: p,
            vel,
        },
    );
    frame(
        &mut out,
        "probe-command",
        &ProbeCommand {
            pose_seq: 7,
            action,
        },
    );
    out
}

/// The seeds of `swarm_messages`: `[map, key vehicle]` then a frame that passes its checks
/// (and a few that do not).
pub fn swarm_messages() -> Seeds {
    let mut frames = Seeds::new();
    let shape = &crate::swarm::shapes()[0];
    let explorable: Vec<SwarmCell> = (0..shape.rooms())
        .flat_map(|r| (0..shape.cells(r)).map(move |c| (r, c)))
        .filter_map(|(r, c)| {
            let (room, cell) = (u16::try_from(r).ok()?, u16::try_from(c).ok()?);
            (shape.is_explorable(room, cell) == Some(true)).then_some(SwarmCell { room, cell })
        })
        .collect();
    let cells: Vec<SwarmCell> = explorable.iter().step_by(37).copied().collect();
    frame(
        &mut frames,
        "delta",
        &SwarmDelta {
            vehicle: 1,
            seq: 12,
            cells: cells.clone(),
        },
    );
    frame(
        &mut frames,
        "delta-empty",
        &SwarmDelta {
            vehicle: 1,
            seq: 0,
            cells: Vec::new(),
        },
    );
    for (name, room) in [
        ("claim", 2),
        ("claim-withdraw", NO_ROOM),
        ("claim-no-room", 9),
    ] {
        frame(
            &mut frames,
            name,
            &SwarmClaim {
                stamp_tick: 400,
                cost_dm: 85,
                vehicle: 1,
                room,
            },
        );
    }
    frame(
        &mut frames,
        "pose",
        &SwarmPose {
            vehicle: 1,
            tick: 400,
            x_m: 4.5,
            y_m: 12.25,
            yaw_rad: -1.2,
            mode: SwarmPose::MODE_SEARCH,
        },
    );
    let mut map = SwarmMap::empty(shape);
    for c in &cells {
        map.insert(c.room, c.cell);
    }
    map.rooms_searched[0] = true;
    frame(&mut frames, "snapshot", &map);
    frame(&mut frames, "snapshot-empty", &SwarmMap::empty(shape));
    frame(
        &mut frames,
        "command",
        &MissionCommand {
            seq: 1,
            order: MissionOrder::Start,
        },
    );
    frames
        .into_iter()
        .map(|(name, f)| (name, [vec![0, 1], f].concat()))
        .collect()
}

/// The seeds of `offboard_keys`: `[mission length, vehicle]`, the mission, a key of it.
pub fn offboard_keys() -> Seeds {
    let mission = "demo";
    let Ok(keys) = MissionKeys::new(mission) else {
        return Seeds::new();
    };
    [
        ("delta", keys.swarm_delta(3)),
        ("status", keys.status(12)),
        ("every", keys.every_vehicle("claim")),
        ("command", keys.command()),
    ]
    .into_iter()
    .map(|(name, key)| {
        let mut input = vec![mission.len() as u8, 3];
        input.extend_from_slice(mission.as_bytes());
        input.extend_from_slice(key.as_bytes());
        (name.to_string(), input)
    })
    .collect()
}

/// Writes the seeds of `target` into the folder `SCOUTFLOW_FUZZ_SEEDS` names, if it is set;
/// file names start with `gen-`. Targets whose seeds are repository files write none.
pub fn write_if_asked(target: &str) {
    let seeds: fn() -> Seeds = match target {
        "wire_frames" => wire_frames,
        "swarm_messages" => swarm_messages,
        "offboard_keys" => offboard_keys,
        _ => return,
    };
    crate::write_seeds(seeds);
}
