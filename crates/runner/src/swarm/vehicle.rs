//! One swarm vehicle's on-board side: map manager, global planner with its claim board, local
//! planner, low-level control and the separation filter, as one operator that takes messages
//! in and sends messages out (no I/O, no clock). The in-process swarm routes its messages with a
//! tick of delay; the launched swarm moves the same messages over Zenoh.

use std::sync::Arc;

use scoutflow_global_planner::{ClaimBoard, ClaimError, GlobalPlanner, NO_ROOM, allocate};
use scoutflow_local_planner::LocalPlanner;
use scoutflow_local_planner::separation::{Neighbour, SeparationConfig, separate};
use scoutflow_low_level_control::{LowLevelConfig, LowLevelControl};
use scoutflow_map::Vec2;
use scoutflow_map_manager::{Completed, MapManager, MergeError, Task};
use scoutflow_msg::{BodyVelocity, MapDelta, Pose2, RoomClaim};
use scoutflow_simulator::Measurement;
use scoutflow_world::{Region, World};

use crate::mission::{MissionConfig, RunnerError, local_input};
use crate::stuck::{GiveUps, StuckReason};

/// What swarm vehicles tell each other.
#[derive(Debug, Clone, PartialEq)]
pub enum SwarmMessage {
    /// Cells a vehicle explored since its last delta.
    Delta(MapDelta),
    /// A room claim (or a withdrawal, room [`NO_ROOM`]).
    Claim(RoomClaim),
    /// Where a vehicle believes it is (world frame, metres) and what it does.
    Pose {
        /// The vehicle.
        vehicle: u16,
        /// Its estimated position.
        position: Vec2,
        /// Its estimated heading, radians.
        yaw_rad: f64,
        /// Its task: 0 idle, 1 search, 2 transit.
        mode: u8,
    },
}

/// Why a received message was refused (it changed nothing).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReceiveError {
    /// A map delta with a cell the map does not have.
    #[error("map delta from vehicle {vehicle}: {error}")]
    Delta {
        /// Sender.
        vehicle: u16,
        /// Why.
        error: MergeError,
    },
    /// A claim the board refused.
    #[error(transparent)]
    Claim(#[from] ClaimError),
    /// A pose of a vehicle the swarm does not have, or not finite.
    #[error("pose of vehicle {0} refused (no such vehicle, or not a finite position)")]
    Pose(u16),
}

/// Another vehicle as this one's range sensor sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Which vehicle (range sensors here tell them apart; a real one would match it to the pose
    /// broadcasts).
    pub vehicle: u16,
    /// Its position minus ours, world frame, metres.
    pub rel: Vec2,
}

/// What one tick of a vehicle gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleStep {
    /// The command for the vehicle (after the separation filter).
    pub command: BodyVelocity,
    /// The room it finished searching this tick, if any.
    pub searched: Option<usize>,
    /// Whether its task after this tick is a search.
    pub searching: bool,
}

/// One swarm vehicle's on-board operators.
pub struct SwarmVehicle {
    id: u16,
    world: Arc<World>,
    mm: MapManager,
    gp: GlobalPlanner,
    lp: LocalPlanner,
    llc: LowLevelControl,
    board: ClaimBoard,
    separation: SeparationConfig,
    /// The room of the task in hand.
    target: Option<usize>,
    need_action: bool,
    withdrawn: bool,
    /// The task in hand helps another vehicle's room (all rooms were held).
    helping: bool,
    seq: u32,
    share_every_ticks: u64,
    /// Others' positions by their last pose broadcast (world frame, their estimate).
    known: Vec<Option<Vec2>>,
    /// Its last pose estimate (position).
    last_est: Vec2,
    static_rays: [f32; 36],
    /// The hazard rays of its last local observation (empty while hovering with no task).
    rays: Vec<f32>,
    /// Where lost vehicles' bodies stay (transits go around them), kept across rounds.
    blockers: Vec<Vec2>,
    /// The rooms it gave up, and the stall watchdog (module [`crate::stuck`]).
    give_ups: GiveUps,
    /// The room and the vehicles searching it when its share of that room was last set.
    share_key: Option<(usize, Vec<u16>)>,
}

