//! The built-in operators, their ports and the message types on the edges: a static table.

use std::fmt;
use std::str::FromStr;

use crate::error::ParseNameError;

/// The type of the messages on an edge. Both ends of an edge must agree on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MsgType {
    /// A pose estimate and velocity of one vehicle (simulator -> map manager).
    Pose,
    /// The local planner's observation: a search or a transit observation, or hover.
    Observation,
    /// A body-frame velocity setpoint (local planner -> low-level control -> simulator).
    VelocitySetpoint,
    /// The global planner's observation: where the vehicle is, which rooms are searched.
    GlobalObservation,
    /// The global planner's answer: a room index (search it or move there).
    Plan,
    /// The map manager's status for the simulator (mission done, tick answered).
    MapStatus,
    /// Progress of one vehicle for the ground station.
    VehicleStatus,
    /// A fleet's tick for one vehicle: its measurement and sensed neighbours, the peers whose
    /// messages to take, the vehicles lost (fleet simulator -> swarm vehicle).
    FleetTick,
    /// A swarm vehicle's answer to a tick: its command and what the world records of it.
    FleetReport,
    /// One swarm vehicle's messages of one tick for the others: map delta, room claims, pose.
    SwarmFrame,
}

impl MsgType {
    /// Every message type, in table order.
    pub const ALL: [MsgType; 10] = [
        MsgType::Pose,
        MsgType::Observation,
        MsgType::VelocitySetpoint,
        MsgType::GlobalObservation,
        MsgType::Plan,
        MsgType::MapStatus,
        MsgType::VehicleStatus,
        MsgType::FleetTick,
        MsgType::FleetReport,
        MsgType::SwarmFrame,
    ];

    /// The kebab-case name used in messages and docs, for example `velocity-setpoint`.
    pub fn name(self) -> &'static str {
        match self {
            MsgType::Pose => "pose",
            MsgType::Observation => "observation",
            MsgType::VelocitySetpoint => "velocity-setpoint",
            MsgType::GlobalObservation => "global-observation",
            MsgType::Plan => "plan",
            MsgType::MapStatus => "map-status",
            MsgType::VehicleStatus => "vehicle-status",
            MsgType::FleetTick => "fleet-tick",
            MsgType::FleetReport => "fleet-report",
            MsgType::SwarmFrame => "swarm-frame",
        }
    }

    /// Whether the type has a fixed-size shared-memory form (iceoryx2). The vehicle status and
    /// the fleet's messages (variable length) lack one: they travel over Zenoh only.
    pub fn shared_memory(self) -> bool {
        !matches!(
            self,
            MsgType::VehicleStatus
                | MsgType::FleetTick
                | MsgType::FleetReport
                | MsgType::SwarmFrame
        )
    }
}

impl fmt::Display for MsgType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MsgType {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MsgType::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| ParseNameError::new("message type", s, MsgType::ALL.map(MsgType::name)))
    }
}

/// How a node reacts to an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputRole {
    /// A message on this input makes the node step. Loops of trigger inputs must pass through
    /// the clock source. (Outputs are listed with this role too; it means nothing there.)
    Trigger,
    /// An answer to a request the node made (the global planner's plan to the map manager); it
    /// does not start a step, so it closes no loop.
    Reply,
    /// A message the node handles when it comes, outside the clock (the ground station).
    Event,
}

/// One port of an operator: its name, its message type and, for inputs, its role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PortSpec {
    /// The port's name as written in `dataflow.yaml` (`command`, `pose`, ...).
    pub name: &'static str,
    /// The message type it carries.
    pub ty: MsgType,
    /// The role of an input; [`InputRole::Trigger`] for outputs.
    pub role: InputRole,
    /// An input that takes every vehicle's output (`source: node{*}/output` in a fleet graph):
    /// any number of sources, none with one vehicle. Other inputs take exactly one.
    pub many: bool,
}

const fn port(name: &'static str, ty: MsgType, role: InputRole) -> PortSpec {
    PortSpec {
        name,
        ty,
        role,
        many: false,
    }
}

const fn port_many(name: &'static str, ty: MsgType, role: InputRole) -> PortSpec {
    PortSpec {
        name,
        ty,
        role,
        many: true,
    }
}

use InputRole::{Event, Reply, Trigger};

