//! Issue 18, "no silent stall": each way a mission can get stuck, and how soon it ends.
//!
//! A room that cannot be reached or finished is given up by name with its reason (a `stuck`
//! event in the trace, the summary's `left`); every global planner plans over the rest, and when
//! nothing it can do is left the mission ends as `partial` within 5 simulated seconds of
//! knowing. Each test prints how long its mission took to end (`--nocapture`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use scoutflow_global_planner::GlobalPlannerKind;
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_local_planner::{LocalPlanner, LocalPolicy, toward};
use scoutflow_map::{Map, parse_map};
use scoutflow_msg::{BodyVelocity, LocalAction, Pose2};
use scoutflow_runner::parts::{MapAction, MapSide};
use scoutflow_runner::stuck::STALL_S;
use scoutflow_runner::{
    Goal, Kill, MissionConfig, MissionSummary, Outcome, StuckReason, SwarmConfig, SwarmVehicle,
    TraceRecord, run_mission_with, run_swarm,
};
use scoutflow_simulator::{SimConfig, Simulator};
use scoutflow_world::World;

/// Three 6 m rooms in a row; the door into the last, `r4`, is `door_m` wide.
fn row(door_m: f64) -> Map {
    parse_map(
        &format!(
            "name: row\nrooms:\n  - {{id: r0, min: [0, 0], max: [6, 6]}}\n  - {{id: r1, min: [6, 0], max: [12, 6]}}\n  \
             - {{id: r4, min: [12, 0], max: [18, 6]}}\ndoors:\n  - {{id: d1, rooms: [r0, r1], center: [6, 3], width_m: 1.5}}\n  \
             - {{id: d3, rooms: [r1, r4], center: [12, 3], width_m: {door_m}}}\nstarts:\n  - {{position: [3, 3]}}\n  \
             - {{position: [9, 3]}}\n  - {{position: [15, 3]}}\n"
        ),
        "row.yaml",
    )
    .unwrap()
}

const CLEARANCE: StuckReason = StuckReason::NoPath { clearance_m: 0.4 };

/// A policy that stops and hovers whatever it sees: a local planner that is stuck (a learned
/// policy hovering in a room it does not know).
struct Hover;

impl LocalPolicy for Hover {
    fn name(&self) -> String {
        "hover".into()
    }
    fn act(&mut self, _: &[f32], setpoint: &BodyVelocity) -> LocalAction {
        toward(setpoint, &BodyVelocity::default())
    }
}

fn fly(cfg: &MissionConfig, lp: LocalPlanner) -> (MissionSummary, Vec<TraceRecord>) {
    let mut trace = Vec::new();
    let s = run_mission_with(cfg, lp, "test", Some(&mut trace)).unwrap();
    let records = String::from_utf8(trace)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (s, records)
}

/// The `stuck` events of a trace: (time, room, reason).
fn stuck_events(records: &[TraceRecord]) -> Vec<(f64, usize, String)> {
    records
        .iter()
        .filter_map(|r| match r {
            TraceRecord::Event {
                t,
                what,
                room: Some(room),
                reason,
            } if what == "stuck" => Some((*t, *room, reason.clone().expect("a reason"))),
            _ => None,
        })
        .collect()
}

/// The rooms a mission left, in order: (id, reason).
fn reasons(s: &MissionSummary) -> Vec<(&str, StuckReason)> {
    s.left.iter().map(|l| (l.id.as_str(), l.reason)).collect()
}

/// When the mission knew it could do nothing more: the last declaration or give-up.
fn knew_at(s: &MissionSummary) -> f64 {
    s.rooms
        .iter()
        .filter_map(|r| r.searched_at_s)
        .chain(s.left.iter().map(|l| l.at_s))
        .fold(0.0, f64::max)
}

