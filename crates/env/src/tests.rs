//! Unit tests of the envs: reward accounting, ends, seeds, room generation, global MDP, VecEnv.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scoutflow_local_planner::LocalPolicy;
use scoutflow_local_planner::scripted::ScriptedTransit;
use scoutflow_map::RoomKind;
use scoutflow_vehicle::{Limits, ModelKind};
use scoutflow_world::{World, WorldConfig};

use crate::roomgen::FREE_RING_M;
use crate::*;

fn search_cfg(model: ModelKind, room_gen: RoomGen) -> SearchConfig {
    SearchConfig {
        local: LocalOptions {
            model,
            ..LocalOptions::default()
        },
        room_gen,
        ..SearchConfig::default()
    }
}

fn explored(env: &SearchEnv) -> usize {
    let w = env.world().unwrap();
    (w.explorable_count(0) as f64 * env.true_area_fraction()).round() as usize
}

#[test]
fn search_rewards_ten_per_true_cell_and_minus_500_on_collision() {
    let mut env = SearchEnv::new(search_cfg(ModelKind::Basic, RoomGen::Empty)).unwrap();
    env.reset(Some(3)).unwrap();
    // Hovering explores nothing new: reward 0.
    let out = env.step(&[0.0, 0.0, 0.0]).unwrap();
    assert_eq!(out.reward, 0.0);
    assert!(!out.terminated && !out.truncated);
    let start = explored(&env);
    let mut total = 0.0f64;
    let mut last = None;
    // Full speed ahead: the vehicle reaches a wall of the 10 m room within 200 steps (20 s).
    for _ in 0..200 {
        let before = explored(&env);
        let out = env.step(&[0.25, 0.0, 0.0]).unwrap();
        let new = explored(&env) - before;
        let expected = 10.0 * new as f32 + if out.info.collision { -500.0 } else { 0.0 };
        assert_eq!(out.reward, expected);
        assert_eq!(out.info.new_cells as usize, new);
        total += f64::from(out.reward);
        if out.terminated {
            last = Some(out);
            break;
        }
    }
    let last = last.expect("the vehicle hits a wall");
    assert!(last.info.collision && !last.truncated && !last.info.success);
    assert_eq!(total, 10.0 * (explored(&env) - start) as f64 - 500.0);
    assert_eq!(env.step(&[0.0; 3]).unwrap_err(), EnvError::NeedsReset);
}

#[test]
fn search_truncates_at_max_steps_and_terminates_when_all_is_explored() {
    let mut cfg = search_cfg(ModelKind::Basic, RoomGen::Empty);
    cfg.local.max_steps = 5;
    let mut env = SearchEnv::new(cfg).unwrap();
    env.reset(Some(1)).unwrap();
    for k in 1..=5 {
        let out = env.step(&[0.0; 3]).unwrap();
        assert_eq!(out.truncated, k == 5, "step {k}");
        assert!(!out.terminated);
        assert_eq!(out.info.steps, k);
        assert!((out.info.time_s - 0.1 * f64::from(k)).abs() < 1e-9);
    }
    // A view radius of 15 m sees the whole room from the start: the first step ends it.
    cfg.local.view_radius_m = 15.0;
    let mut env = SearchEnv::new(cfg).unwrap();
    env.reset(Some(1)).unwrap();
    let out = env.step(&[0.0; 3]).unwrap();
    assert!(out.terminated && out.info.success && !out.truncated);
    assert_eq!(out.reward, 0.0);
    assert_eq!(out.info.progress, 1.0);
}

