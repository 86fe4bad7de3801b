//! The ground-station process: joins the mission's Zenoh network from anywhere and follows it.
//!
//! It watches the vehicles' liveliness tokens (a vehicle that comes or goes is reported), asks
//! the mission-state queryable for the state when it joins or a vehicle comes back, and prints
//! the per-room progress that the vehicles' map managers publish. The state machine is the
//! `scoutflow-ground-station` operator; this is its I/O.

use std::time::{Duration, Instant};

use scoutflow_ground_station::GroundStation;
use scoutflow_transport::{
    DropCounter, MissionCommand, MissionKeys, MissionOrder, MissionState, VehicleStatus,
    VehicleWatcher, WirePublisher, WireSubscriber, ZenohOptions, query_state,
};

use crate::Shutdown;
use crate::ground_map::GroundMap;
use crate::http_status::StatusServer;

#[derive(serde::Serialize)]
struct StatusJson<'a> {
    mission: &'a str,
    vehicles: Vec<VehicleJson<'a>>,
    merged_cells: Option<usize>,
    refused: Option<u64>,
    /// Per room, the merged map's explored bitset as hex (bit `i % 8` of byte `i / 8` is cell
    /// `i`, as in `SwarmMap`).
    explored: Option<Vec<String>>,
    /// Per room, the merged map's progress.
    rooms: Option<Vec<RoomJson>>,
    /// The last mission order sent, if any.
    last_order: Option<String>,
}

#[derive(serde::Serialize)]
struct VehicleJson<'a> {
    id: u32,
    alive: bool,
    joins: u32,
    /// Wall seconds since its last status arrived (link health); null before the first.
    heard_s: Option<f64>,
    status: Option<&'a VehicleStatus>,
}

#[derive(serde::Serialize)]
struct RoomJson {
    room: usize,
    explored: usize,
    explorable: usize,
    searched: bool,
}

/// What the station knows besides the operator's state: when each vehicle was last heard, the
/// world of a swarm map, the last order.
struct Extras<'a> {
    heard: &'a std::collections::BTreeMap<u32, Instant>,
    world: Option<&'a scoutflow_world::World>,
    last_order: Option<MissionOrder>,
}

/// The station's view as the JSON of `GET /status`.
fn status_json(
    mission: &str,
    gs: &GroundStation,
    map: Option<&GroundMap>,
    extras: &Extras<'_>,
) -> String {
    let merged = map.map(|m| m.map());
    let doc = StatusJson {
        mission,
        vehicles: gs
            .vehicles()
            .iter()
            .map(|(&id, v)| VehicleJson {
                id,
                alive: v.alive,
                joins: v.joins,
                heard_s: extras.heard.get(&id).map(|t| t.elapsed().as_secs_f64()),
                status: v.status.as_ref(),
            })
            .collect(),
        merged_cells: merged.map(|m| m.count()),
        refused: map.map(|m| m.rejections().total()),
        explored: merged.map(|m| {
            m.explored
                .iter()
                .map(|bits| bits.iter().map(|b| format!("{b:02x}")).collect())
                .collect()
        }),
        rooms: merged.zip(extras.world).map(|(m, w)| {
            (0..m.rooms())
                .map(|r| RoomJson {
                    room: r,
                    explored: m.room_count(r),
                    explorable: w.explorable_count(r),
                    // Searched in the merged map, or by the word of a live vehicle (each
                    // applies the search threshold to its own belief).
                    searched: m.rooms_searched.get(r).copied().unwrap_or(false)
                        || gs.vehicles().values().any(|v| {
                            v.alive
                                && v.status.as_ref().is_some_and(|s| {
                                    s.rooms.iter().any(|p| p.room as usize == r && p.searched)
                                })
                        }),
                })
                .collect()
        }),
        last_order: extras.last_order.map(|o| format!("{o:?}").to_lowercase()),
    };
    serde_json::to_string(&doc).unwrap_or_else(|_| "{}".to_string())
}

