//! The privileged coverage expert (`scoutflow_imitation::cover`): a function of what it reads, a
//! search that covers the small-camera room, and a watcher that reads the state it is told to.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::{Arc, Mutex};

use scoutflow_imitation::cover::{CoverParams, CoverSearch, CoverSource, CoverView, watch};
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::load_map;
use scoutflow_msg::{BodyVelocity, Pose2, SEARCH_OBS_LEN};
use scoutflow_runner::{MissionConfig, run_mission_watched};
use scoutflow_vehicle::{Limits, PoseNoise};

fn case1_empty() -> scoutflow_map::Map {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/case1-empty.yaml");
    load_map(&path).unwrap()
}

/// A 10 m room with the cells of `explored_rows` (y < that many metres) explored.
fn view_of(pose: Pose2, explored_below_m: f64) -> CoverView {
    let mut unexplored = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            let c = [0.25 + 0.5 * i as f64, 0.25 + 0.5 * j as f64];
            if c[1] > explored_below_m {
                unexplored.push(c);
            }
        }
    }
    CoverView {
        pose: Some(pose),
        room: Some(([0.0, 0.0], [10.0, 10.0])),
        unexplored,
        hazards: Vec::new(),
        obstacles: Vec::new(),
    }
}

fn obs_with_velocity(v: [f32; 3]) -> Vec<f32> {
    let mut obs = vec![6.0f32; SEARCH_OBS_LEN];
    obs[44..47].copy_from_slice(&v);
    obs
}

#[test]
fn the_expert_is_a_function_of_what_it_reads() {
    let limits = Limits::default();
    let view = Arc::new(Mutex::new(CoverView::default()));
    let mut expert = CoverSearch::new(limits, 0.5, view.clone());
    let a = view_of(Pose2::new(3.1, 4.0, std::f64::consts::FRAC_PI_4), 4.0);
    let b = view_of(Pose2::new(7.0, 8.2, -2.0), 1.0);
    let obs = obs_with_velocity([0.3, -0.2, 0.0]);
    let sp = BodyVelocity::new(0.2, -0.1, 0.0);
    *view.lock().unwrap() = a.clone();
    let first = expert.act(&obs, &sp);
    let first_goal = expert.goal().unwrap();
    // Other states in between change nothing about the answer for the first one.
    *view.lock().unwrap() = b;
    let other = expert.act(
        &obs_with_velocity([-0.4, 0.1, 0.3]),
        &BodyVelocity::default(),
    );
    *view.lock().unwrap() = a;
    assert_eq!(expert.act(&obs, &sp), first);
    assert_eq!(expert.goal(), Some(first_goal));
    assert_ne!(other, first, "two different states gave one action");
}

#[test]
fn the_expert_flies_the_lane_it_is_on_and_steps_at_its_end() {
    let limits = Limits::default();
    let view = Arc::new(Mutex::new(CoverView::default()));
    let mut expert = CoverSearch::new(limits, 0.5, view.clone());
    // Yaw 45 degrees: the body's 135-degree diagonal is world -x, so the lanes run along x, at
    // y = 0.6, 1.58, 2.56, ... (ten lanes spread evenly). Everything below y = 2 m is
    // explored: the lane in hand is the one at y = 2.56.
    let yaw = std::f64::consts::FRAC_PI_4;
    let pose = Pose2::new(5.0, 2.5, yaw);
    *view.lock().unwrap() = view_of(pose, 2.0);
    // Moving along +x at 0.7 m/s (body (0.5, -0.5)): it keeps going along +x.
    expert.act(
        &obs_with_velocity([0.5, -0.5, 0.0]),
        &BodyVelocity::new(0.5, -0.5, 0.0),
    );
    let g = expert.goal().unwrap();
    let world = pose.rotate_to_world([g.vx_mps, g.vy_mps]);
    assert!(world[0] > 0.6 && world[1].abs() < 0.1, "{world:?}");
    // At the lane's end, with the lane done, it steps up (+y) to the next lane.
    let mut v = view_of(Pose2::new(9.4, 2.5, yaw), 3.0);
    v.unexplored.retain(|c| c[1] > 3.0);
    *view.lock().unwrap() = v;
    expert.act(
        &obs_with_velocity([0.0, 0.0, 0.0]),
        &BodyVelocity::default(),
    );
    let g = expert.goal().unwrap();
    let world = Pose2::new(9.4, 2.5, yaw).rotate_to_world([g.vx_mps, g.vy_mps]);
    assert!(world[1] > 0.4 && world[0].abs() < 0.35, "{world:?}");
}

