//! The ground-station operator: follows a mission from the network, as a plain state machine.
//!
//! It is fed what a ground station hears over Zenoh: vehicles appearing and disappearing
//! (liveliness tokens), their status (pose, mode, per-room progress) and the mission state
//! answered by a query; it answers with [`Report`]s for a person to read. No I/O, no clock: the
//! process around it (`scoutflow ground-station`, `scoutflow-launch`) does the listening and
//! printing. The swarm issue grows this into the web ground station; the state kept here (one
//! entry per vehicle, merged room progress) is what that page shows.

use std::collections::BTreeMap;

use scoutflow_transport::{MissionState, Presence, VehicleMode, VehicleStatus};

/// Something a person watching the mission should read.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// A vehicle appeared on the network.
    Joined(u32),
    /// A vehicle disappeared (its process ended or its link broke).
    Left(u32),
    /// A room reached the search threshold, as seen by this vehicle.
    RoomSearched {
        /// Vehicle id.
        vehicle: u32,
        /// Room index.
        room: u32,
        /// Mission time, seconds.
        time_s: f64,
    },
    /// A vehicle's mode changed.
    Mode {
        /// Vehicle id.
        vehicle: u32,
        /// The new mode.
        mode: VehicleMode,
        /// Mission time, seconds.
        time_s: f64,
    },
    /// Periodic progress: one line per vehicle.
    Progress(String),
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Report::Joined(v) => write!(f, "uav{v} joined"),
            Report::Left(v) => write!(f, "uav{v} left"),
            Report::RoomSearched {
                vehicle,
                room,
                time_s,
            } => write!(f, "t={time_s:7.1} s  uav{vehicle}: room {room} searched"),
            Report::Mode {
                vehicle,
                mode,
                time_s,
            } => write!(f, "t={time_s:7.1} s  uav{vehicle}: {}", mode_name(*mode)),
            Report::Progress(line) => f.write_str(line),
        }
    }
}

fn mode_name(mode: VehicleMode) -> &'static str {
    match mode {
        VehicleMode::Idle => "idle",
        VehicleMode::Searching => "searching",
        VehicleMode::Transit => "in transit",
        VehicleMode::Done => "done",
        VehicleMode::Collided => "COLLIDED",
        VehicleMode::Waiting => "waiting for start",
        VehicleMode::Aborted => "aborted (hovering)",
    }
}

/// What the ground station knows of one vehicle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VehicleView {
    /// Whether its liveliness token is present.
    pub alive: bool,
    /// Its latest status, if any came.
    pub status: Option<VehicleStatus>,
    /// Times it joined.
    pub joins: u32,
}

/// The ground-station state machine.
#[derive(Debug, Clone)]
pub struct GroundStation {
    vehicles: BTreeMap<u32, VehicleView>,
    state: Option<MissionState>,
    print_every_s: f64,
    next_print_s: f64,
}

impl GroundStation {
    /// A ground station that reports progress every `print_every_s` of mission time.
    pub fn new(print_every_s: f64) -> Self {
        Self {
            vehicles: BTreeMap::new(),
            state: None,
            print_every_s: print_every_s.max(1e-3),
            next_print_s: 0.0,
        }
    }

    /// The vehicles seen so far.
    pub fn vehicles(&self) -> &BTreeMap<u32, VehicleView> {
        &self.vehicles
    }

    /// The last mission state answered.
    pub fn mission_state(&self) -> Option<&MissionState> {
        self.state.as_ref()
    }

    /// A vehicle came or went.
    pub fn on_presence(&mut self, p: Presence) -> Vec<Report> {
        let v = self.vehicles.entry(p.vehicle_id).or_default();
        if v.alive == p.alive {
            return Vec::new();
        }
        v.alive = p.alive;
        if p.alive {
            v.joins += 1;
            vec![Report::Joined(p.vehicle_id)]
        } else {
            vec![Report::Left(p.vehicle_id)]
        }
    }

    /// The mission state from a query (on joining, or after a vehicle came back).
    pub fn on_state(&mut self, state: MissionState) {
        self.state = Some(state);
    }

