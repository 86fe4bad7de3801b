//! Why a room was left unsearched (issue 18, "no silent stall").
//!
//! A mission that cannot reach or finish a room gives that room up at once, by name and with a
//! [`StuckReason`]; every global planner then plans over the rooms that are left (the room is
//! shown to it as done), and when nothing it can still do is left the mission ends as
//! `partial`, naming each room left and why. No mission waits for its time limit when no
//! progress is possible:
//!
//! - rooms that no path with the vehicle's clearance reaches are known before the first move
//!   (checked from the start pose) and given up at once;
//! - a transit that cannot be laid in flight (a lost vehicle's body in a door) gives its room up
//!   on the spot;
//! - a search that gains no cell, or a transit that comes no nearer, for [`STALL_S`] sets its
//!   room aside while other rooms are open, and is tried again once nothing else is left (a
//!   learned policy that dithers in one place often does well from a fresh start); a room that
//!   stalls [`MAX_STALLS`] times is given up (the local planner is stuck: a policy hovering, a
//!   vehicle pinned in a corner);
//! - a global planner that chooses nothing while rooms are open gives those rooms up;
//! - a swarm whose every vehicle is lost, or whose every flying vehicle has nothing it can do,
//!   ends there.

use scoutflow_map::Vec2;
use scoutflow_map_manager::{MapManager, MapManagerError, MapManagerOutput, Task};
use scoutflow_msg::GlobalObservation;
use scoutflow_world::{TransitError, World};
use serde::Serialize;

/// Simulated seconds without progress (no belief cell gained in a search, no transit cell
/// consumed in a transit) after which a task's room is given up. The slowest honest stretch
/// seen is a search crossing its own explored cells to reach a far sector: about 14 s across a
/// 10 m room at the scripted planner's speed; twice that, and then some, is never honest.
pub const STALL_S: f64 = 30.0;

/// Ticks of the map side in [`STALL_S`] (20 Hz, SPEC.md).
pub const STALL_TICKS: u32 = 600;

/// Stalls of one room's task after which the room is given up: the first sets it aside until
/// nothing else is left, the second ends its chances.
pub const MAX_STALLS: u8 = 2;

/// Why a room was given up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum StuckReason {
    /// No path with the vehicle's clearance reaches the room from where it is (a door too
    /// narrow for the vehicle: a map accepted with `--allow-unreachable`).
    NoPath {
        /// Clearance kept by transit paths (body radius plus transit margin), metres.
        clearance_m: f64,
    },
    /// The map has a path, but the bodies of lost vehicles block every way to the room.
    Blocked {
        /// Clearance kept by transit paths, metres.
        clearance_m: f64,
    },
    /// The room's search gained no believed cell for [`STALL_S`], [`MAX_STALLS`] times.
    SearchStalled,
    /// The transit to the room consumed no transit cell for [`STALL_S`], [`MAX_STALLS`] times.
    TransitStalled,
    /// No transit could start from where the vehicle is (inside a hazard's clearance), again
    /// and again.
    NoStart,
    /// The global planner chose no room while this one was open.
    PlannerGaveUp,
    /// No vehicle is left that can fly (every vehicle lost or collided).
    NoVehicle,
}

impl StuckReason {
    /// The reason's code on the wire (`MapStatusSample::left`); 0 means none.
    pub fn code(&self) -> u8 {
        match self {
            StuckReason::NoPath { .. } => 1,
            StuckReason::Blocked { .. } => 2,
            StuckReason::SearchStalled => 3,
            StuckReason::TransitStalled => 4,
            StuckReason::NoStart => 5,
            StuckReason::PlannerGaveUp => 6,
            StuckReason::NoVehicle => 7,
        }
    }

    /// The reason of a wire code (`clearance_m` from the world's configuration, which both
    /// ends of the wire hold); `None` for 0 and for codes it does not know.
    pub fn from_code(code: u8, clearance_m: f64) -> Option<Self> {
        Some(match code {
            1 => StuckReason::NoPath { clearance_m },
            2 => StuckReason::Blocked { clearance_m },
            3 => StuckReason::SearchStalled,
            4 => StuckReason::TransitStalled,
            5 => StuckReason::NoStart,
            6 => StuckReason::PlannerGaveUp,
            7 => StuckReason::NoVehicle,
            _ => return None,
        })
    }

    /// The largest code.
    pub const MAX_CODE: u8 = 7;
}

impl std::fmt::Display for StuckReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StuckReason::NoPath { clearance_m } => {
                write!(f, "no path with {clearance_m:.2} m clearance reaches it")
            }
            StuckReason::Blocked { clearance_m } => write!(
                f,
                "a lost vehicle's body blocks every way to it with {clearance_m:.2} m clearance"
            ),
            StuckReason::SearchStalled => write!(
                f,
                "its search gained no cell in {STALL_S:.0} s, {MAX_STALLS} times"
            ),
            StuckReason::TransitStalled => write!(
                f,
                "the transit to it came no nearer in {STALL_S:.0} s, {MAX_STALLS} times"
            ),
            StuckReason::NoStart => write!(f, "no transit could start from where the vehicle is"),
            StuckReason::PlannerGaveUp => {
                write!(f, "the global planner chose no room while it was open")
            }
            StuckReason::NoVehicle => write!(f, "no vehicle is left that can fly"),
        }
    }
}