#[test]
fn nothing_to_search_means_hover() {
    let view = Arc::new(Mutex::new(CoverView::default()));
    let mut expert = CoverSearch::new(Limits::default(), 0.5, view.clone());
    // No pose yet.
    expert.act(&obs_with_velocity([0.0; 3]), &BodyVelocity::default());
    assert_eq!(expert.goal(), Some(BodyVelocity::default()));
    // A room with nothing left: no speed (the yaw is still held).
    let mut v = view_of(Pose2::new(5.0, 5.0, 0.3), 0.0);
    v.unexplored.clear();
    *view.lock().unwrap() = v;
    expert.act(&obs_with_velocity([0.0; 3]), &BodyVelocity::default());
    let g = expert.goal().unwrap();
    assert_eq!((g.vx_mps, g.vy_mps), (0.0, 0.0));
    assert!(
        g.yaw_rate_radps > 0.0,
        "0.3 rad turns toward 45 degrees: {g:?}"
    );
}

fn fly(source: CoverSource, noisy: bool, watched: &mut Vec<(Pose2, Pose2, usize, usize)>) -> f64 {
    fly_with(source, noisy, CoverParams::for_view_radius(0.5), watched)
}

fn fly_with(
    source: CoverSource,
    noisy: bool,
    params: CoverParams,
    watched: &mut Vec<(Pose2, Pose2, usize, usize)>,
) -> f64 {
    let map = case1_empty();
    let mut cfg = MissionConfig::new(map);
    cfg.seed = 7;
    cfg.noise = PoseNoise::when(noisy);
    cfg.world.view_radius_m = 0.5;
    cfg.map_manager.search_threshold = 1.0;
    cfg.time_limit_s = 180.0;
    let view = Arc::new(Mutex::new(CoverView::default()));
    let lp = LocalPlanner::new(
        cfg.limits,
        Box::new(CoverSearch::with_params(cfg.limits, params, view.clone())),
        Box::new(ScriptedTransit::new(cfg.limits)),
    );
    let s = run_mission_watched(&cfg, lp, "cover", None, &mut |w| {
        watch(&view, source, w);
        let v = view.lock().unwrap();
        let room = 0;
        let explorable = w.map.world().explorable_count(room);
        let truly_left = explorable - w.truth_explored.explored_count(room);
        let believed_left = explorable - w.map.belief().explored_count(room);
        let left = match source {
            CoverSource::Truth => truly_left,
            CoverSource::Belief | CoverSource::BeliefMap => believed_left,
        };
        if v.room.is_some() {
            assert_eq!(v.unexplored.len(), left);
        }
        watched.push((v.pose.unwrap(), w.truth, truly_left, believed_left));
    })
    .unwrap();
    // Steered by the true pose, it never touches a wall.
    if source != CoverSource::Belief {
        assert_eq!(s.collisions, 0, "{}", s.line());
    }
    s.rooms[0].area_pct
}

#[test]
fn the_expert_covers_the_small_camera_room_and_reads_its_source() {
    let mut seen = Vec::new();
    let clean = fly(CoverSource::Truth, false, &mut seen);
    // The lane search reaches 96 % here (docs/eval/README.md); the scripted search 78 %.
    assert!(clean >= 90.0, "{clean:.1} %");
    assert!(seen.iter().all(|(read, truth, ..)| read == truth));
    let mut noisy_truth = Vec::new();
    fly(CoverSource::Truth, true, &mut noisy_truth);
    assert!(noisy_truth.iter().all(|(read, truth, ..)| read == truth));
    // Reading the truth, pose noise changes nothing it does: the same flight, step for step,
    // until the mission ends (when the belief, which the noise does change, is complete).
    let n = seen.len().min(noisy_truth.len());
    assert!(n > 1000, "{n} steps");
    assert!(
        seen[..n]
            .iter()
            .zip(&noisy_truth[..n])
            .all(|(a, b)| a.0 == b.0)
    );
    let mut noisy_belief = Vec::new();
    fly(CoverSource::Belief, true, &mut noisy_belief);
    // Reading the belief, it reads the estimate, which is off the truth.
    let off = noisy_belief
        .iter()
        .filter(|(read, truth, ..)| (read.x_m - truth.x_m).abs() > 1e-6)
        .count();
    assert!(
        off * 2 > noisy_belief.len(),
        "{off} of {}",
        noisy_belief.len()
    );
    // With noise the belief stays behind the truth (the map manager's conservative marking:
    // a smoothed position and a margin for its error), so what it believes seen was seen.
    let (_, _, truly_left, believed_left) = noisy_belief[noisy_belief.len() / 2];
    assert!(
        believed_left >= truly_left,
        "{believed_left} vs {truly_left}"
    );
    // Reading the belief map, it reads the true pose and the believed cells (`fly` checks the
    // count of cells it is shown against the belief's every tick).
    let mut noisy_map = Vec::new();
    let area = fly(CoverSource::BeliefMap, true, &mut noisy_map);
    assert!(noisy_map.iter().all(|(read, truth, ..)| read == truth));
    let (_, _, truly_left, believed_left) = noisy_map[noisy_map.len() / 2];
    assert!(
        believed_left >= truly_left,
        "{believed_left} vs {truly_left}"
    );
    assert!(area >= 85.0, "{area:.1} %");
}

