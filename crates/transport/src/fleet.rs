//! The launched fleet's messages (a fleet graph, `dataflow-fleet.yaml`): the fleet simulator's
//! tick to each swarm vehicle, each vehicle's report, and the frame of swarm messages each
//! vehicle sends the others every tick it flies. All travel over Zenoh as postcard frames
//! ([`crate::wire`]); every number keeps its bits (f64 as f64), so a launched fleet in lockstep
//! computes what the in-process swarm computes.
//!
//! Keys, for mission `M`:
//! - `scoutflow/M/node/<simulator>/tick/<vehicle node>`: [`FleetTick`], to one vehicle;
//! - `scoutflow/M/node/<vehicle node>/report`: [`FleetReport`], to the simulator;
//! - `scoutflow/M/node/<vehicle node>/swarm`: [`SwarmFrame`], to every other vehicle;
//! - liveliness `scoutflow/M/fleet/ready/<vehicle node>`: the vehicle hears every peer.

use serde::{Deserialize, Serialize};

use crate::swarm::{SwarmClaim, SwarmDelta, SwarmPose};
use crate::wire::WireMessage;

/// A vehicle's measurement and what its range sensor sees, at one tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightWire {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Pose estimate: x, y (metres, world frame), yaw (radians).
    pub pose: [f64; 3],
    /// Measured body velocity: forward, leftward (m/s), yaw rate (rad/s).
    pub vel: [f64; 3],
    /// Other vehicles sensed: their id and position relative to this one (world frame, m).
    pub sensed: Vec<(u16, [f64; 2])>,
}

/// The fleet simulator's tick for one vehicle (`scoutflow_runner::VehicleTick` on the wire),
/// or the end of the mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetTick {
    /// The vehicle it is for.
    pub vehicle: u16,
    /// The mission tick.
    pub tick: u64,
    /// Bit j: take vehicle j's frame of the tick before now.
    pub deliver_from: u64,
    /// Vehicles lost, with where each one's body stays (this vehicle's frame), if it does.
    pub lose: Vec<(u16, Option<[f64; 2]>)>,
    /// The tick's flight; `None`: the vehicle is down and hovers.
    pub fly: Option<FlightWire>,
    /// `Some(completed)`: the mission is over (no flight; the vehicle ends).
    pub end: Option<bool>,
}

impl WireMessage for FleetTick {
    const KIND: u8 = 40;
}

/// A vehicle's answer to a tick (`scoutflow_runner::VehicleReport` on the wire).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetReport {
    /// The vehicle.
    pub vehicle: u16,
    /// The tick answered.
    pub tick: u64,
    /// Whether it flew the tick.
    pub flew: bool,
    /// Its command: forward, leftward (m/s), yaw rate (rad/s).
    pub command: [f64; 3],
    /// The room it finished searching this tick, if any.
    pub searched_now: Option<u16>,
    /// Per room, whether its belief counts the room searched.
    pub searched: Vec<bool>,
    /// Its task's mode: 0 idle, 1 search, 2 transit.
    pub mode: u8,
    /// It has nothing it can do.
    pub nothing_to_do: bool,
    /// Per room, why it gave the room up (`StuckReason::code`; 0: it did not).
    pub left: Vec<u8>,
    /// Bytes of the map delta it sent this tick.
    pub delta_bytes: u32,
    /// Map deltas it sent this tick.
    pub deltas: u16,
    /// In a greeting (tick [`SwarmFrame::HELLO`]): the fingerprint of the vehicle's mission
    /// settings, which the simulator compares with its own; 0 otherwise.
    pub config: u64,
}

impl WireMessage for FleetReport {
    const KIND: u8 = 41;
}

/// One swarm message in a [`SwarmFrame`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SwarmItem {
    /// A map delta.
    Delta(SwarmDelta),
    /// A room claim or withdrawal.
    Claim(SwarmClaim),
    /// A pose broadcast.
    Pose(SwarmPose),
}

/// Every swarm message one vehicle sent at one tick, in the order it sent them.
/// `tick` [`SwarmFrame::HELLO`] is a greeting before the first tick (no messages): a vehicle
/// that hears every peer's knows they hear it. A frame with `ask` is a request: the sender
/// lacks the frames of `tick` of the vehicles listed, and each of them sends its own again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmFrame {
    /// The sender.
    pub vehicle: u16,
    /// The tick the messages were sent at (a request: the tick whose frames it lacks).
    pub tick: u64,
    /// The messages.
    pub items: Vec<SwarmItem>,
    /// A request: the vehicles whose frames of `tick` the sender lacks (empty otherwise).
    pub ask: Vec<u16>,
}

impl SwarmFrame {
    /// The tick of a greeting.
    pub const HELLO: u64 = u64::MAX;
}

impl WireMessage for SwarmFrame {
    const KIND: u8 = 42;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{decode, encode};

    #[test]
    fn frames_round_trip_bit_for_bit() {
        let t = FleetTick {
            vehicle: 3,
            tick: 1234,
            deliver_from: 0b1011,
            lose: vec![(2, Some([0.1 + 0.2, -1e-300])), (5, None)],
            fly: Some(FlightWire {
                time_s: 61.7,
                pose: [1.0 / 3.0, 2.0_f64.sqrt(), -std::f64::consts::PI],
                vel: [0.25, -0.0, 1e-17],
                sensed: vec![(1, [0.3, -0.7])],
            }),
            end: None,
        };
        let back: FleetTick = decode(&encode(&t).unwrap()).unwrap();
        assert_eq!(back, t);
        let f = back.fly.unwrap();
        assert_eq!(f.vel[1].to_bits(), (-0.0f64).to_bits());
        let frame = SwarmFrame {
            vehicle: 1,
            tick: 7,
            items: vec![SwarmItem::Pose(SwarmPose {
                vehicle: 1,
                tick: 7,
                x_m: 0.1,
                y_m: 0.2,
                yaw_rad: 0.3,
                mode: 1,
            })],
            ask: Vec::new(),
        };
        assert_eq!(
            decode::<SwarmFrame>(&encode(&frame).unwrap()).unwrap(),
            frame
        );
    }
}