const SIMULATOR_IN: &[PortSpec] = &[
    port("command", MsgType::VelocitySetpoint, Trigger),
    port("status", MsgType::MapStatus, Trigger),
];
const SIMULATOR_OUT: &[PortSpec] = &[port("pose", MsgType::Pose, Trigger)];
const MAP_MANAGER_IN: &[PortSpec] = &[
    port("pose", MsgType::Pose, Trigger),
    port("plan", MsgType::Plan, Reply),
];
const MAP_MANAGER_OUT: &[PortSpec] = &[
    port("observation", MsgType::Observation, Trigger),
    port("global", MsgType::GlobalObservation, Trigger),
    port("status", MsgType::MapStatus, Trigger),
    port("progress", MsgType::VehicleStatus, Trigger),
];
const GLOBAL_PLANNER_IN: &[PortSpec] = &[port("global", MsgType::GlobalObservation, Trigger)];
const GLOBAL_PLANNER_OUT: &[PortSpec] = &[port("plan", MsgType::Plan, Trigger)];
const LOCAL_PLANNER_IN: &[PortSpec] = &[port("observation", MsgType::Observation, Trigger)];
const LOCAL_PLANNER_OUT: &[PortSpec] = &[port("setpoint", MsgType::VelocitySetpoint, Trigger)];
const LOW_LEVEL_IN: &[PortSpec] = &[port("setpoint", MsgType::VelocitySetpoint, Trigger)];
const LOW_LEVEL_OUT: &[PortSpec] = &[port("command", MsgType::VelocitySetpoint, Trigger)];
const GROUND_STATION_IN: &[PortSpec] = &[port("progress", MsgType::VehicleStatus, Event)];
const GROUND_STATION_OUT: &[PortSpec] = &[];
const FLEET_SIMULATOR_IN: &[PortSpec] = &[port_many("report", MsgType::FleetReport, Trigger)];
const FLEET_SIMULATOR_OUT: &[PortSpec] = &[port("tick", MsgType::FleetTick, Trigger)];
const SWARM_VEHICLE_IN: &[PortSpec] = &[
    port("tick", MsgType::FleetTick, Trigger),
    port_many("peers", MsgType::SwarmFrame, Reply),
];
const SWARM_VEHICLE_OUT: &[PortSpec] = &[
    port("report", MsgType::FleetReport, Trigger),
    port("swarm", MsgType::SwarmFrame, Trigger),
    port("progress", MsgType::VehicleStatus, Trigger),
];

/// Which kind of machine an operator may run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Placement {
    /// Only on a machine of role `vehicle`.
    Vehicle,
    /// Only on a machine of role `ground`.
    Ground,
    /// On either.
    Any,
}

/// A built-in dataflow operator: what a node runs (by `crate`, or by `path` + `interface`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Operator {
    /// The swarm simulator: vehicle models, noise, collisions, true coverage; the clock.
    Simulator,
    /// Map management: belief map, tasks, observations, completion events.
    MapManager,
    /// The global planner: exact, greedy or a trained policy over rooms.
    GlobalPlanner,
    /// The local planner: a policy per room kind plus transit, or the scripted planner.
    LocalPlanner,
    /// Low-level control: limits and the setpoint-timeout failsafe before a vehicle backend.
    LowLevelControl,
    /// The ground station: prints mission progress.
    GroundStation,
    /// A fleet's simulator: every vehicle's body in one world (the Iris swarm backend), their
    /// range sensing and liveliness, true coverage; the clock of a fleet graph.
    FleetSimulator,
    /// One vehicle of a fleet: map manager, global planner with room claims, local planner,
    /// low-level control and the separation filter, in one process (in-memory edges between
    /// them), talking to the other vehicles through its `swarm` output and `peers` input.
    SwarmVehicle,
}

impl Operator {
    /// Every operator, in table order.
    pub const ALL: [Operator; 8] = [
        Operator::Simulator,
        Operator::MapManager,
        Operator::GlobalPlanner,
        Operator::LocalPlanner,
        Operator::LowLevelControl,
        Operator::GroundStation,
        Operator::FleetSimulator,
        Operator::SwarmVehicle,
    ];

