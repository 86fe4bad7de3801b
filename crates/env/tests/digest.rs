//! Bit-identity guard for the env speed work (issue 20, item 4): seeded episodes of the search
//! env (basic, approximate and iris; empty rooms, obstacles, random sizes and shapes; clean and
//! noisy pose; two view radii), of the transit env, and of a `VecEnv` on one and two threads,
//! under a fixed action sequence. Every observation value, reward, end flag and info field
//! (simulated time, new cells, collision, success, progress: the true coverage), the true pose
//! and the setpoint go into an FNV-1a digest of their bits, checked against the digest the code
//! gave before the optimisations (commit fa31f9c). Any change of behaviour, down to one bit of
//! one float, changes a digest.
//!
//! The expected digests were recorded on the x86-64 dev machine (glibc libm); they hold on any
//! CPU the simulation itself is bit-identical on.

#![allow(clippy::expect_used)]

use scoutflow_env::{
    Env, LocalOptions, RoomGen, SearchConfig, SearchEnv, StepOut, TransitConfig, TransitEnv, VecEnv,
};
use scoutflow_vehicle::ModelKind;

/// A case's digest, its steps and the ends it saw (collisions, successes, truncations).
type Run = (u64, usize, [usize; 3]);

/// FNV-1a, 64 bits: simple, stable across Rust releases and platforms.
/// The ends seen are counted beside (collisions, successes, truncations).
struct Digest(u64, [usize; 3]);