impl SwarmVehicle {
    /// Vehicle `id` of a swarm of `vehicles`, starting at `start` (in room `start_room`) with
    /// the planners and limits of `mission`, `lp` as its local planner, a map delta every
    /// `share_every_ticks`; `starts` are every vehicle's start positions (what it knows of the
    /// others before their first broadcast).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        id: u16,
        world: Arc<World>,
        mission: &MissionConfig,
        start_room: usize,
        starts: &[Vec2],
        dist_m: Vec<Vec<f64>>,
        lp: LocalPlanner,
        share_every_ticks: u64,
    ) -> Result<Self, RunnerError> {
        let rooms = world.map().rooms.len();
        let mut mm = MapManager::new(world.clone(), mission.map_manager_config(), start_room);
        mm.share_explored();
        Ok(Self {
            id,
            gp: GlobalPlanner::new(mission.global_planner, dist_m)?,
            lp,
            llc: LowLevelControl::new(LowLevelConfig {
                limits: mission.limits,
                ..LowLevelConfig::default()
            }),
            board: ClaimBoard::new(rooms, starts.len()),
            separation: SeparationConfig::default(),
            target: None,
            need_action: true,
            withdrawn: false,
            helping: false,
            seq: 0,
            share_every_ticks: share_every_ticks.max(1),
            known: starts.iter().map(|p| Some(*p)).collect(),
            last_est: starts.get(usize::from(id)).copied().unwrap_or([0.0, 0.0]),
            static_rays: [0.0; 36],
            rays: Vec::new(),
            blockers: Vec::new(),
            give_ups: GiveUps::new(rooms),
            share_key: None,
            world,
            mm,
        })
    }

    /// The hazard rays its local planner saw at the last step, metres (SPEC.md order: body
    /// angles 0, 10, ..., 350 degrees); empty while it hovers with no task.
    pub fn last_rays(&self) -> &[f32] {
        &self.rays
    }

    /// Starts a new round of a patrol: the map is forgotten (every room unsearched again), the
    /// claims go, the vehicles lost so far stay lost and their bodies stay blockers. The caller
    /// must not deliver messages of the round before.
    pub fn new_round(&mut self) {
        let rooms = self.world.map().rooms.len();
        let room = self
            .world
            .map()
            .room_at(self.last_est)
            .unwrap_or(self.mm.global_observation().location);
        let cfg = *self.mm.config();
        self.mm = MapManager::new(self.world.clone(), cfg, room);
        self.mm.share_explored();
        for b in &self.blockers {
            self.mm.add_blocker(*b);
        }
        let n = self.known.len();
        let lost: Vec<u16> = (0..n)
            .filter_map(|v| u16::try_from(v).ok())
            .filter(|&v| self.board.is_lost(v))
            .collect();
        self.board = ClaimBoard::new(rooms, n);
        for v in lost {
            self.board.lose(v);
        }
        self.target = None;
        self.need_action = true;
        self.withdrawn = false;
        self.helping = false;
        self.give_ups.clear();
        self.share_key = None;
    }

    /// Per room, why this vehicle gave it up (`None`: it did not).
    pub fn left(&self) -> &[Option<StuckReason>] {
        self.give_ups.left()
    }

    /// Whether it has nothing it can do: no task, and it withdrew from every room.
    pub fn has_nothing_to_do(&self) -> bool {
        self.withdrawn && self.target.is_none() && matches!(self.mm.task(), Task::Idle)
    }

    /// Its id.
    pub fn id(&self) -> u16 {
        self.id
    }

    /// Its map manager (belief, task).
    pub fn map_manager(&self) -> &MapManager {
        &self.mm
    }

    /// Where it last believed it was (world frame).
    pub fn last_estimate(&self) -> Vec2 {
        self.last_est
    }

    /// Its claim board.
    pub fn board(&self) -> &ClaimBoard {
        &self.board
    }

    /// Takes a message from another vehicle.
    pub fn receive(&mut self, msg: &SwarmMessage) -> Result<(), ReceiveError> {
        match msg {
            SwarmMessage::Delta(d) => {
                self.mm
                    .merge(&d.cells)
                    .map(|_| ())
                    .map_err(|error| ReceiveError::Delta {
                        vehicle: d.vehicle,
                        error,
                    })
            }
            SwarmMessage::Claim(c) => self.board.offer(*c).map(|_| ()).map_err(Into::into),
            SwarmMessage::Pose {
                vehicle, position, ..
            } => {
                let ok = position.iter().all(|x| x.is_finite());
                match self.known.get_mut(usize::from(*vehicle)) {
                    Some(k) if ok => {
                        *k = Some(*position);
                        Ok(())
                    }
                    _ => Err(ReceiveError::Pose(*vehicle)),
                }
            }
        }
    }

    /// Vehicle `vehicle` is gone (its liveliness token disappeared): its claims go. `stalled_at`
    /// is where its body stays in the flight plane (seen in this vehicle's frame), if it does;
    /// transits are laid around it from then on.
    pub fn lose(&mut self, vehicle: u16, stalled_at: Option<Vec2>) {
        if self.board.is_lost(vehicle) {
            return;
        }
        self.board.lose(vehicle);
        if let Some(k) = self.known.get_mut(usize::from(vehicle)) {
            *k = None;
        }
        if let Some(body) = stalled_at {
            self.blockers.push(body);
        }
        if let Some(body) = stalled_at
            && self.mm.add_blocker(body)
            && let Some(r) = self.target
        {
            let pose = Pose2::new(self.last_est[0], self.last_est[1], 0.0);
            if let Err(e) = self.mm.on_global_action(r, &pose) {
                if let Ok(Some(reason)) =
                    self.give_ups
                        .on_transit_error(&self.mm, self.last_est, r, &e)
                {
                    self.give_ups.give_up(r, reason);
                }
                self.mm.cancel_task();
                self.target = None;
                self.need_action = true;
            }
        }
    }

    /// One 20 Hz tick at `tick` with this vehicle's measurement and the vehicles its range
    /// sensor sees; messages for the others go to `out`.
    pub fn step(
        &mut self,
        tick: u64,
        meas: &Measurement,
        sensed: &[Sensed],
        out: &mut Vec<SwarmMessage>,
    ) -> Result<VehicleStep, RunnerError> {
        let t = meas.time_s;
        let est = meas.pose_estimate;
        let in_est: Vec<Vec2> = sensed
            .iter()
            .map(|s| [est.x_m + s.rel[0], est.y_m + s.rel[1]])
            .collect();
        self.last_est = est.position();
        let obs = self.mm.on_pose(&est, &meas.vel, &in_est);
        self.rays.clear();
        self.rays.extend_from_slice(obs.local.hazard_rays());
        let mut searched_now = None;
        match obs.completed {
            Some(Completed::Searched(r)) => {
                searched_now = Some(r);
                self.need_action = true;
                self.target = None;
            }
            Some(Completed::Arrived(_)) => self.need_action = true,
            None => {}
        }
        if let Some((room, reason)) = self.give_ups.watch(&self.mm, &obs) {
            self.give_ups.stalled(room, reason);
            self.mm.cancel_task();
            self.target = None;
            self.need_action = true;
        }
        // Outbid for the room in hand, or the room searched by the swarm meanwhile.
        if let Some(r) = self.target {
            let outbid = !self.helping && self.board.holder(r).is_some_and(|h| h != self.id);
            let done = self.mm.global_observation().searched[r];
            if outbid || done {
                self.mm.cancel_task();
                self.target = None;
                self.need_action = true;
            }
        }
        let searched = self.mm.global_observation().searched;
        let idle = matches!(self.mm.task(), Task::Idle);
        if self.need_action || (idle && self.withdrawn && tick.is_multiple_of(IDLE_RETRY_TICKS)) {
            self.decide(tick, &est, &searched, out)?;
        }
        self.update_share();
        if tick.is_multiple_of(2) {
            let sp = self.lp.step(&local_input(&obs.local))?;
            self.llc.on_setpoint(t, sp);
        }
        let my_rank = self.rank(self.id);
        let neighbours: Vec<Neighbour> = sensed
            .iter()
            .map(|s| Neighbour {
                rel: s.rel,
                outranks_me: self.rank(s.vehicle) < my_rank,
            })
            .collect();
        let ray_max = self.world.config().transit_ray_max_m;
        self.world
            .hazard_rays(&est, &[], ray_max, &mut self.static_rays);
        let command = separate(
            &self.separation,
            est.yaw_rad,
            self.llc.command(t).setpoint,
            &neighbours,
            &self.static_rays,
        );
        out.push(SwarmMessage::Pose {
            vehicle: self.id,
            position: est.position(),
            yaw_rad: est.yaw_rad,
            mode: self.mm.task().mode(),
        });
        if tick.is_multiple_of(self.share_every_ticks) {
            let delta = MapDelta {
                vehicle: self.id,
                seq: self.seq,
                cells: self.mm.take_fresh(),
            };
            self.seq = self.seq.wrapping_add(1);
            out.push(SwarmMessage::Delta(delta));
        }
        Ok(VehicleStep {
            command,
            searched: searched_now,
            searching: matches!(self.mm.task(), Task::Search { .. }),
        })
    }

    /// Its share of the room it searches: when other vehicles claim the same room, the room's
    /// unexplored cells are cut across its longer side into as many parts of equal cell count as
    /// there are vehicles on it, in the order of their positions along that side, and it takes
    /// its own part (set again whenever the vehicles on the room change). Once its part is
    /// explored it searches what is left of the whole room.
    fn update_share(&mut self) {
        let Task::Search { room } = *self.mm.task() else {
            if self.mm.region().is_some() {
                self.mm.set_region(None);
            }
            self.share_key = None;
            return;
        };
        let mut on_it = self.board.claimants(room);
        if !on_it.contains(&self.id) {
            on_it.push(self.id);
        }
        on_it.sort_unstable();
        if on_it.len() < 2 {
            self.mm.set_region(None);
            self.share_key = None;
            return;
        }
        let key = (room, on_it);
        if self.share_key.as_ref() == Some(&key) {
            if let Some((r, region)) = self.mm.region()
                && self.mm.belief().unexplored_in(r, &region) == 0
            {
                self.mm.set_region(None);
            }
            return;
        }
        let region = self.share_of(room, &key.1);
        self.mm.set_region(region.map(|g| (room, g)));
        self.share_key = Some(key);
    }

    /// Its part of room `room` when the vehicles `on_it` (ids, itself among them) search it.
    fn share_of(&self, room: usize, on_it: &[u16]) -> Option<Region> {
        let rect = self.world.map().rooms.get(room)?;
        let axis = usize::from(rect.max[1] - rect.min[1] > rect.max[0] - rect.min[0]);
        let mut along: Vec<f64> = self
            .mm
            .belief()
            .unexplored_centres(room)
            .iter()
            .map(|c| c[axis])
            .collect();
        if along.is_empty() {
            return None;
        }
        along.sort_by(f64::total_cmp);
        // The vehicles in order along the axis (their last known positions; ties and unknown
        // positions by id).
        let at = |v: u16| {
            if v == self.id {
                Some(self.last_est[axis])
            } else {
                self.known
                    .get(usize::from(v))
                    .copied()
                    .flatten()
                    .map(|p| p[axis])
            }
        };
        let mut order: Vec<(f64, u16)> = on_it
            .iter()
            .map(|&v| (at(v).unwrap_or(f64::INFINITY), v))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let k = order.len();
        let j = order.iter().position(|&(_, v)| v == self.id)?;
        // Cut i lies just below the first cell of part i (cells sit on a 0.5 m grid).
        let cut = |i: usize| along[(i * along.len() / k).min(along.len() - 1)] - 0.01;
        let (mut lo, mut hi) = (rect.min, rect.max);
        if j > 0 {
            lo[axis] = cut(j);
        }
        if j + 1 < k {
            hi[axis] = cut(j + 1);
        }
        Some(Region { lo, hi })
    }

    /// Who makes way for whom, as vehicle `s` sees vehicle `v`: lower ranks first. A vehicle with
    /// a room in hand (0) before a helper (1) before one with nothing to do (2); a lost vehicle
    /// cannot move, so everyone makes way for it (-1); then the lower id.
    fn rank(&self, v: u16) -> (i8, u16) {
        let s = self;
        let class = if s.board.is_lost(v) {
            -1
        } else if v == s.id {
            match (s.target, s.helping) {
                (Some(_), false) => 0,
                (Some(_), true) => 1,
                (None, _) => 2,
            }
        } else if s.board.held_by(v).is_some() {
            0
        } else if s.board.claimants_any(v) {
            1
        } else {
            2
        };
        (class, v)
    }

    /// A vehicle's next macro action: a free room by [`allocate`] (or its own global planner when it
    /// is the only free vehicle), else help with the held room with the most work left, else
    /// withdraw and wait.
    fn decide(
        &mut self,
        tick: u64,
        est: &Pose2,
        searched: &[bool],
        out: &mut Vec<SwarmMessage>,
    ) -> Result<(), RunnerError> {
        let world = self.world.clone();
        let world = world.as_ref();
        let s = self;
        let rooms = searched.len();
        let location = s.mm.global_observation().location;
        s.give_ups
            .check_reach(world, est.position(), location, searched);
        let others = s.board.held_by_others(s.id);
        let unheld: Vec<bool> = (0..rooms).map(|r| !searched[r] && !others[r]).collect();
        s.give_ups.retry_when_nothing_else(&unheld);
        // Given up, or set aside after a stall.
        let barred: Vec<bool> = (0..rooms).map(|r| !s.give_ups.may_take(r)).collect();
        let open: Vec<usize> = (0..rooms)
            .filter(|&r| !searched[r] && !others[r] && !barred[r])
            .collect();
        let me = s.id;
        let mut helping = false;
        let held = s.board.held_by(me).filter(|&r| !searched[r] && !barred[r]);
        let free_pick = if let Some(r) = held {
            // Its own room (it arrived there, or its transit was laid again): keep it.
            Some(r)
        } else if open.is_empty() {
            None
        } else {
            let free = s.board.free_vehicles();
            if free.len() <= 1 {
                let mut obs = s.mm.global_observation();
                for (r, b) in obs.searched.iter_mut().enumerate() {
                    *b = *b || others[r];
                }
                s.give_ups.mask(&mut obs);
                s.gp.decide(&obs)?
            } else {
                let known = &s.known;
                let mut eta = |v: u16, r: usize| {
                    let pos = if v == me {
                        Some(est.position())
                    } else {
                        known.get(usize::from(v)).copied().flatten()
                    };
                    pos.map_or(f64::INFINITY, |p| eta_m(world, p, r))
                };
                allocate(me, &free, &open, &mut eta)
            }
        };
        let choice = if free_pick.is_some() {
            free_pick
        } else {
            // No free room to take: help where the most work is left per vehicle on it.
            let thr = s.mm.config().search_threshold;
            let belief = s.mm.belief();
            let mut best: Option<(f64, usize)> = None;
            for r in (0..rooms).filter(|&r| !searched[r] && others[r] && !barred[r]) {
                let need = (thr * world.explorable_count(r) as f64).ceil();
                let rem = need - belief.explored_count(r) as f64;
                let on_it = s.board.claimants(r).iter().filter(|&&v| v != me).count();
                let eta = eta_m(world, est.position(), r);
                let value = (rem - CELLS_PER_TRANSIT_M * eta) / (on_it.max(1) as f64);
                if value >= MIN_HELP_CELLS && best.is_none_or(|(b, _)| value > b) {
                    best = Some((value, r));
                }
            }
            helping = best.is_some();
            best.map(|(_, r)| r)
        };
        match choice {
            Some(r) => match s.mm.on_global_action(r, est) {
                Ok(()) => {
                    // Its own room keeps its claim (a new stamp would lose its place).
                    if held != Some(r) {
                        let cost_m = if s.mm.global_observation().location == r {
                            0.0
                        } else {
                            eta_m(world, est.position(), r).min(1e6)
                        };
                        let claim = RoomClaim {
                            stamp_tick: tick,
                            cost_dm: (cost_m * 10.0).round().clamp(0.0, 4e9) as u32,
                            vehicle: me,
                            room: u16::try_from(r).unwrap_or(NO_ROOM),
                        };
                        let _ = s.board.offer(claim);
                        out.push(SwarmMessage::Claim(claim));
                    }
                    s.target = Some(r);
                    s.need_action = false;
                    s.withdrawn = false;
                    s.helping = helping;
                    s.give_ups.on_action_taken();
                }
                Err(e) => {
                    // Given up at once (asked again next tick, without it), or tried again
                    // next tick.
                    if let Some(reason) = s
                        .give_ups
                        .on_transit_error(&s.mm, est.position(), r, &e)
                        .map_err(RunnerError::Transit)?
                    {
                        s.give_ups.give_up(r, reason);
                    }
                    s.need_action = true;
                }
            },
            None => {
                if !s.withdrawn {
                    let claim = RoomClaim {
                        stamp_tick: tick,
                        cost_dm: 0,
                        vehicle: me,
                        room: NO_ROOM,
                    };
                    let _ = s.board.offer(claim);
                    out.push(SwarmMessage::Claim(claim));
                    s.withdrawn = true;
                }
                s.helping = false;
                s.need_action = false;
            }
        }
        Ok(())
    }
}

/// Ticks between two decisions of a vehicle that has nothing to do (0.5 s).
const IDLE_RETRY_TICKS: u64 = 10;

/// Cells a searching vehicle explores per metre another vehicle flies to join it (about 5.7
/// cells/s at v_diag with a 1 m view radius, over 0.71 m/s).
const CELLS_PER_TRANSIT_M: f64 = 8.0;

/// The least share of a room's remaining work (cells) worth flying over to help with: the
/// remaining cells less what the vehicles on it explore while the helper flies there, per
/// vehicle on it (each then searches its own part: `update_share`). A lower bar (5 cells, the
/// share split with the helper too) sent more helpers and gained 2.5 % in time on the held-out
/// buildings, but with 8 vehicles the crowding brought 2 wall contacts in the 700 runs of
/// `eval swarm` (none before); it was dropped.
const MIN_HELP_CELLS: f64 = 30.0;

/// The transit distance from `p` to room `r`: 0 inside it, `INFINITY` with no path.
fn eta_m(world: &World, p: Vec2, r: usize) -> f64 {
    if world.map().room_at(p) == Some(r) {
        return 0.0;
    }
    world
        .transit_route(p, r)
        .map_or(f64::INFINITY, |route| route.length_m)
}