#[derive(serde::Serialize)]
struct MapJson<'a> {
    name: &'a str,
    cell_m: f64,
    body_m: f64,
    /// min x, min y, max x, max y over the rooms, metres.
    bounds: [f64; 4],
    /// Each wall as x1, y1, x2, y2.
    walls: Vec<[f64; 4]>,
    obstacles: Vec<&'a [[f64; 2]]>,
    rooms: Vec<RoomShapeJson<'a>>,
}

#[derive(serde::Serialize)]
struct RoomShapeJson<'a> {
    id: &'a str,
    min: [f64; 2],
    max: [f64; 2],
    /// Each cell (by cell index) as centre x, centre y, explorable (1) or not (0).
    cells: Vec<[f64; 3]>,
}

/// The mission's map as the JSON of `GET /map`: what the live page draws.
pub fn map_json(world: &scoutflow_world::World) -> String {
    let map = world.map();
    let mut bounds = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for r in &map.rooms {
        bounds[0] = bounds[0].min(r.min[0]);
        bounds[1] = bounds[1].min(r.min[1]);
        bounds[2] = bounds[2].max(r.max[0]);
        bounds[3] = bounds[3].max(r.max[1]);
    }
    let doc = MapJson {
        name: &map.name,
        cell_m: scoutflow_map::CELL_SIZE_M,
        body_m: world.config().body_radius_m,
        bounds,
        walls: map
            .walls
            .iter()
            .map(|w| [w.from[0], w.from[1], w.to[0], w.to[1]])
            .collect(),
        obstacles: map.obstacles.iter().map(|o| o.polygon.as_slice()).collect(),
        rooms: map
            .rooms
            .iter()
            .enumerate()
            .map(|(i, r)| RoomShapeJson {
                id: &r.id,
                min: r.min,
                max: r.max,
                cells: world
                    .cells(i)
                    .iter()
                    .map(|c| [c.center[0], c.center[1], f64::from(u8::from(c.explorable))])
                    .collect(),
            })
            .collect(),
    };
    serde_json::to_string(&doc).unwrap_or_else(|_| "{}".to_string())
}

/// How often the last mission order is sent again, so that a vehicle that joins late or
/// missed it still gets it (vehicles act on a command number once).
const ORDER_REPEAT: Duration = Duration::from_secs(1);

fn print_state(state: &MissionState) {
    let searched: Vec<String> = state
        .searched
        .iter()
        .enumerate()
        .map(|(r, s)| format!("room {r}{}", if *s { " searched" } else { "" }))
        .collect();
    println!(
        "mission {}: {:?} at t = {:.1} s; {}",
        state.mission,
        state.phase,
        state.time_s,
        searched.join(", ")
    );
}

/// A swarm's map to hold: the world it is of, and the swarm's size (for the checks).
pub struct SwarmMapOptions {
    /// The world of the mission's map.
    pub world: std::sync::Arc<scoutflow_world::World>,
    /// Vehicles in the swarm (ids 0 to this - 1).
    pub vehicles: u16,
}

/// How often the merged map's size is printed, wall seconds.
const MAP_LINE_EVERY: Duration = Duration::from_secs(1);

