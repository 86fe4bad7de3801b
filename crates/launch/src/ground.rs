//! The ground-station process: joins the mission's Zenoh network from anywhere and follows it.
//!
//! It watches the vehicles' liveliness tokens (a vehicle that comes or goes is reported), asks
//! the mission-state queryable for the state when it joins or a vehicle comes back, and prints
//! the per-room progress that the vehicles' map managers publish. The state machine is the
//! `scoutflow-ground-station` operator; this is its I/O.

use std::time::{Duration, Instant};

use anyhow::Context;
use scoutflow_ground_station::GroundStation;
use scoutflow_transport::{
    DropCounter, MissionKeys, MissionState, VehicleStatus, VehicleWatcher, WireSubscriber,
    ZenohOptions, query_state,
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
}

#[derive(serde::Serialize)]
struct VehicleJson<'a> {
    id: u32,
    alive: bool,
    joins: u32,
    status: Option<&'a VehicleStatus>,
}

/// The station's view as the JSON of `GET /status`.
fn status_json(mission: &str, gs: &GroundStation, map: Option<&GroundMap>) -> String {
    let doc = StatusJson {
        mission,
        vehicles: gs
            .vehicles()
            .iter()
            .map(|(&id, v)| VehicleJson {
                id,
                alive: v.alive,
                joins: v.joins,
                status: v.status.as_ref(),
            })
            .collect(),
        merged_cells: map.map(|m| m.map().count()),
        refused: map.map(|m| m.rejections().total()),
    };
    serde_json::to_string(&doc).unwrap_or_else(|_| "{}".to_string())
}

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

/// Follows mission `mission` over the Zenoh network of `options`, printing what happens, until
/// a stop is requested or `until` passes; returns what it saw. With `swarm`, it also holds the
/// swarm's merged map ([`GroundMap`]): gathered whole from the vehicles when it starts (and when
/// a vehicle comes back), followed from the deltas, answered on `swarm/map`.
pub fn follow(
    options: &ZenohOptions,
    mission: &str,
    print_every_s: f64,
    until: Option<Instant>,
    shutdown: &Shutdown,
    swarm: Option<&SwarmMapOptions>,
    http: Option<&StatusServer>,
) -> anyhow::Result<GroundStation> {
    let session = options
        .open()
        .with_context(|| format!("joining Zenoh at {:?}", options.connect))?;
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
    let mut map = match swarm {
        Some(o) => Some(GroundMap::open(&session, &keys, o.vehicles, &o.world)?),
        None => None,
    };
    let mut last_map_line: Option<Instant> = None;
    let mut printed_cells = usize::MAX;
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
            for r in gs.on_status(s) {
                println!("{r}");
            }
        }
        if let Some(server) = http {
            let json = status_json(mission, &gs, map.as_ref());
            server.set(json);
        }
        let dropped = status.drops().total() + drops.snapshot().total();
        if dropped > reported_drops {
            println!("ground station: dropped {dropped} bad frame(s) so far");
            reported_drops = dropped;
        }
    }
    Ok(gs)
}