#[test]
fn an_unreachable_room_is_named_at_once_and_exact_and_greedy_fly_the_rest() {
    for kind in [GlobalPlannerKind::Exact, GlobalPlannerKind::Greedy] {
        let mut cfg = MissionConfig::new(row(0.7));
        cfg.global_planner = kind;
        let (s, records) = fly(&cfg, LocalPlanner::scripted(cfg.limits));
        assert_eq!(s.outcome, Outcome::Partial, "{kind:?}: {}", s.line());
        assert!(s.rooms[0].searched && s.rooms[1].searched, "{}", s.line());
        assert_eq!(reasons(&s), vec![("r4", CLEARANCE)]);
        assert_eq!(
            stuck_events(&records),
            vec![(
                0.0,
                2,
                "no path with 0.40 m clearance reaches it".to_string()
            )]
        );
        assert!(
            s.line()
                .contains("PARTIAL, left r4 (no path with 0.40 m clearance reaches it)")
        );
        let late = s.sim_time_s - knew_at(&s);
        println!(
            "{kind:?}: unreachable room known at 0.0 s; the last reachable room searched at {:.1} s; ended {late:.2} s later",
            knew_at(&s)
        );
        assert!(late <= 5.0, "{late}");
    }
}

#[test]
fn a_search_that_gains_nothing_gives_its_room_up_and_the_mission_goes_on() {
    let cfg = MissionConfig::new(row(0.7));
    let lp = LocalPlanner::new(
        cfg.limits,
        Box::new(Hover),
        Box::new(ScriptedTransit::new(cfg.limits)),
    );
    let (s, records) = fly(&cfg, lp);
    assert_eq!(s.outcome, Outcome::Partial, "{}", s.line());
    // r0 stalls STALL_S after its last new cell and is set aside; the vehicle flies to r1 (the
    // scripted transit works), which stalls too; with nothing else left both are tried again,
    // r1 (where it is) first, and each is given up at its second stall.
    assert_eq!(
        reasons(&s),
        vec![
            ("r4", CLEARANCE),
            ("r1", StuckReason::SearchStalled),
            ("r0", StuckReason::SearchStalled)
        ]
    );
    assert!(s.left[1].at_s >= 3.0 * STALL_S, "{}", s.left[1].at_s);
    assert!(s.left[2].at_s >= s.left[1].at_s + STALL_S);
    assert_eq!(stuck_events(&records).len(), 3);
    assert!(
        s.line()
            .contains("its search gained no cell in 30 s, 2 times"),
        "{}",
        s.line()
    );
    let late = s.sim_time_s - knew_at(&s);
    println!(
        "search stalled: r1 given up at {:.1} s, r0 at {:.1} s (each set aside once before); ended {late:.2} s later",
        s.left[1].at_s, s.left[2].at_s
    );
    assert!(late <= 5.0, "{late}");
}

#[test]
fn a_transit_that_comes_no_nearer_gives_its_room_up() {
    let cfg = MissionConfig::new(row(1.5));
    let lp = LocalPlanner::new(
        cfg.limits,
        Box::new(ScriptedSearch::new(cfg.limits)),
        Box::new(Hover),
    );
    let (s, _) = fly(&cfg, lp);
    assert_eq!(s.outcome, Outcome::Partial, "{}", s.line());
    assert!(s.rooms[0].searched);
    // The move to r1 stalls and r1 is set aside; the planner tries r4, whose transit (through
    // r1) stalls as well; both are tried again and given up at their second stall.
    assert_eq!(
        reasons(&s),
        vec![
            ("r1", StuckReason::TransitStalled),
            ("r4", StuckReason::TransitStalled)
        ]
    );
    assert!(s.left[0].at_s >= 3.0 * STALL_S, "{}", s.left[0].at_s);
    let late = s.sim_time_s - knew_at(&s);
    println!(
        "transit stalled: r1 given up at {:.1} s, r4 at {:.1} s (each set aside once before); ended {late:.2} s later",
        s.left[0].at_s, s.left[1].at_s
    );
    assert!(late <= 5.0, "{late}");
}

