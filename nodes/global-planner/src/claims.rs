//! Multi-vehicle global planning: room claims and a distance-aware allocation.
//!
//! Each vehicle plans for itself, with no ground station needed. Before it searches a room (or
//! flies to one) it publishes a [`RoomClaim`]; every vehicle keeps a [`ClaimBoard`] of the latest
//! claim of each live vehicle. Among the claims on one room the least `(stamp_tick, cost_dm,
//! vehicle)` holds it: the first to claim, then the nearest, then the lowest id. The order is
//! total, so every vehicle that has seen the same claims names the same holder, whatever order
//! they arrived in. A vehicle's newer claim replaces its older one, so it holds at most one room;
//! [`NO_ROOM`] withdraws. A lost vehicle's claims go with it ([`ClaimBoard::lose`]).
//!
//! The planner's observation marks a room held by another vehicle as searched (the paper's policy
//! sees a claimed room as done), so any global planner, the paper-form policy included, plans
//! around the others. Which room a vehicle takes when several are free comes from [`allocate`].

use std::collections::{BTreeMap, BTreeSet};

use scoutflow_msg::RoomClaim;

/// The room of a withdrawal: the vehicle holds nothing.
pub const NO_ROOM: u16 = u16::MAX;

/// Why a claim was refused (it changed nothing).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ClaimError {
    /// The claim names a room the map does not have.
    #[error("claim by vehicle {vehicle} names room {room}; the map has {rooms} rooms")]
    NoSuchRoom {
        /// Claiming vehicle.
        vehicle: u16,
        /// Room named.
        room: u16,
        /// Rooms in the map.
        rooms: usize,
    },
    /// The claim names a vehicle the swarm does not have.
    #[error("claim names vehicle {vehicle}; the swarm has vehicles 0 to {max}")]
    NoSuchVehicle {
        /// Vehicle named.
        vehicle: u16,
        /// Highest vehicle id.
        max: u16,
    },
    /// The claim is older than one the vehicle already made (a late or replayed message).
    #[error("claim by vehicle {vehicle} at tick {stamp} is older than its claim at tick {latest}")]
    Stale {
        /// Claiming vehicle.
        vehicle: u16,
        /// Its stamp.
        stamp: u64,
        /// The stamp of the claim it already holds.
        latest: u64,
    },
}

/// Every live vehicle's latest claim.
#[derive(Debug, Clone, Default)]
pub struct ClaimBoard {
    rooms: usize,
    vehicles: usize,
    latest: BTreeMap<u16, RoomClaim>,
    lost: BTreeSet<u16>,
}

impl ClaimBoard {
    /// An empty board for `rooms` rooms and vehicles `0..vehicles`.
    pub fn new(rooms: usize, vehicles: usize) -> Self {
        Self {
            rooms,
            vehicles,
            ..Self::default()
        }
    }

    /// Takes a claim (or a withdrawal, room [`NO_ROOM`]). A claim of a lost vehicle is ignored
    /// (Ok(false)); a claim equal to the one held changes nothing (Ok(false)).
    pub fn offer(&mut self, claim: RoomClaim) -> Result<bool, ClaimError> {
        if usize::from(claim.vehicle) >= self.vehicles {
            return Err(ClaimError::NoSuchVehicle {
                vehicle: claim.vehicle,
                max: u16::try_from(self.vehicles.saturating_sub(1)).unwrap_or(u16::MAX),
            });
        }
        if claim.room != NO_ROOM && usize::from(claim.room) >= self.rooms {
            return Err(ClaimError::NoSuchRoom {
                vehicle: claim.vehicle,
                room: claim.room,
                rooms: self.rooms,
            });
        }
        if self.lost.contains(&claim.vehicle) {
            return Ok(false);
        }
        if let Some(old) = self.latest.get(&claim.vehicle) {
            if claim.stamp_tick < old.stamp_tick {
                return Err(ClaimError::Stale {
                    vehicle: claim.vehicle,
                    stamp: claim.stamp_tick,
                    latest: old.stamp_tick,
                });
            }
            if *old == claim {
                return Ok(false);
            }
        }
        self.latest.insert(claim.vehicle, claim);
        Ok(true)
    }

    /// The vehicle is gone (its liveliness token disappeared, or it collided): its claims go and
    /// later claims of it are ignored. Returns whether it held a room.
    pub fn lose(&mut self, vehicle: u16) -> bool {
        self.lost.insert(vehicle);
        self.latest
            .remove(&vehicle)
            .is_some_and(|c| c.room != NO_ROOM)
    }

    /// Whether the vehicle was lost.
    pub fn is_lost(&self, vehicle: u16) -> bool {
        self.lost.contains(&vehicle)
    }