#[test]
fn same_seed_same_episode() {
    let mut cfg = search_cfg(ModelKind::Iris, RoomGen::General);
    cfg.local.noisy = true;
    cfg.random_size = true;
    cfg.random_shapes = true;
    let run = |seed: u64| {
        let mut env = SearchEnv::new(cfg).unwrap();
        let mut trace = env.reset(Some(seed)).unwrap();
        for k in 0..150 {
            let a = [0.1 * ((k % 7) as f32 - 3.0) / 3.0, 0.05, -0.02];
            match env.step(&a) {
                Ok(out) => {
                    trace.extend_from_slice(env.observation());
                    trace.push(out.reward);
                    if out.terminated {
                        break;
                    }
                }
                Err(e) => panic!("{e}"),
            }
        }
        trace
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

#[test]
fn generated_rooms_are_valid_and_starts_clear() {
    for room_gen in [RoomGen::General, RoomGen::Empty, RoomGen::OneObstacle] {
        for (random_size, random_shapes) in
            [(false, false), (true, false), (false, true), (true, true)]
        {
            let cfg = SearchConfig {
                room_gen,
                random_size,
                random_shapes,
                ..SearchConfig::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut kinds = [0usize; 2];
            for _ in 0..150 {
                let map = generate_room(&mut rng, &cfg).unwrap();
                let room = &map.rooms[0];
                let [w, h] = room.size();
                for s in [w, h] {
                    assert!((4.0..=10.0).contains(&s) && (s * 2.0).fract() == 0.0, "{s}");
                    if !random_size {
                        assert_eq!(s, 10.0);
                    }
                }
                let one = map.obstacles.len() == 1;
                assert_eq!(
                    room.kind,
                    if one {
                        RoomKind::OneObstacle
                    } else {
                        RoomKind::Empty
                    }
                );
                kinds[usize::from(one)] += 1;
                for v in map.obstacles.iter().flat_map(|o| &o.polygon) {
                    assert!(
                        v[0] >= FREE_RING_M - 1e-9 && v[0] <= w - FREE_RING_M + 1e-9,
                        "{v:?}"
                    );
                    assert!(
                        v[1] >= FREE_RING_M - 1e-9 && v[1] <= h - FREE_RING_M + 1e-9,
                        "{v:?}"
                    );
                }
                if one && !random_shapes && w.fract() == 0.0 && h.fract() == 0.0 {
                    assert_eq!(map.explorable_cells(0).len(), (4.0 * w * h) as usize - 16);
                }
                let world = World::new(map, WorldConfig::default());
                let start = sample_start(&mut rng, &world, 0).unwrap();
                assert!(world.clearance_m(start.position()) >= START_CLEARANCE_M);
                assert!(world.map().hazard_clearance_m(start.position()) >= START_CLEARANCE_M);
            }
            match room_gen {
                RoomGen::Empty => assert_eq!(kinds[1], 0),
                RoomGen::OneObstacle => assert_eq!(kinds[0], 0),
                RoomGen::General => assert!(kinds[0] > 40 && kinds[1] > 40, "{kinds:?}"),
            }
        }
    }
}

#[test]
fn transit_rewards_consumed_cells_and_ends_on_arrival() {
    let mut env = TransitEnv::new(TransitConfig::default()).unwrap();
    let mut policy = ScriptedTransit::new(Limits::default());
    let mut arrived = 0;
    for seed in 0..3 {
        env.reset(Some(seed)).unwrap();
        let (from, to) = env.rooms();
        assert_ne!(from, to);
        let mut obs = env.observation().to_vec();
        for _ in 0..1800 {
            let before = env.remaining();
            let a = policy.act(&obs, &env.setpoint());
            let out = env
                .step(&[a.dvx_mps, a.dvy_mps, a.dyaw_rate_radps])
                .unwrap();
            let consumed = before - env.remaining();
            let expected = 10.0 * consumed as f32 + if out.info.collision { -500.0 } else { 0.0 };
            assert_eq!(out.reward, expected);
            obs = env.observation().to_vec();
            assert_eq!(obs.len(), 48);
            if out.terminated || out.truncated {
                arrived += usize::from(out.info.success);
                break;
            }
        }
    }
    assert!(
        arrived >= 2,
        "scripted transit arrived {arrived} of 3 times"
    );
}

#[test]
fn transit_refuses_one_room_maps() {
    let map = scoutflow_map::parse_map(
        "name: one\nrooms:\n  - {id: r, min: [0, 0], max: [5, 5]}\nstarts:\n  - {position: [2, 2]}\n",
        "one.yaml",
    )
    .unwrap();
    let err = TransitEnv::with_map(map, TransitConfig::default()).unwrap_err();
    assert!(err.to_string().contains("at least 2"), "{err}");
}

fn path_env(cost: MoveCost) -> GlobalEnv {
    let adj = four_room_adjacency(0).unwrap();
    let dist = crate::graphs::hop_distances(&adj);
    let cfg = GlobalConfig {
        cost,
        ..GlobalConfig::default()
    };
    GlobalEnv::from_graph(adj, dist, cfg, 0.1, 20).unwrap()
}

#[test]
fn global_transitions_and_rewards_of_the_paper() {
    let mut env = path_env(MoveCost::Paper);
    env.reset(Some(0)).unwrap();
    env.set_state(0, &[false; 4]).unwrap();
    // Observation: adjacency of the path 0-1-2-3, location, searched flags.
    assert_eq!(
        env.observation(),
        &[1., 0., 0., 1., 0., 1., 0., 0., 0., 0., 0.]
    );
    let s = env.step(&[0.0]).unwrap();
    assert_eq!((s.reward, s.terminated), (1.0, false));
    let s = env.step(&[0.0]).unwrap();
    assert_eq!(s.reward, -1.0);
    // A move to a room that is not adjacent costs the same 0.1 in the paper's form.
    let s = env.step(&[3.0]).unwrap();
    assert!((s.reward + 0.1).abs() < 1e-6);
    assert_eq!(env.state().0, 3);
    assert_eq!(env.observation()[6..], [3., 1., 0., 0., 0.]);
    for a in [3.0, 1.0, 1.0, 2.0] {
        env.step(&[a]).unwrap();
    }
    let s = env.step(&[2.0]).unwrap();
    assert!(s.terminated && s.info.success && s.reward == 1.0);
    assert!(env.step(&[0.0]).is_err());
    assert!(env.step(&[4.0]).unwrap_err().to_string().contains("0..4"));
    assert!(env.step(&[0.5]).is_err());
    // Distance-aware: 0 -> 3 on the path is three hops, 0.3.
    let mut env = path_env(MoveCost::Distance);
    env.reset(Some(0)).unwrap();
    env.set_state(0, &[false; 4]).unwrap();
    assert!((env.step(&[3.0]).unwrap().reward + 0.3).abs() < 1e-6);
}

#[test]
fn global_truncates_after_twenty_actions_and_solves_exactly() {
    let mut env = GlobalEnv::four_room(GlobalConfig::default()).unwrap();
    env.reset(Some(4)).unwrap();
    let loc = env.state().0 as f32;
    env.step(&[loc]).unwrap();
    for k in 2..=20 {
        let s = env.step(&[loc]).unwrap();
        assert_eq!(s.reward, -1.0);
        assert_eq!(s.truncated, k == 20);
    }
    // Paper form: 4 searches and 3 moves, 3.7, from any start on any graph.
    for seed in 0..12 {
        let mut env = GlobalEnv::four_room(GlobalConfig {
            permute: true,
            ..GlobalConfig::default()
        })
        .unwrap();
        env.reset(Some(seed)).unwrap();
        let q = env.q_values();
        let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!((best - 3.7).abs() < 1e-9, "{q:?}");
        assert!(
            (q[env.state().0] - 3.7).abs() < 1e-9,
            "searching first is optimal"
        );
    }
    // Distance form on the star (0 at the centre) from leaf 1: 1, move 1 hop to the centre,
    // search, then two leaves at 1 hop each way: 4 - 0.1 * (1 + 1 + 2) = 3.6.
    let adj = four_room_adjacency(1).unwrap();
    let dist = crate::graphs::hop_distances(&adj);
    let cfg = GlobalConfig {
        cost: MoveCost::Distance,
        ..GlobalConfig::default()
    };
    let mut env = GlobalEnv::from_graph(adj, dist, cfg, 0.1, 20).unwrap();
    env.reset(Some(0)).unwrap();
    env.set_state(1, &[false; 4]).unwrap();
    let q = env.q_values();
    assert!((q[1] - 3.6).abs() < 1e-9, "{q:?}");
    let mut mask = [false; 4];
    env.action_mask_into(&mut mask);
    assert_eq!(mask, [true; 4]);
    env.set_state(1, &[true, true, false, false]).unwrap();
    env.action_mask_into(&mut mask);
    assert_eq!(mask, [false, false, true, true]);
}

#[test]
fn exploring_starts_reach_every_state_and_the_paper_form_none_searched() {
    let mut seen = std::collections::BTreeSet::new();
    let mut env = GlobalEnv::four_room(GlobalConfig {
        exploring_starts: true,
        ..GlobalConfig::default()
    })
    .unwrap();
    env.reset(Some(3)).unwrap();
    for _ in 0..3000 {
        env.reset(None).unwrap();
        let (loc, searched) = env.state();
        assert!(
            searched.iter().any(|s| !s),
            "a start with every room searched"
        );
        let set: u32 = searched
            .iter()
            .enumerate()
            .map(|(i, &s)| u32::from(s) << i)
            .sum();
        seen.insert((loc, set));
        // The observation shows the drawn set.
        let obs = env.observation();
        for (i, &s) in searched.iter().enumerate() {
            assert_eq!(obs[obs.len() - 4 + i], f32::from(u8::from(s)));
        }
    }
    assert_eq!(seen.len(), 4 * 15, "every non-terminal state is drawn");
    let mut paper = GlobalEnv::four_room(GlobalConfig::default()).unwrap();
    for seed in 0..50 {
        paper.reset(Some(seed)).unwrap();
        assert!(paper.state().1.iter().all(|s| !s));
    }
}

#[test]
fn the_one_hot_location_flags_the_vehicles_room_and_nothing_else_changes() {
    let one_hot = GlobalConfig {
        location: LocationEncoding::OneHot,
        ..GlobalConfig::default()
    };
    let mut a = GlobalEnv::four_room(GlobalConfig::default()).unwrap();
    let mut b = GlobalEnv::four_room(one_hot).unwrap();
    assert_eq!((a.obs_len(), b.obs_len()), (11, 14));
    assert_eq!(
        LocationEncoding::for_obs_len(4, 11),
        Some(LocationEncoding::Index)
    );
    assert_eq!(
        LocationEncoding::for_obs_len(4, 14),
        Some(LocationEncoding::OneHot)
    );
    assert_eq!(LocationEncoding::for_obs_len(4, 12), None);
    a.reset(Some(9)).unwrap();
    b.reset(Some(9)).unwrap();
    for (k, act) in [2usize, 2, 0, 3, 1, 1].into_iter().enumerate() {
        let (oa, ob) = (a.observation().to_vec(), b.observation().to_vec());
        let loc = a.state().0;
        assert_eq!(loc, b.state().0, "step {k}");
        assert_eq!(oa[..6], ob[..6]);
        assert_eq!(oa[6], loc as f32);
        let flags: Vec<f32> = (0..4).map(|r| f32::from(u8::from(r == loc))).collect();
        assert_eq!(ob[6..10], flags[..], "step {k}");
        assert_eq!(oa[7..], ob[10..]);
        let (ra, rb) = (
            a.step(&[act as f32]).unwrap(),
            b.step(&[act as f32]).unwrap(),
        );
        assert_eq!(ra.reward, rb.reward);
    }
    assert_eq!(
        "one-hot".parse::<LocationEncoding>().unwrap(),
        LocationEncoding::OneHot
    );
    let err = "onehot"
        .parse::<LocationEncoding>()
        .unwrap_err()
        .to_string();
    assert!(err.contains("index or one-hot"), "{err}");
}

#[test]
fn global_from_a_map_uses_its_rooms_and_distances() {
    let map = scoutflow_map::parse_map(CASE2_TRANSIT_YAML, "case2").unwrap();
    let mut env = GlobalEnv::from_map(map, GlobalConfig::default()).unwrap();
    assert_eq!(env.rooms(), 4);
    assert_eq!(env.obs_len(), 6 + 1 + 4);
    env.reset(Some(2)).unwrap();
    // Doors: (0,1), (1,3), (2,3).
    assert_eq!(env.observation()[..6], [1., 0., 0., 0., 1., 1.]);
}

#[test]
fn vec_env_auto_resets_and_keeps_the_final_observation() {
    let mut cfg = search_cfg(ModelKind::Basic, RoomGen::General);
    cfg.local.max_steps = 3;
    let n = 4;
    let mut venv = VecEnv::new((0..n).map(|_| SearchEnv::new(cfg).unwrap()).collect()).unwrap();
    let mut obs = vec![0.0; n * 47];
    venv.reset_into(Some(100), &mut obs).unwrap();
    let actions = vec![0.1; n * 3];
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    for k in 1..=3 {
        venv.step_into(&actions, &mut obs, &mut r, &mut te, &mut tr)
            .unwrap();
        assert_eq!(tr, vec![k == 3; n]);
    }
    for i in 0..n {
        // The same episode played by a lone env seeded 100 + i.
        let mut env = SearchEnv::new(cfg).unwrap();
        env.reset(Some(100 + i as u64)).unwrap();
        for _ in 0..3 {
            env.step(&[0.1; 3]).unwrap();
        }
        assert_eq!(venv.final_obs(i).unwrap(), env.observation());
        let fresh = env.reset(None).unwrap();
        assert_eq!(&obs[i * 47..(i + 1) * 47], fresh.as_slice());
    }
    venv.step_into(&actions, &mut obs, &mut r, &mut te, &mut tr)
        .unwrap();
    assert!(venv.final_obs(0).is_none());
    let err = venv
        .step_into(&actions[..3], &mut obs, &mut r, &mut te, &mut tr)
        .unwrap_err();
    assert_eq!(err.to_string(), "action buffer has 3 values, expected 12");
}

#[test]
fn a_threaded_vec_env_steps_exactly_as_a_single_threaded_one() {
    // 7 iris copies, short episodes so that copies finish and reset mid-run, varied actions.
    let mut cfg = search_cfg(ModelKind::Iris, RoomGen::General);
    cfg.local.max_steps = 40;
    let n = 7;
    let make = || VecEnv::new((0..n).map(|_| SearchEnv::new(cfg).unwrap()).collect()).unwrap();
    let run = |mut venv: VecEnv<SearchEnv>| {
        let mut obs = vec![0.0; n * 47];
        venv.reset_into(Some(300), &mut obs).unwrap();
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let mut trace = Vec::new();
        let mut finals = 0;
        for k in 0..120 {
            let actions: Vec<f32> = (0..n * 3)
                .map(|j| ((k * 7 + j * 13) % 11) as f32 / 20.0 - 0.25)
                .collect();
            venv.step_into(&actions, &mut obs, &mut r, &mut te, &mut tr)
                .unwrap();
            trace.extend_from_slice(&obs);
            trace.extend_from_slice(&r);
            for i in 0..n {
                if let Some(f) = venv.final_obs(i) {
                    finals += 1;
                    trace.extend_from_slice(f);
                }
            }
        }
        (trace, te, tr, finals)
    };
    let one = run(make());
    assert!(
        one.3 >= n,
        "every copy should finish at least once, {} did",
        one.3
    );
    for threads in [2, 3, 7, 50] {
        let venv = make().with_threads(threads);
        assert_eq!(venv.threads(), threads.min(n));
        assert!(run(venv) == one, "{threads} threads gave another result");
    }
}

#[test]
fn a_vec_env_keeps_its_result_through_thread_changes_and_pauses() {
    let mut cfg = search_cfg(ModelKind::Iris, RoomGen::General);
    cfg.local.max_steps = 25;
    let n = 5;
    let run = |plan: &dyn Fn(usize, &mut VecEnv<SearchEnv>)| {
        let mut venv = VecEnv::new((0..n).map(|_| SearchEnv::new(cfg).unwrap()).collect()).unwrap();
        let mut obs = vec![0.0; n * 47];
        venv.reset_into(Some(70), &mut obs).unwrap();
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let mut trace = Vec::new();
        for k in 0..60 {
            plan(k, &mut venv);
            let actions: Vec<f32> = (0..n * 3)
                .map(|j| ((k + j) % 5) as f32 / 10.0 - 0.2)
                .collect();
            venv.step_into(&actions, &mut obs, &mut r, &mut te, &mut tr)
                .unwrap();
            trace.extend_from_slice(&obs);
            trace.extend_from_slice(&r);
            trace.extend(te.iter().chain(&tr).map(|&b| f32::from(u8::from(b))));
        }
        trace
    };
    let one = run(&|_, _| {});
    let changing = run(&|k, v| match k {
        10 => v.set_threads(2),
        25 => v.set_threads(4),
        40 => v.set_threads(1),
        50 => v.set_threads(3),
        // Pauses past the crew's spin: its threads sleep and must wake for the next batch.
        k if k % 7 == 0 => std::thread::sleep(std::time::Duration::from_millis(3)),
        _ => {}
    });
    assert!(one == changing);
    let cloned = VecEnv::new((0..n).map(|_| SearchEnv::new(cfg).unwrap()).collect())
        .unwrap()
        .with_threads(2)
        .clone();
    assert_eq!(cloned.threads(), 2);
}

/// An env whose step panics, to see a panic in a thread of the crew reach the caller.
#[derive(Debug, Clone)]
struct Boom(usize);

impl Env for Boom {
    fn obs_len(&self) -> usize {
        1
    }
    fn action_len(&self) -> usize {
        1
    }
    fn reset_into(&mut self, _: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        obs.fill(0.0);
        Ok(())
    }
    fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOut, EnvError> {
        if action[0] > 0.0 && self.0 == 3 {
            panic!("boom in copy 3");
        }
        obs.fill(action[0]);
        Ok(StepOut::default())
    }
    fn observation(&self) -> &[f32] {
        &[]
    }
}

#[test]
#[should_panic(expected = "boom in copy 3")]
fn a_panic_in_a_thread_of_the_crew_reaches_the_caller() {
    let mut venv = VecEnv::new((0..4).map(Boom).collect())
        .unwrap()
        .with_threads(2);
    let mut obs = vec![0.0; 4];
    let (mut r, mut te, mut tr) = (vec![0.0; 4], vec![false; 4], vec![false; 4]);
    venv.step_into(&[0.0; 4], &mut obs, &mut r, &mut te, &mut tr)
        .unwrap();
    // Copy 3 is in the crew's share (copies 2 and 3).
    venv.step_into(&[1.0; 4], &mut obs, &mut r, &mut te, &mut tr)
        .unwrap();
}