#[test]
fn lanes_nearer_the_walls_see_the_corner_cells() {
    // With 0.6 m to every wall, a 0.5 m camera never sees the four corner cells (their centres
    // are 0.49 m from the nearest point it flies to); at 0.55 m it does, with no collision.
    let mut seen = Vec::new();
    let far = fly(CoverSource::Truth, false, &mut seen);
    let left_far = seen.last().map(|w| w.2).unwrap();
    assert!(left_far >= 4, "{left_far} cells left at 0.6 m ({far:.1} %)");
    let near = CoverParams {
        wall_m: 0.55,
        end_wall_m: 0.55,
        d_safe_m: 0.45,
        ..CoverParams::for_view_radius(0.5)
    };
    let mut seen = Vec::new();
    let area = fly_with(CoverSource::BeliefMap, false, near, &mut seen);
    assert!(area > far, "{area:.1} % against {far:.1} %");
    assert!(area >= 99.5, "{area:.1} %");
}

#[test]
fn the_expert_goes_around_the_box() {
    // Case 1's one-obstacle room at the default 1 m camera: the lanes run into the box, and the
    // straight line to the cells behind it crosses it; the avoidance alone held the vehicle at
    // the box's face for the rest of the trial (77 % of the room on some starts).
    let map =
        load_map(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/case1-one-obstacle.yaml"))
            .unwrap();
    // The start poses of case 1's seeds 1005 and 1016 (`scoutflow eval case1`), where it stalled.
    for start in [
        [3.853763, 2.597779, 0.951148],
        [3.109168, 3.189482, 1.613416],
    ] {
        let mut cfg = MissionConfig::new(map.clone());
        cfg.start_pose = Some(Pose2::new(start[0], start[1], start[2]));
        cfg.map_manager.search_threshold = 1.0;
        cfg.time_limit_s = 180.0;
        let view = Arc::new(Mutex::new(CoverView::default()));
        let lp = LocalPlanner::new(
            cfg.limits,
            Box::new(CoverSearch::new(cfg.limits, 1.0, view.clone())),
            Box::new(ScriptedTransit::new(cfg.limits)),
        );
        let s = run_mission_watched(&cfg, lp, "cover", None, &mut |w| {
            watch(&view, CoverSource::Truth, w)
        })
        .unwrap();
        assert_eq!(s.collisions, 0, "{start:?}: {}", s.line());
        assert!(s.rooms[0].area_pct >= 99.0, "{start:?}: {}", s.line());
    }
}

#[test]
fn a_teacher_with_clear_aims_does_not_hover_beside_furniture() {
    // A generated room of the training block (6.5 m x 8.5 m, furniture along a wall, two more
    // obstacles) from the start of a DART episode where the teacher with no aim check flew at a
    // lane point against the furniture and hovered there: 17 % of the room.
    let map = scoutflow_mapgen::generate_map(
        &scoutflow_mapgen::GenConfig::new(161_860, scoutflow_mapgen::Kind::Room).with_starts(1),
    )
    .unwrap();
    let fly = |aim_clear_m: f64| {
        let mut cfg = MissionConfig::new(map.clone());
        cfg.start_pose = Some(Pose2::new(3.872141, 7.417413, -2.110263));
        cfg.map_manager.search_threshold = 1.0;
        cfg.time_limit_s = 180.0;
        let view = Arc::new(Mutex::new(CoverView::default()));
        let params = CoverParams {
            aim_clear_m,
            ..CoverParams::for_view_radius(1.0)
        };
        let lp = LocalPlanner::new(
            cfg.limits,
            Box::new(CoverSearch::with_params(cfg.limits, params, view.clone())),
            Box::new(ScriptedTransit::new(cfg.limits)),
        );
        run_mission_watched(&cfg, lp, "cover", None, &mut |w| {
            watch(&view, CoverSource::BeliefMap, w)
        })
        .unwrap()
    };
    let old = fly(0.0);
    assert!(old.rooms[0].area_pct < 50.0, "{}", old.line());
    let new = fly(0.5);
    assert_eq!(new.collisions, 0, "{}", new.line());
    assert!(new.rooms[0].area_pct >= 95.0, "{}", new.line());
}