    /// The vehicle holding `room`, if any.
    pub fn holder(&self, room: usize) -> Option<u16> {
        self.latest
            .values()
            .filter(|c| usize::from(c.room) == room && c.room != NO_ROOM)
            .min()
            .map(|c| c.vehicle)
    }

    /// The room `vehicle` holds (its latest claim, if it won it).
    pub fn held_by(&self, vehicle: u16) -> Option<usize> {
        let c = self.latest.get(&vehicle)?;
        if c.room == NO_ROOM {
            return None;
        }
        let room = usize::from(c.room);
        (self.holder(room) == Some(vehicle)).then_some(room)
    }

    /// The live vehicles whose latest claim names `room` (the holder and its helpers).
    pub fn claimants(&self, room: usize) -> Vec<u16> {
        self.latest
            .values()
            .filter(|c| c.room != NO_ROOM && usize::from(c.room) == room)
            .map(|c| c.vehicle)
            .collect()
    }

    /// Whether `vehicle`'s latest claim names a room (held or helping).
    pub fn claimants_any(&self, vehicle: u16) -> bool {
        self.latest.get(&vehicle).is_some_and(|c| c.room != NO_ROOM)
    }

    /// For each room, whether a vehicle other than `me` holds it.
    pub fn held_by_others(&self, me: u16) -> Vec<bool> {
        (0..self.rooms)
            .map(|r| self.holder(r).is_some_and(|v| v != me))
            .collect()
    }

    /// The live vehicles that hold no room (withdrawn, never claimed, or outbid), `me` included
    /// if it is live.
    pub fn free_vehicles(&self) -> Vec<u16> {
        (0..self.vehicles)
            .filter_map(|v| u16::try_from(v).ok())
            .filter(|v| !self.lost.contains(v) && self.held_by(*v).is_none())
            .collect()
    }
}