    /// The operator's name, as written after `interface:` (`map-manager`).
    pub fn name(self) -> &'static str {
        match self {
            Operator::Simulator => "simulator",
            Operator::MapManager => "map-manager",
            Operator::GlobalPlanner => "global-planner",
            Operator::LocalPlanner => "local-planner",
            Operator::LowLevelControl => "low-level-control",
            Operator::GroundStation => "ground-station",
            Operator::FleetSimulator => "fleet-simulator",
            Operator::SwarmVehicle => "swarm-vehicle",
        }
    }

    /// The crate of the built-in node, as written after `crate:` (`scoutflow-map-manager`).
    pub fn crate_name(self) -> &'static str {
        match self {
            Operator::Simulator => "scoutflow-simulator",
            Operator::MapManager => "scoutflow-map-manager",
            Operator::GlobalPlanner => "scoutflow-global-planner",
            Operator::LocalPlanner => "scoutflow-local-planner",
            Operator::LowLevelControl => "scoutflow-low-level-control",
            Operator::GroundStation => "scoutflow-ground-station",
            Operator::FleetSimulator => "scoutflow-fleet-simulator",
            Operator::SwarmVehicle => "scoutflow-swarm-vehicle",
        }
    }

    /// The operator whose crate is `name`, if any.
    pub fn from_crate_name(name: &str) -> Option<Operator> {
        Operator::ALL.into_iter().find(|o| o.crate_name() == name)
    }

    /// The operator's inputs; every one of them is required.
    pub fn inputs(self) -> &'static [PortSpec] {
        match self {
            Operator::Simulator => SIMULATOR_IN,
            Operator::MapManager => MAP_MANAGER_IN,
            Operator::GlobalPlanner => GLOBAL_PLANNER_IN,
            Operator::LocalPlanner => LOCAL_PLANNER_IN,
            Operator::LowLevelControl => LOW_LEVEL_IN,
            Operator::GroundStation => GROUND_STATION_IN,
            Operator::FleetSimulator => FLEET_SIMULATOR_IN,
            Operator::SwarmVehicle => SWARM_VEHICLE_IN,
        }
    }

    /// The operator's outputs.
    pub fn outputs(self) -> &'static [PortSpec] {
        match self {
            Operator::Simulator => SIMULATOR_OUT,
            Operator::MapManager => MAP_MANAGER_OUT,
            Operator::GlobalPlanner => GLOBAL_PLANNER_OUT,
            Operator::LocalPlanner => LOCAL_PLANNER_OUT,
            Operator::LowLevelControl => LOW_LEVEL_OUT,
            Operator::GroundStation => GROUND_STATION_OUT,
            Operator::FleetSimulator => FLEET_SIMULATOR_OUT,
            Operator::SwarmVehicle => SWARM_VEHICLE_OUT,
        }
    }

    /// The input called `name`, if the operator has one.
    pub fn input(self, name: &str) -> Option<&'static PortSpec> {
        self.inputs().iter().find(|p| p.name == name)
    }

    /// The output called `name`, if the operator has one.
    pub fn output(self, name: &str) -> Option<&'static PortSpec> {
        self.outputs().iter().find(|p| p.name == name)
    }

    /// Whether a node of this operator can be `clock.source` (a simulator or a fleet
    /// simulator).
    pub fn clock_capable(self) -> bool {
        matches!(self, Operator::Simulator | Operator::FleetSimulator)
    }

    /// Which machines the operator may run on.
    pub fn placement(self) -> Placement {
        match self {
            Operator::GlobalPlanner | Operator::FleetSimulator => Placement::Any,
            Operator::GroundStation => Placement::Ground,
            _ => Placement::Vehicle,
        }
    }
}

impl fmt::Display for Operator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Operator {
    type Err = ParseNameError;
    /// Parse an operator name (`map-manager`), not a crate name.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Operator::ALL
            .into_iter()
            .find(|o| o.name() == s)
            .ok_or_else(|| ParseNameError::new("interface", s, Operator::ALL.map(Operator::name)))
    }
}

/// The names of `ports`, joined by ", " (or "none").
pub(crate) fn port_names(ports: &[PortSpec]) -> String {
    if ports.is_empty() {
        return "none".to_string();
    }
    ports.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for op in Operator::ALL {
            assert_eq!(op.name().parse::<Operator>(), Ok(op));
            assert_eq!(Operator::from_crate_name(op.crate_name()), Some(op));
            assert_eq!(op.crate_name(), format!("scoutflow-{}", op.name()));
        }
        for ty in MsgType::ALL {
            assert_eq!(ty.name().parse::<MsgType>(), Ok(ty));
        }
        assert!("scoutflow-simulator".parse::<Operator>().is_err());
        assert_eq!(Operator::from_crate_name("simulator"), None);
    }

    #[test]
    fn table_facts() {
        assert!(Operator::Simulator.clock_capable());
        assert_eq!(
            Operator::ALL.iter().filter(|o| o.clock_capable()).count(),
            2
        );
        assert!(!MsgType::VehicleStatus.shared_memory());
        assert_eq!(MsgType::ALL.iter().filter(|t| t.shared_memory()).count(), 6);
        assert!(
            Operator::SwarmVehicle
                .input("peers")
                .is_some_and(|p| p.many)
        );
        assert_eq!(
            Operator::MapManager.input("plan").map(|p| p.role),
            Some(InputRole::Reply)
        );
        assert_eq!(
            Operator::GroundStation.input("progress").map(|p| p.role),
            Some(InputRole::Event)
        );
        assert!(Operator::GroundStation.outputs().is_empty());
        assert_eq!(Operator::GroundStation.placement(), Placement::Ground);
        assert_eq!(Operator::GlobalPlanner.placement(), Placement::Any);
        // Every input type is produced by some operator's output.
        for op in Operator::ALL {
            for i in op.inputs() {
                assert!(
                    Operator::ALL
                        .iter()
                        .any(|o| o.outputs().iter().any(|p| p.ty == i.ty)),
                    "{op} input {} has no producer",
                    i.name
                );
            }
        }
    }
}