/// Follows mission `mission` on `session` (opened with `options`, which the first line names),
/// printing what happens, until
/// a stop is requested or `until` passes; returns what it saw. With `swarm`, it also holds the
/// swarm's merged map ([`GroundMap`]): gathered whole from the vehicles when it starts (and when
/// a vehicle comes back), followed from the deltas, answered on `swarm/map`. With `live`, each
/// vehicle's status, pose and hazard rays go out live over Foxglove's protocol ([`crate::live`]).
#[allow(clippy::too_many_arguments)]
pub fn follow(
    session: zenoh::Session,
    options: &ZenohOptions,
    mission: &str,
    print_every_s: f64,
    until: Option<Instant>,
    shutdown: &Shutdown,
    swarm: Option<&SwarmMapOptions>,
    http: Option<&StatusServer>,
    mut live: Option<&mut crate::live::LiveServer>,
) -> anyhow::Result<GroundStation> {
    let keys = MissionKeys::new(mission)?;
    let watcher = VehicleWatcher::declare(&session, &keys)?;
    let status = WireSubscriber::<VehicleStatus>::declare(&session, &keys.every_vehicle("status"))?;
    let drops = DropCounter::default();
    let mut gs = GroundStation::new(print_every_s);
    println!(
        "ground station: following mission {mission} (connect {:?}, listen {:?})",
        options.connect, options.listen
    );
    let mut ask_state = true;
    let mut reported_drops = 0;
    let mut reported_refusals = 0;
    let mut map = match swarm {
        Some(o) => Some(GroundMap::open(&session, &keys, o.vehicles, &o.world)?),
        None => None,
    };
    let mut last_map_line: Option<Instant> = None;
    let mut printed_cells = usize::MAX;
    let commands = WirePublisher::<MissionCommand>::declare(&session, &keys.command())?;
    let mut last_command: Option<(MissionCommand, Instant)> = None;
    let mut next_seq = 0u32;
    let mut heard = std::collections::BTreeMap::new();
    if let (Some(server), Some(o)) = (http, swarm) {
        server.set_map(map_json(&o.world));
    }
    while !shutdown.requested() && until.is_none_or(|u| Instant::now() < u) {
        if ask_state && let Some(m) = map.as_mut() {
            let new = m.recover(&session, Duration::from_millis(500))?;
            println!(
                "merged map: recovered {new} cells from the vehicles, {} in all",
                m.map().count()
            );
        }
        if let Some(m) = map.as_mut() {
            m.poll()?;
            let count = m.map().count();
            if count != printed_cells && last_map_line.is_none_or(|t| t.elapsed() >= MAP_LINE_EVERY)
            {
                println!(
                    "merged map: {count} cells; refused {}",
                    m.rejections().total()
                );
                printed_cells = count;
                last_map_line = Some(Instant::now());
            }
        }
        if ask_state {
            ask_state = false;
            if let Some(state) = query_state::<MissionState>(
                &session,
                &keys.state(),
                Duration::from_secs(1),
                &drops,
            )? {
                print_state(&state);
                gs.on_state(state);
            }
        }
        while let Some(p) = watcher.recv_timeout(Duration::ZERO)? {
            for r in gs.on_presence(p) {
                println!("{r}");
            }
            ask_state |= p.alive;
        }
        if let Some((_, s)) = status.recv_timeout(Duration::from_millis(100))? {
            heard.insert(s.vehicle_id, Instant::now());
            if let Some(l) = live.as_deref_mut() {
                l.vehicle_status(&s)?;
            }
            for r in gs.on_status(s) {
                println!("{r}");
            }
        }
        if let Some(server) = http {
            for order in server.take_orders() {
                let cmd = MissionCommand {
                    seq: next_seq,
                    order,
                };
                next_seq = next_seq.wrapping_add(1);
                println!("ground station: ordered {order:?} (command {})", cmd.seq);
                commands.send(&cmd)?;
                last_command = Some((cmd, Instant::now()));
            }
            if let Some((cmd, at)) = last_command.as_mut()
                && at.elapsed() >= ORDER_REPEAT
            {
                commands.send(cmd)?;
                *at = Instant::now();
            }
            let extras = Extras {
                heard: &heard,
                world: swarm.map(|o| o.world.as_ref()),
                last_order: last_command.map(|(c, _)| c.order),
            };
            let json = status_json(mission, &gs, map.as_ref(), &extras);
            server.set(json);
            let refused = server.refused_requests();
            if refused > reported_refusals {
                println!(
                    "ground station: refused {refused} HTTP request(s) without the token so far (401)"
                );
                reported_refusals = refused;
            }
        }
        let dropped = status.drops().total()
            + drops.snapshot().total()
            + status.overflowed()
            + watcher.overflowed()
            + map.as_ref().map_or(0, |m| m.overflowed());
        if dropped > reported_drops {
            println!(
                "ground station: dropped {dropped} frame(s) so far (bad, or unread when a full queue took its oldest)"
            );
            reported_drops = dropped;
        }
    }
    Ok(gs)
}