impl Digest {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325, [0; 3])
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    fn f32s(&mut self, xs: &[f32]) {
        for x in xs {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
    fn out(&mut self, out: &StepOut) {
        let ends = &mut self.1;
        ends[0] += usize::from(out.info.collision);
        ends[1] += usize::from(out.info.success);
        ends[2] += usize::from(out.truncated);
        self.f32s(&[out.reward]);
        self.u64(u64::from(out.terminated) | u64::from(out.truncated) << 1);
        let i = &out.info;
        self.u64(u64::from(i.steps));
        self.f64(i.time_s);
        self.u64(u64::from(i.new_cells));
        self.u64(u64::from(i.collision) | u64::from(i.success) << 1);
        self.f64(i.progress);
    }
}

/// A fixed action sequence: a 64-bit LCG's high bits as increments in [-0.25, 0.25] on the
/// 0.005 grid (exact in f32), times a gentleness factor, biased forward so that the vehicle covers ground, turns and
/// collides now and then.
struct Actions(u64, f32);

impl Actions {
    fn next(&mut self) -> [f32; 3] {
        let mut a = [0.0f32; 3];
        for (k, v) in a.iter_mut().enumerate() {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let step = ((self.0 >> 33) % 101) as i32 - 50; // -50..=50
            let bias = if k == 0 { 8 } else { 0 };
            *v = ((step + bias).clamp(-50, 50)) as f32 * 0.005 * self.1;
        }
        a
    }
}

fn search_cfg(
    model: ModelKind,
    room_gen: RoomGen,
    random: bool,
    noisy: bool,
    view: f64,
) -> SearchConfig {
    SearchConfig {
        local: LocalOptions {
            model,
            noisy,
            view_radius_m: view,
            max_steps: 600,
            ..LocalOptions::default()
        },
        room_gen,
        random_size: random,
        random_shapes: random,
    }
}

/// `episodes` episodes from `seed` (the first reset seeded, the others going on with the env's
/// own generator), each to its end (at most `max_steps` steps).
fn search_digest(cfg: SearchConfig, seed: u64, episodes: usize, gentle: f32) -> Run {
    let mut env = SearchEnv::new(cfg).expect("config");
    let mut d = Digest::new();
    let mut actions = Actions(seed ^ 0x9e37_79b9_7f4a_7c15, gentle);
    let mut steps = 0;
    for ep in 0..episodes {
        let obs = env
            .reset(if ep == 0 { Some(seed) } else { None })
            .expect("reset");
        d.f32s(&obs);
        loop {
            let out = env.step(&actions.next()).expect("step");
            steps += 1;
            d.f32s(env.observation());
            d.out(&out);
            let p = env.true_pose().expect("pose");
            d.f64(p.x_m);
            d.f64(p.y_m);
            d.f64(p.yaw_rad);
            let sp = env.setpoint();
            d.f64(sp.vx_mps);
            d.f64(sp.vy_mps);
            d.f64(sp.yaw_rate_radps);
            d.f64(env.true_area_fraction());
            if out.terminated || out.truncated {
                break;
            }
        }
    }
    (d.0, steps, d.1)
}

/// `follow`: fly towards the observation's bearing (so that episodes arrive) instead of the
/// fixed sequence.
fn transit_digest(model: ModelKind, noisy: bool, seed: u64, episodes: usize, follow: bool) -> Run {
    let cfg = TransitConfig {
        local: LocalOptions {
            model,
            noisy,
            max_steps: 400,
            ..LocalOptions::default()
        },
        map_path: None,
    };
    let mut env = TransitEnv::new(cfg).expect("config");
    let mut d = Digest::new();
    let mut actions = Actions(seed ^ 0x9e37_79b9_7f4a_7c15, 1.0);
    let mut steps = 0;
    for ep in 0..episodes {
        let obs = env
            .reset(if ep == 0 { Some(seed) } else { None })
            .expect("reset");
        d.f32s(&obs);
        let (a, b) = env.rooms();
        d.u64((a as u64) << 32 | b as u64);
        d.u64(env.path_len() as u64);
        loop {
            let a = if follow {
                toward_bearing(env.observation()[44], env.setpoint())
            } else {
                actions.next()
            };
            let out = env.step(&a).expect("step");
            steps += 1;
            d.f32s(env.observation());
            d.out(&out);
            d.u64(env.remaining() as u64);
            let p = env.true_pose().expect("pose");
            d.f64(p.x_m);
            d.f64(p.y_m);
            d.f64(p.yaw_rad);
            if out.terminated || out.truncated {
                break;
            }
        }
    }
    (d.0, steps, d.1)
}

/// The setpoint change (on the 0.005 grid) towards 0.4 m/s along body bearing `b`, no turning.
fn toward_bearing(b: f32, sp: scoutflow_msg::BodyVelocity) -> [f32; 3] {
    let q = |x: f64| ((x.clamp(-0.25, 0.25) / 0.005).round() * 0.005) as f32;
    let b = f64::from(b);
    [
        q(0.4 * b.cos() - sp.vx_mps),
        q(0.4 * b.sin() - sp.vy_mps),
        q(-sp.yaw_rate_radps),
    ]
}

/// A VecEnv of 5 iris copies (obstacles, noisy) for 300 steps, auto-resets included.
fn vec_digest(threads: usize) -> u64 {
    let cfg = search_cfg(ModelKind::Iris, RoomGen::General, true, true, 1.0);
    let n = 5;
    let venv = VecEnv::new(
        (0..n)
            .map(|_| SearchEnv::new(cfg).expect("config"))
            .collect(),
    )
    .expect("vec env");
    let mut venv = venv.with_threads(threads);
    let mut obs = vec![0.0; n * venv.obs_len()];
    venv.reset_into(Some(4242), &mut obs).expect("reset");
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut d = Digest::new();
    d.f32s(&obs);
    let mut actions = Actions(77, 1.0);
    for _ in 0..300 {
        let a: Vec<f32> = (0..n).flat_map(|_| actions.next()).collect();
        venv.step_into(&a, &mut obs, &mut r, &mut te, &mut tr)
            .expect("step");
        d.f32s(&obs);
        d.f32s(&r);
        for i in 0..n {
            d.u64(u64::from(te[i]) | u64::from(tr[i]) << 1);
            if let Some(f) = venv.final_obs(i) {
                d.f32s(f);
            }
            let info = venv.infos()[i];
            d.f64(info.progress);
            d.u64(u64::from(info.new_cells));
        }
    }
    d.0
}

/// The cases and their digests (and step counts) from the code before the speed work.
#[test]
fn seeded_episodes_are_bit_identical_to_the_recorded_digests() {
    let cases: Vec<(&str, Run)> = vec![
        (
            "search basic general random clean",
            search_digest(
                search_cfg(ModelKind::Basic, RoomGen::General, true, false, 1.0),
                1,
                24,
                1.0,
            ),
        ),
        (
            "search basic one-obstacle noisy",
            search_digest(
                search_cfg(ModelKind::Basic, RoomGen::OneObstacle, false, true, 1.0),
                2,
                16,
                1.0,
            ),
        ),
        (
            "search approximate general random noisy",
            search_digest(
                search_cfg(ModelKind::Approximate, RoomGen::General, true, true, 1.0),
                3,
                16,
                1.0,
            ),
        ),
        (
            "search iris empty clean",
            search_digest(
                search_cfg(ModelKind::Iris, RoomGen::Empty, false, false, 1.0),
                4,
                16,
                1.0,
            ),
        ),
        (
            "search iris one-obstacle clean",
            search_digest(
                search_cfg(ModelKind::Iris, RoomGen::OneObstacle, false, false, 1.0),
                5,
                16,
                1.0,
            ),
        ),
        (
            "search iris general random noisy",
            search_digest(
                search_cfg(ModelKind::Iris, RoomGen::General, true, true, 1.0),
                6,
                24,
                1.0,
            ),
        ),
        (
            "search iris one-obstacle random noisy view 0.5",
            search_digest(
                search_cfg(ModelKind::Iris, RoomGen::OneObstacle, true, true, 0.5),
                7,
                16,
                1.0,
            ),
        ),
        (
            "search iris general random noisy view 3, gentle",
            search_digest(
                search_cfg(ModelKind::Iris, RoomGen::General, true, true, 3.0),
                11,
                12,
                0.15,
            ),
        ),
        (
            "search basic one-obstacle clean view 2, gentle",
            search_digest(
                search_cfg(ModelKind::Basic, RoomGen::OneObstacle, false, false, 2.0),
                12,
                8,
                0.15,
            ),
        ),
        (
            "search iris general random noisy view 4, gentle",
            search_digest(
                search_cfg(ModelKind::Iris, RoomGen::General, true, true, 4.0),
                13,
                12,
                0.15,
            ),
        ),
        (
            "transit iris noisy, following the bearing",
            transit_digest(ModelKind::Iris, true, 14, 6, true),
        ),
        (
            "transit basic clean, following the bearing",
            transit_digest(ModelKind::Basic, false, 15, 6, true),
        ),
        (
            "transit iris clean",
            transit_digest(ModelKind::Iris, false, 8, 16, false),
        ),
        (
            "transit iris noisy",
            transit_digest(ModelKind::Iris, true, 9, 16, false),
        ),
        (
            "transit basic noisy",
            transit_digest(ModelKind::Basic, true, 10, 12, false),
        ),
    ];
    let expected: &[(u64, usize)] = &[
        (0x8a3c7b581e615813, 1718), // search basic general random clean
        (0x581ed77a5783aed3, 1721), // search basic one-obstacle noisy
        (0x35121cbeb9de75dd, 977),  // search approximate general random noisy
        (0xc255cc40462be499, 3216), // search iris empty clean
        (0xda64071356c3af4d, 2035), // search iris one-obstacle clean
        (0xd614b5ae40723e81, 2464), // search iris general random noisy
        (0x582965d51337b67b, 1820), // search iris one-obstacle random noisy view 0.5
        (0xa3005d1da7596e1f, 1984), // search iris general random noisy view 3, gentle
        (0x754a51f0f5a47de8, 1247), // search basic one-obstacle clean view 2, gentle
        (0xfda63fdef5ffd5ed, 1316), // search iris general random noisy view 4, gentle
        (0x88d746309c41b14c, 1951), // transit iris noisy, following the bearing
        (0xc17fbc465e07f055, 2123), // transit basic clean, following the bearing
        (0x9d9c4118b9a0c9cc, 2009), // transit iris clean
        (0x6d36fe3c09ce87ac, 3652), // transit iris noisy
        (0xb745d1c8d36af132, 1993), // transit basic noisy
    ];
    let mut report = String::new();
    let mut ends = [0; 3];
    for (name, (digest, steps, e)) in &cases {
        report += &format!("        ({digest:#018x}, {steps}), // {name}\n");
        for (a, b) in ends.iter_mut().zip(e) {
            *a += b;
        }
    }
    assert!(
        ends.iter().all(|&n| n > 0),
        "the cases should end in collisions, successes and truncations: {ends:?}"
    );
    let v1 = vec_digest(1);
    let v2 = vec_digest(2);
    report += &format!("vec env: 1 thread {v1:#018x}, 2 threads {v2:#018x}\n");
    assert_eq!(v1, v2, "a VecEnv on 2 threads differs from 1 thread");
    assert_eq!(v1, 0xecf0_ff5c_9934_9e8b, "the VecEnv's digest changed");
    assert_eq!(
        cases
            .iter()
            .map(|(_, (d, n, _))| (*d, *n))
            .collect::<Vec<_>>(),
        expected,
        "digests changed:\n{report}"
    );
}