/// A room a mission left unsearched, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoomLeft {
    /// Room id from the map.
    pub id: String,
    /// Room index.
    pub index: usize,
    /// When it was given up, simulated seconds.
    pub at_s: f64,
    /// Why.
    pub reason: StuckReason,
    /// Why, in words.
    pub why: String,
}

impl RoomLeft {
    /// Room `index` (id `id`) given up at `at_s` for `reason`.
    pub fn new(id: &str, index: usize, at_s: f64, reason: StuckReason) -> Self {
        Self {
            id: id.to_string(),
            index,
            at_s,
            reason,
            why: reason.to_string(),
        }
    }
}

/// The rooms left, for a summary line: `r4 (no path with 0.40 m clearance reaches it), r5 (...)`.
pub fn describe_left(left: &[RoomLeft]) -> String {
    left.iter()
        .map(|l| format!("{} ({})", l.id, l.why))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Transit attempts that may fail in a row (no transit can start from where the vehicle is)
/// before their room is given up: 10 s.
pub const MAX_TRANSIT_FAILURES: u32 = 200;

/// One vehicle's record of the rooms it gave up, and the watchdog that gives a stalled task's
/// room up: the part of "no silent stall" that the lone mission ([`crate::parts::MapSide`]) and
/// a swarm vehicle ([`crate::SwarmVehicle`]) share.
#[derive(Debug, Clone)]
pub struct GiveUps {
    left: Vec<Option<StuckReason>>,
    /// Rooms set aside after a stall, until nothing else is left.
    deferred: Vec<bool>,
    /// Stalls per room.
    stalls: Vec<u8>,
    reach_checked: bool,
    transit_failures: u32,
    /// Ticks of the task in hand without progress.
    stall_ticks: u32,
    /// The task the watchdog watches: (mode, room).
    watched: (u8, usize),
    /// The fewest transit cells left so far in the watched transit.
    best_remaining: usize,
}

impl GiveUps {
    /// Nothing given up, on a map of `rooms` rooms.
    pub fn new(rooms: usize) -> Self {
        Self {
            left: vec![None; rooms],
            deferred: vec![false; rooms],
            stalls: vec![0; rooms],
            reach_checked: false,
            transit_failures: 0,
            stall_ticks: 0,
            watched: (0, usize::MAX),
            best_remaining: usize::MAX,
        }
    }

    /// Per room, why it was given up (`None`: it was not).
    pub fn left(&self) -> &[Option<StuckReason>] {
        &self.left
    }

    /// Whether room `r` was given up.
    pub fn is_left(&self, r: usize) -> bool {
        self.left.get(r).is_some_and(Option::is_some)
    }

    /// Gives room `r` up for `reason` (the first reason stays); `true` if it was not yet.
    pub fn give_up(&mut self, r: usize, reason: StuckReason) -> bool {
        match self.left.get_mut(r) {
            Some(slot @ None) => {
                *slot = Some(reason);
                true
            }
            _ => false,
        }
    }

    /// Forgets every room given up (a patrol's new round); the reach check is made again.
    pub fn clear(&mut self) {
        self.left.fill(None);
        self.deferred.fill(false);
        self.stalls.fill(0);
        self.reach_checked = false;
        self.forget_task();
    }

    /// What a global planner is shown: `obs` with every room given up or set aside marked
    /// done, so that every planner (exact, greedy, learned) plans over the rooms it can still do.
    pub fn mask(&self, obs: &mut GlobalObservation) {
        for (r, s) in obs.searched.iter_mut().enumerate() {
            *s = *s || !self.may_take(r);
        }
    }

    /// Whether room `r` may be taken now: neither given up nor set aside.
    pub fn may_take(&self, r: usize) -> bool {
        !self.is_left(r) && !self.deferred.get(r).copied().unwrap_or(false)
    }

    /// A task on room `r` stalled (`reason`, from [`GiveUps::watch`]): the room is set aside
    /// until nothing else is left, or given up at its [`MAX_STALLS`]th stall. Returns whether it
    /// was given up.
    pub fn stalled(&mut self, r: usize, reason: StuckReason) -> bool {
        let Some(n) = self.stalls.get_mut(r) else {
            return false;
        };
        *n = n.saturating_add(1);
        if *n >= MAX_STALLS {
            self.give_up(r, reason)
        } else {
            if let Some(d) = self.deferred.get_mut(r) {
                *d = true;
            }
            false
        }
    }

    /// Takes back the rooms set aside, when no room with `open[r]` true is left that may be
    /// taken (`open`: unsearched and, in a swarm, not held by another vehicle). Returns whether
    /// any was taken back.
    pub fn retry_when_nothing_else(&mut self, open: &[bool]) -> bool {
        let anything = (0..open.len()).any(|r| open[r] && self.may_take(r));
        let deferred = (0..open.len()).any(|r| open[r] && self.deferred[r] && !self.is_left(r));
        if anything || !deferred {
            return false;
        }
        self.deferred.fill(false);
        true
    }

    /// Once (until it succeeds): gives up every unsearched room that no path with the
    /// vehicle's clearance reaches from `from` (the vehicle's position). A start inside a
    /// hazard's clearance is checked again on a later call.
    pub fn check_reach(&mut self, world: &World, from: Vec2, location: usize, searched: &[bool]) {
        if self.reach_checked {
            return;
        }
        let clearance_m = world.config().transit_clearance_m();
        let mut unreachable = Vec::new();
        for r in (0..self.left.len()).filter(|&r| r != location && !searched[r]) {
            match world.transit_reaches(from, r) {
                Ok(true) => {}
                Ok(false) => unreachable.push(r),
                Err(_) => return,
            }
        }
        for r in unreachable {
            self.give_up(r, StuckReason::NoPath { clearance_m });
        }
        self.reach_checked = true;
    }

    /// A transit to room `r` could not be laid (`e`): the reason to give `r` up now, or `None`
    /// to try again on the next tick (no transit can start from here, for now). `Err` when the
    /// room does not exist (a planner's bug, not a stall).
    pub fn on_transit_error(
        &mut self,
        mm: &MapManager,
        from: Vec2,
        r: usize,
        e: &MapManagerError,
    ) -> Result<Option<StuckReason>, String> {
        match e {
            MapManagerError::Transit(TransitError::Unreachable { clearance_m, .. }) => {
                let clearance_m = *clearance_m;
                let blocked = !mm.blockers().is_empty()
                    && mm.world().transit_reaches(from, r).unwrap_or(false);
                Ok(Some(if blocked {
                    StuckReason::Blocked { clearance_m }
                } else {
                    StuckReason::NoPath { clearance_m }
                }))
            }
            MapManagerError::Transit(TransitError::StartNotFree(..)) => {
                self.transit_failures += 1;
                if self.transit_failures > MAX_TRANSIT_FAILURES {
                    self.transit_failures = 0;
                    Ok(Some(StuckReason::NoStart))
                } else {
                    Ok(None)
                }
            }
            other => Err(other.to_string()),
        }
    }

    /// A macro action was taken: the watchdog watches the new task from now.
    pub fn on_action_taken(&mut self) {
        self.transit_failures = 0;
        self.forget_task();
    }

    fn forget_task(&mut self) {
        self.stall_ticks = 0;
        self.watched = (0, usize::MAX);
        self.best_remaining = usize::MAX;
    }

    /// The watchdog, once a tick after the map manager's tick `out`: the room of the task in
    /// hand and why, when that task made no progress (no believed cell gained in a search, no
    /// transit cell consumed in a transit) for [`STALL_TICKS`]. The caller gives the room up
    /// and drops the task.
    pub fn watch(
        &mut self,
        mm: &MapManager,
        out: &MapManagerOutput,
    ) -> Option<(usize, StuckReason)> {
        let (mode, room, remaining) = match mm.task() {
            Task::Idle => {
                self.forget_task();
                return None;
            }
            Task::Search { room } => (1, *room, 0),
            Task::Transit { cells } => (2, cells.target_room(), cells.remaining()),
        };
        if self.watched != (mode, room) {
            self.forget_task();
            self.watched = (mode, room);
        }
        let progress = out.newly_explored > 0
            || out.completed.is_some()
            || (mode == 2 && remaining < self.best_remaining);
        if mode == 2 {
            self.best_remaining = self.best_remaining.min(remaining);
        }
        if progress {
            self.stall_ticks = 0;
            return None;
        }
        self.stall_ticks += 1;
        if self.stall_ticks < STALL_TICKS {
            return None;
        }
        self.forget_task();
        Some((
            room,
            if mode == 1 {
                StuckReason::SearchStalled
            } else {
                StuckReason::TransitStalled
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_and_unknown_codes_are_none() {
        for code in 1..=StuckReason::MAX_CODE {
            let r = StuckReason::from_code(code, 0.4).unwrap();
            assert_eq!(r.code(), code);
            assert!(!r.to_string().is_empty());
        }
        assert_eq!(StuckReason::from_code(0, 0.4), None);
        assert_eq!(StuckReason::from_code(StuckReason::MAX_CODE + 1, 0.4), None);
        assert_eq!(
            StuckReason::NoPath { clearance_m: 0.4 }.to_string(),
            "no path with 0.40 m clearance reaches it"
        );
        assert_eq!(STALL_TICKS as f64, STALL_S * 20.0);
    }
}
