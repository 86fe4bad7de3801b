//! Scoutflow's in-process lockstep runner: one mission, every operator in one thread.
//!
//! The runner wires the operators of `nodes/` exactly as the dataflow graph does, without
//! transports: a 20 Hz clock tick drives the simulator and the map manager, every second tick
//! the local planner (10 Hz), the global planner whenever a macro action completes. Time is
//! simulated, so a mission runs as fast as the machine allows, and one seed gives one result:
//! the trace it writes is the same byte for byte on every run.

mod mission;
pub mod parts;
pub mod replay;
pub mod seeds;
pub mod stuck;
pub mod swarm;
mod trace;

pub use mission::{
    Goal, MissionConfig, MissionSummary, MissionTap, NoTap, Outcome, RoomSummary, RunnerError,
    Watched, local_input, run_mission, run_mission_tapped, run_mission_watched, run_mission_with,
};
pub use parts::{mission_bound, room_distances};
pub use stuck::{RoomLeft, StuckReason};
pub use swarm::{
    Fleet, Flight, Kill, LocalFleet, ReceiveError, Sensed, SwarmConfig, SwarmError, SwarmMessage,
    SwarmSetup, SwarmSummary, SwarmVehicle, VehicleReport, VehicleStep, VehicleSummary,
    VehicleTick, run_fleet, run_swarm, run_swarm_observed, run_swarm_traced,
};
pub use trace::{TraceHeader, TraceRecord, TraceSample, read_trace};
