//! Off-board frames into `scoutflow_transport::decode::<T>`, for every message type of the
//! graph's Zenoh edges, the ground station and the latency probe (the swarm's own messages have
//! `swarm_messages`). Each frame is offered to every type: at most the one whose kind byte it
//! carries may accept it; what decodes must round-trip and pass its type's own checks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scoutflow_fuzz::wire::{
    all_kinds, global_obs, map_status, observation, plan, round_trip, static_checks,
};
use scoutflow_transport::probe::{ProbeCommand, ProbePose};
use scoutflow_transport::{
    ActionCommand, ClockTick, GlobalObsSample, GlobalPlan, MapStatusSample, MapUpdate,
    MissionState, ObservationWire, PlanSample, PoseSample, TickAck, VehicleStatus,
    VelocitySetpoint,
};

fuzz_target!(
    init: {
        static_checks(&all_kinds());
        scoutflow_fuzz::seeds::write_if_asked("wire_frames");
    },
    |frame: &[u8]| {
    round_trip::<VehicleStatus>(frame);
    round_trip::<MapUpdate>(frame);
    round_trip::<GlobalPlan>(frame);
    round_trip::<MissionState>(frame);
    round_trip::<PoseSample>(frame);
    round_trip::<VelocitySetpoint>(frame);
    round_trip::<ClockTick>(frame);
    round_trip::<TickAck>(frame);
    round_trip::<ActionCommand>(frame);
    round_trip::<ProbePose>(frame);
    round_trip::<ProbeCommand>(frame);
    if let Some(s) = round_trip::<GlobalObsSample>(frame) {
        global_obs(&s);
    }
    if let Some(s) = round_trip::<PlanSample>(frame) {
        plan(&s);
    }
    if let Some(s) = round_trip::<MapStatusSample>(frame) {
        map_status(&s);
    }
    if let Some(w) = round_trip::<ObservationWire>(frame) {
        observation(&w);
    }
    }
);