#[test]
fn a_global_planner_that_chooses_nothing_leaves_every_open_room_at_once() {
    let map = row(1.5);
    let world = Arc::new(World::new(map.clone(), Default::default()));
    let cfg = MissionConfig::new(map);
    let mut side = MapSide::new(world, cfg.map_manager_config(), 0, Goal::SearchAll);
    let pose = Pose2::new(3.0, 3.0, 0.0);
    let tick = side
        .on_pose(&pose, &BodyVelocity::default(), &mut |_| {
            Ok::<_, std::io::Error>(None)
        })
        .unwrap();
    assert_eq!(tick.action, Some(MapAction::Partial));
    assert!(
        side.left()
            .iter()
            .all(|l| *l == Some(StuckReason::PlannerGaveUp)),
        "{:?}",
        side.left()
    );
    println!("global planner gave up: the mission ended on its first tick (0.0 s)");
}

#[test]
fn a_swarm_with_an_unreachable_room_ends_partial_within_5_s() {
    for vehicles in [1, 2] {
        let cfg = SwarmConfig::new(MissionConfig::new(row(0.7)), vehicles);
        let limits = cfg.mission.limits;
        let s = run_swarm(&cfg, &|| LocalPlanner::scripted(limits)).unwrap();
        assert!(!s.completed);
        assert_eq!(s.left.len(), 1, "{}", s.line());
        assert_eq!((s.left[0].id.as_str(), s.left[0].reason), ("r4", CLEARANCE));
        let last = s
            .room_searched_at_s
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max);
        let late = s.sim_time_s - last;
        println!(
            "swarm of {vehicles}: last reachable room searched at {last:.1} s; ended {late:.2} s later"
        );
        assert!(late <= 5.0, "{}", s.line());
    }
}

#[test]
fn a_swarm_whose_every_vehicle_is_lost_ends_at_once() {
    let mut cfg = SwarmConfig::new(MissionConfig::new(row(1.5)), 1);
    cfg.kill = Some(Kill {
        vehicle: 0,
        at_s: 5.0,
    });
    let limits = cfg.mission.limits;
    let s = run_swarm(&cfg, &|| LocalPlanner::scripted(limits)).unwrap();
    assert!(!s.completed);
    assert_eq!(s.left.len(), 3, "{}", s.line());
    assert!(s.left.iter().all(|l| l.reason == StuckReason::NoVehicle));
    println!(
        "every vehicle lost at 5.0 s: ended at {:.2} s",
        s.sim_time_s
    );
    assert!(s.sim_time_s <= 5.0 + 0.1, "{}", s.line());
}

#[test]
fn a_door_blocked_by_a_lost_vehicles_body_gives_the_rooms_behind_it_up() {
    let map = row(1.5);
    let mission = MissionConfig::new(map.clone());
    let world = Arc::new(World::new(map, mission.world));
    let starts = [Pose2::new(3.0, 3.0, 0.0), Pose2::new(15.0, 3.0, 0.0)];
    let xy: Vec<[f64; 2]> = starts.iter().map(|p| p.position()).collect();
    let dist_m = scoutflow_runner::room_distances(&world);
    let mut v = SwarmVehicle::new(
        0,
        world.clone(),
        &mission,
        0,
        &xy,
        dist_m,
        LocalPlanner::scripted(mission.limits),
        10,
    )
    .unwrap();
    // Vehicle 1 is lost, its body stopped in door d1 (the only way out of r0).
    v.lose(1, Some([6.0, 3.0]));
    let sim_cfg = SimConfig {
        model: mission.model,
        dt_s: mission.dt_s,
        noise: mission.noise,
    };
    let mut sim = Simulator::new(world, sim_cfg, &starts[..1], 0);
    let mut out = Vec::new();
    let mut tick = 0;
    while !v.has_nothing_to_do() {
        assert!(sim.time_s() < 120.0, "still busy at {} s", sim.time_s());
        let meas = sim.measure(0).unwrap();
        out.clear();
        let step = v.step(tick, &meas, &[], &mut out).unwrap();
        assert!(
            sim.step_with(&[Some(step.command)]).is_empty(),
            "no collision"
        );
        tick += 1;
    }
    let blocked = StuckReason::Blocked { clearance_m: 0.4 };
    assert_eq!(v.left(), &[None, Some(blocked), Some(blocked)]);
    assert!(v.map_manager().global_observation().searched[0]);
    println!(
        "door blocked by a lost body: r1 and r4 given up, nothing left to do at {:.1} s (r0 searched)",
        sim.time_s()
    );
}