/// Which room vehicle `me` takes, when the vehicles `free` (holding nothing, `me` among them)
/// share the rooms `open` (unsearched and unheld). `eta(vehicle, room)` is the vehicle's transit
/// distance to the room (0 for the room it is in; `INFINITY` if it cannot get there). The same
/// inputs give every vehicle the same answer, so vehicles that decide at the same tick agree
/// without talking.
///
/// - As many free vehicles as open rooms, or more: the room that is farthest from its nearest
///   free vehicle goes first, to that vehicle, and so on (a greedy bottleneck assignment: the
///   longest trip starts first, from the best place). Vehicles left over get nothing.
/// - Fewer: the nearest (vehicle, room) pairs first, each vehicle and room once (each vehicle
///   takes one room now and decides again when it is done).
///
/// Returns `None` when `me` gets no room (or is not free). Ties go to the lower room, then the
/// lower vehicle.
pub fn allocate(
    me: u16,
    free: &[u16],
    open: &[usize],
    eta: &mut dyn FnMut(u16, usize) -> f64,
) -> Option<usize> {
    if !free.contains(&me) || open.is_empty() {
        return None;
    }
    let cost: Vec<Vec<f64>> = free
        .iter()
        .map(|&v| open.iter().map(|&r| eta(v, r)).collect())
        .collect();
    let mut vehicle_done = vec![false; free.len()];
    let mut room_done = vec![false; open.len()];
    let pairs = free.len().min(open.len());
    for _ in 0..pairs {
        let pick = if free.len() >= open.len() {
            // The open room whose nearest free vehicle is farthest.
            let nearest = |ri: usize| {
                (0..free.len())
                    .filter(|&vi| !vehicle_done[vi] && cost[vi][ri].is_finite())
                    .min_by(|&a, &b| cost[a][ri].total_cmp(&cost[b][ri]).then(a.cmp(&b)))
            };
            (0..open.len())
                .filter(|&ri| !room_done[ri])
                .filter_map(|ri| nearest(ri).map(|vi| (vi, ri)))
                .max_by(|&(va, ra), &(vb, rb)| {
                    cost[va][ra]
                        .total_cmp(&cost[vb][rb])
                        .then(rb.cmp(&ra))
                        .then(vb.cmp(&va))
                })
        } else {
            (0..free.len())
                .filter(|&vi| !vehicle_done[vi])
                .flat_map(|vi| (0..open.len()).map(move |ri| (vi, ri)))
                .filter(|&(vi, ri)| !room_done[ri] && cost[vi][ri].is_finite())
                .min_by(|&(va, ra), &(vb, rb)| {
                    cost[va][ra]
                        .total_cmp(&cost[vb][rb])
                        .then(ra.cmp(&rb))
                        .then(va.cmp(&vb))
                })
        };
        let (vi, ri) = pick?;
        if free[vi] == me {
            return Some(open[ri]);
        }
        vehicle_done[vi] = true;
        room_done[ri] = true;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn claim(stamp_tick: u64, cost_dm: u32, vehicle: u16, room: u16) -> RoomClaim {
        RoomClaim {
            stamp_tick,
            cost_dm,
            vehicle,
            room,
        }
    }

    #[test]
    fn first_then_nearest_then_lowest_id_holds_in_any_order() {
        let claims = [
            claim(5, 30, 2, 1),
            claim(5, 20, 3, 1),
            claim(4, 90, 1, 1),
            claim(5, 20, 0, 2),
        ];
        let mut holders = Vec::new();
        for order in [[0, 1, 2, 3], [3, 2, 1, 0], [1, 3, 0, 2]] {
            let mut b = ClaimBoard::new(3, 4);
            for i in order {
                b.offer(claims[i]).unwrap();
            }
            holders.push((b.holder(1), b.holder(2), b.free_vehicles()));
        }
        assert_eq!(holders[0], (Some(1), Some(0), vec![2, 3]));
        assert!(holders.iter().all(|h| *h == holders[0]), "{holders:?}");
    }

    #[test]
    fn a_lost_vehicle_loses_its_room_to_the_next_claim() {
        let mut b = ClaimBoard::new(2, 3);
        b.offer(claim(1, 10, 0, 1)).unwrap();
        b.offer(claim(2, 5, 1, 1)).unwrap();
        assert_eq!(b.holder(1), Some(0));
        assert_eq!(b.held_by(1), None);
        assert!(b.lose(0));
        assert_eq!(b.holder(1), Some(1));
        assert_eq!(b.offer(claim(9, 0, 0, 0)), Ok(false), "the lost stay lost");
        assert_eq!(b.holder(0), None);
        assert_eq!(b.held_by_others(2), vec![false, true]);
    }

    #[test]
    fn newer_claims_replace_older_and_bad_claims_change_nothing() {
        let mut b = ClaimBoard::new(2, 2);
        b.offer(claim(3, 0, 0, 0)).unwrap();
        b.offer(claim(7, 40, 0, 1)).unwrap();
        assert_eq!((b.holder(0), b.holder(1)), (None, Some(0)));
        assert!(matches!(
            b.offer(claim(2, 0, 0, 0)),
            Err(ClaimError::Stale { .. })
        ));
        assert!(matches!(
            b.offer(claim(8, 0, 0, 2)),
            Err(ClaimError::NoSuchRoom { room: 2, .. })
        ));
        assert!(matches!(
            b.offer(claim(8, 0, 5, 0)),
            Err(ClaimError::NoSuchVehicle { vehicle: 5, .. })
        ));
        assert_eq!(b.held_by(0), Some(1));
        b.offer(claim(9, 0, 0, NO_ROOM)).unwrap();
        assert_eq!(b.held_by(0), None);
        assert_eq!(b.free_vehicles(), vec![0, 1]);
    }

    /// Four vehicles in room 0 of the four-room ring: the far room goes to the vehicle nearest
    /// its route, every room gets one vehicle, and each vehicle computes the same plan.
    #[test]
    fn allocation_sends_the_nearest_vehicle_on_the_longest_trip() {
        // eta[v][r]
        let eta = [
            [0.0, 6.0, 6.0, 17.0],
            [0.0, 5.5, 10.0, 17.5],
            [0.0, 9.0, 9.0, 19.0],
            [0.0, 9.5, 5.0, 15.0],
        ];
        let free = [0, 1, 2, 3];
        let open = [0, 1, 2, 3];
        let rooms: Vec<Option<usize>> = free
            .iter()
            .map(|&me| allocate(me, &free, &open, &mut |v, r| eta[usize::from(v)][r]))
            .collect();
        // r3 (15 from v3) first, then r1 (5.5 from v1), then r2 (6 from v0), then r0 to v2.
        assert_eq!(rooms, vec![Some(2), Some(1), Some(0), Some(3)]);
    }

    #[test]
    fn fewer_vehicles_than_rooms_take_the_nearest_pairs() {
        let eta = [[0.0, 6.0, 6.0, 17.0], [0.0, 5.5, 10.0, 17.5]];
        let f = |me| {
            allocate(me, &[0, 1], &[0, 1, 2, 3], &mut |v, r| {
                eta[usize::from(v)][r]
            })
        };
        assert_eq!((f(0), f(1)), (Some(0), Some(1)));
        assert_eq!(allocate(2, &[0, 1], &[0], &mut |_, _| 0.0), None);
        assert_eq!(allocate(0, &[0, 1], &[], &mut |_, _| 0.0), None);
        // More vehicles than rooms: the one left over waits.
        let g = |me| allocate(me, &[0, 1], &[3], &mut |v, r| eta[usize::from(v)][r]);
        assert_eq!((g(0), g(1)), (Some(3), None));
    }
}