    /// A vehicle's status.
    pub fn on_status(&mut self, s: VehicleStatus) -> Vec<Report> {
        let mut out = Vec::new();
        let v = self.vehicles.entry(s.vehicle_id).or_default();
        let previous = v.status.take();
        if previous.as_ref().map(|p| p.mode) != Some(s.mode) {
            out.push(Report::Mode {
                vehicle: s.vehicle_id,
                mode: s.mode,
                time_s: s.time_s,
            });
        }
        for room in &s.rooms {
            let was = previous
                .as_ref()
                .is_some_and(|p| p.rooms.iter().any(|r| r.room == room.room && r.searched));
            if room.searched && !was {
                out.push(Report::RoomSearched {
                    vehicle: s.vehicle_id,
                    room: room.room,
                    time_s: s.time_s,
                });
            }
        }
        let t = s.time_s;
        v.status = Some(s);
        if t >= self.next_print_s || out.iter().any(|r| matches!(r, Report::Mode { .. })) {
            self.next_print_s =
                (t / self.print_every_s).floor() * self.print_every_s + self.print_every_s;
            out.push(Report::Progress(self.progress_line()));
        }
        out
    }

    /// One line per vehicle: time, mode, and every room's progress (`*` marks searched rooms).
    pub fn progress_line(&self) -> String {
        let lines: Vec<String> = self
            .vehicles
            .iter()
            .filter_map(|(id, v)| {
                let s = v.status.as_ref()?;
                let rooms: Vec<String> = s
                    .rooms
                    .iter()
                    .map(|r| {
                        let pct = if r.total_m2 > 0.0 {
                            100.0 * r.explored_m2 / r.total_m2
                        } else {
                            100.0
                        };
                        format!(
                            "room {} {:5.1}%{}",
                            r.room,
                            pct,
                            if r.searched { "*" } else { " " }
                        )
                    })
                    .collect();
                Some(format!(
                    "t={:7.1} s  uav{id} {:<10} | {}",
                    s.time_s,
                    mode_name(s.mode),
                    rooms.join(" | ")
                ))
            })
            .collect();
        lines.join("\n")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoutflow_transport::RoomProgress;

    fn status(t: f64, mode: VehicleMode, searched: bool) -> VehicleStatus {
        VehicleStatus {
            vehicle_id: 0,
            time_s: t,
            pose: Default::default(),
            mode,
            room: Some(0),
            rooms: vec![RoomProgress {
                room: 0,
                explored_m2: 12.5,
                total_m2: 25.0,
                searched,
            }],
            rays_m: Vec::new(),
        }
    }

    #[test]
    fn joins_and_leaves_are_reported_once_each() {
        let mut gs = GroundStation::new(10.0);
        let up = Presence {
            vehicle_id: 3,
            alive: true,
        };
        assert_eq!(gs.on_presence(up), vec![Report::Joined(3)]);
        assert!(gs.on_presence(up).is_empty());
        let down = Presence {
            vehicle_id: 3,
            alive: false,
        };
        assert_eq!(gs.on_presence(down), vec![Report::Left(3)]);
        assert_eq!(gs.on_presence(up), vec![Report::Joined(3)]);
        assert_eq!(gs.vehicles()[&3].joins, 2);
    }

    #[test]
    fn a_room_searched_is_reported_when_it_flips_and_progress_is_periodic() {
        let mut gs = GroundStation::new(10.0);
        let first = gs.on_status(status(0.0, VehicleMode::Searching, false));
        assert!(matches!(first[0], Report::Mode { .. }));
        assert!(matches!(first.last(), Some(Report::Progress(_))));
        // Same mode, before the next print time: nothing to say.
        assert!(
            gs.on_status(status(5.0, VehicleMode::Searching, false))
                .is_empty()
        );
        let flip = gs.on_status(status(6.0, VehicleMode::Searching, true));
        assert_eq!(
            flip,
            vec![Report::RoomSearched {
                vehicle: 0,
                room: 0,
                time_s: 6.0
            }]
        );
        let later = gs.on_status(status(10.5, VehicleMode::Searching, true));
        assert_eq!(later.len(), 1);
        let Report::Progress(line) = &later[0] else {
            panic!("{later:?}")
        };
        assert!(line.contains("room 0  50.0%*"), "{line}");
    }
}
