//! Behaviour of the three vehicle models through the public API.

use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_vehicle::identify::{Axis, rise_and_overshoot, step_response};
use scoutflow_vehicle::{IrisModel, IrisParams, Limits, ModelKind, VehicleModel, VehicleState};
use std::f64::consts::FRAC_PI_2;

fn near(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn new_gives_each_kind() {
    for kind in ModelKind::ALL {
        assert_eq!(VehicleModel::new(kind).kind(), kind);
    }
}

#[test]
fn basic_meets_the_setpoint_in_one_step_and_uses_the_mean_velocity() {
    let mut m = VehicleModel::new(ModelKind::Basic);
    let mut s = VehicleState {
        pose: Pose2::new(1.0, 2.0, 0.0),
        vel: BodyVelocity::default(),
    };
    m.step(&mut s, BodyVelocity::new(0.4, -0.2, 0.0), 0.1);
    assert_eq!(s.vel, BodyVelocity::new(0.4, -0.2, 0.0));
    // Mean velocity (0.2, -0.1) over 0.1 s.
    assert!(
        near(s.pose.x_m, 1.02, 1e-12) && near(s.pose.y_m, 1.99, 1e-12),
        "{s:?}"
    );
    // Second step at constant velocity: the full 0.04 / -0.02.
    m.step(&mut s, BodyVelocity::new(0.4, -0.2, 0.0), 0.1);
    assert!(
        near(s.pose.x_m, 1.06, 1e-12) && near(s.pose.y_m, 1.97, 1e-12),
        "{s:?}"
    );
}

#[test]
fn basic_clamps_and_ignores_bad_input() {
    let mut m = VehicleModel::new(ModelKind::Basic);
    let mut s = VehicleState::default();
    m.step(&mut s, BodyVelocity::new(2.0, -2.0, 9.0), 0.1);
    assert_eq!(s.vel, BodyVelocity::new(0.5, -0.5, 0.5));
    m.step(&mut s, BodyVelocity::new(f64::NAN, f64::INFINITY, 0.1), 0.1);
    assert_eq!(s.vel, BodyVelocity::new(0.0, 0.0, 0.1));
    let before = s;
    for dt in [0.0, -0.1, f64::NAN] {
        m.step(&mut s, BodyVelocity::new(0.5, 0.0, 0.0), dt);
        assert_eq!(s, before);
    }
}

#[test]
fn body_velocity_moves_along_world_y_at_yaw_90_deg() {
    let v = BodyVelocity::new(0.3, 0.0, 0.0);
    for kind in [ModelKind::Basic, ModelKind::Approximate] {
        let mut m = VehicleModel::new(kind);
        let mut s = VehicleState {
            pose: Pose2::new(0.0, 0.0, FRAC_PI_2),
            vel: v,
        };
        m.step(&mut s, v, 0.1);
        assert!(
            near(s.pose.x_m, 0.0, 1e-12) && near(s.pose.y_m, 0.03, 1e-12),
            "{kind}: {s:?}"
        );
    }
    // Iris, trimmed at 0.3 m/s forward facing +y: world y grows by 0.03 m, body velocity holds.
    let mut iris = IrisModel::default();
    let mut s = VehicleState {
        pose: Pose2::new(0.0, 0.0, FRAC_PI_2),
        vel: v,
    };
    iris.trim(&s);
    iris.step(&mut s, v, 0.1);
    assert!(
        near(s.pose.x_m, 0.0, 1e-9) && near(s.pose.y_m, 0.03, 1e-9),
        "{s:?}"
    );
    assert!(
        near(s.vel.vx_mps, 0.3, 1e-9) && near(s.vel.vy_mps, 0.0, 1e-9),
        "{s:?}"
    );
}

#[test]
fn iris_linear_step_overshoots_and_lags_like_figure_5() {
    let iris = VehicleModel::new(ModelKind::Iris);
    for (from, to) in [(0.0, 0.5), (0.0, 0.25), (0.5, 0.0), (-0.5, 0.5)] {
        let r = step_response(&iris, Axis::Linear, from, to, 6.0, 0.01);
        let (t90, overshoot) = rise_and_overshoot(&r, from, to);
        println!("linear {from} -> {to}: t90 {t90:.2} s, overshoot {overshoot:.1} %");
        assert!((0.9..=1.5).contains(&t90), "{from}->{to}: t90 {t90}");
        assert!(
            (3.0..=10.0).contains(&overshoot),
            "{from}->{to}: overshoot {overshoot}"
        );
    }
}

#[test]
fn iris_settles_on_the_setpoint() {
    let mut m = VehicleModel::new(ModelKind::Iris);
    let mut s = VehicleState::default();
    let sp = BodyVelocity::new(0.5, -0.3, 0.0);
    for _ in 0..200 {
        m.step(&mut s, sp, 0.1);
    }
    assert!(near(s.vel.vx_mps, 0.5, 0.005), "{s:?}");
    assert!(near(s.vel.vy_mps, -0.3, 0.005), "{s:?}");
    assert!(near(s.vel.yaw_rate_radps, 0.0, 1e-9), "{s:?}");
    // Turning at 0.2 rad/s: the yaw rate settles; the world-frame velocity loop lags the
    // rotating setpoint, so the body velocity keeps a small steady error.
    let sp = BodyVelocity::new(0.5, 0.0, 0.2);
    for _ in 0..300 {
        m.step(&mut s, sp, 0.1);
    }
    println!("turning: {:?}", s.vel);
    assert!(near(s.vel.yaw_rate_radps, 0.2, 0.001), "{s:?}");
    assert!(near(s.vel.vx_mps.hypot(s.vel.vy_mps), 0.5, 0.03), "{s:?}");
}

#[test]
fn iris_yaw_step_is_faster_with_overshoot() {
    let iris = VehicleModel::new(ModelKind::Iris);
    for (from, to) in [(0.0, 0.5), (0.5, 0.0), (-0.5, 0.5)] {
        let r = step_response(&iris, Axis::Angular, from, to, 6.0, 0.01);
        let (t90, overshoot) = rise_and_overshoot(&r, from, to);
        println!("angular {from} -> {to}: t90 {t90:.2} s, overshoot {overshoot:.1} %");
        assert!((0.4..=0.8).contains(&t90), "{from}->{to}: t90 {t90}");
        assert!(
            (3.0..=10.0).contains(&overshoot),
            "{from}->{to}: overshoot {overshoot}"
        );
    }
}

#[test]
fn iris_respects_tilt_and_setpoint_limits() {
    // Wide limits and a 5 m/s step: the tilt command saturates at 35 degrees.
    let wide = Limits {
        max_vel_xy_mps: 5.0,
        max_yaw_rate_radps: 5.0,
    };
    let mut m = IrisModel::new(IrisParams::default(), wide);
    let mut s = VehicleState::default();
    let mut max_tilt: f64 = 0.0;
    for _ in 0..100 {
        m.step(&mut s, BodyVelocity::new(5.0, 5.0, 0.0), 0.1);
        max_tilt = max_tilt.max(m.tilt_rad());
    }
    assert!(max_tilt <= 35f64.to_radians() + 1e-12, "{max_tilt}");
    assert!(
        max_tilt > 34f64.to_radians(),
        "the limit was reached: {max_tilt}"
    );
    // The thrust limit caps the tilt below the tilt limit when it is the smaller.
    let weak = IrisParams {
        thrust_to_weight: 1.1,
        ..IrisParams::default()
    };
    assert!(near(
        weak.effective_tilt_max_rad(),
        (1.0f64 / 1.1).acos(),
        1e-12
    ));
    // Default limits: a 3 m/s setpoint is clamped to 0.5 m/s.
    let mut m = VehicleModel::new(ModelKind::Iris);
    let mut s = VehicleState::default();
    let mut peak: f64 = 0.0;
    for _ in 0..150 {
        m.step(&mut s, BodyVelocity::new(3.0, 0.0, 3.0), 0.1);
        peak = peak.max(s.vel.vx_mps);
    }
    assert!(peak < 0.55 && near(s.vel.vx_mps, 0.5, 0.01), "{peak} {s:?}");
    assert!(near(s.vel.yaw_rate_radps, 0.5, 0.005), "{s:?}");
}

#[test]
fn iris_is_deterministic_and_resets() {
    let run = |m: &mut VehicleModel| {
        let mut s = VehicleState::default();
        for k in 0..50 {
            let sp = BodyVelocity::new(0.5 * (k as f64 * 0.3).sin(), 0.2, -0.3);
            m.step(&mut s, sp, 0.1);
        }
        s
    };
    let mut m = VehicleModel::new(ModelKind::Iris);
    let a = run(&mut m);
    let mut fresh = VehicleModel::new(ModelKind::Iris);
    assert_eq!(run(&mut fresh), a);
    m.reset();
    assert_eq!(m, VehicleModel::new(ModelKind::Iris));
    assert_eq!(run(&mut m), a);
}

#[test]
fn iris_substeps_match_one_long_step() {
    // Ten steps of 0.01 s equal one step of 0.1 s (both 1 kHz) when the yaw stays put.
    let sp = BodyVelocity::new(0.5, 0.2, 0.0);
    let mut a = VehicleModel::new(ModelKind::Iris);
    let mut b = a.clone();
    let (mut sa, mut sb) = (VehicleState::default(), VehicleState::default());
    a.step(&mut sa, sp, 0.1);
    for _ in 0..10 {
        b.step(&mut sb, sp, 0.01);
    }
    assert!(near(sa.vel.vx_mps, sb.vel.vx_mps, 1e-12) && near(sa.pose.x_m, sb.pose.x_m, 1e-12));
}

#[test]
fn iris_step_many_gives_the_bits_of_one_step_after_another() {
    let n = 7;
    let mut a: Vec<(IrisModel, VehicleState)> = (0..n)
        .map(|i| {
            let state = VehicleState {
                pose: Pose2::new(0.3 * i as f64, -0.2 * i as f64, 0.4 * i as f64 - 1.0),
                vel: BodyVelocity::new(0.1 * i as f64, -0.05 * i as f64, 0.02 * i as f64),
            };
            let mut m = IrisModel::default();
            m.trim(&state);
            (m, state)
        })
        .collect();
    let mut b = a.clone();
    for step in 0..200 {
        let sps: Vec<BodyVelocity> = (0..n)
            .map(|i| {
                let t = (step * (i + 1)) as f64 * 0.013;
                BodyVelocity::new(t.sin(), (1.7 * t).cos() * 0.5, (0.3 * t).sin())
            })
            .collect();
        // One model of the batch gets a step it ignores (not a positive number).
        let dt = |i: usize| {
            if i == 3 && step % 10 == 0 {
                f64::NAN
            } else {
                0.05
            }
        };
        for (i, ((m, s), sp)) in a.iter_mut().zip(&sps).enumerate() {
            m.step(s, *sp, dt(i));
        }
        let mut batch: Vec<_> = b
            .iter_mut()
            .zip(&sps)
            .map(|((m, s), sp)| (m, s, *sp))
            .collect();
        if step % 10 == 0 {
            // step_many shares one dt; the odd model out is stepped alone here.
            let (odd, rest): (Vec<_>, Vec<_>) =
                batch.into_iter().enumerate().partition(|(i, _)| *i == 3);
            let mut rest: Vec<_> = rest.into_iter().map(|(_, x)| x).collect();
            IrisModel::step_many(&mut rest, 0.05);
            for (_, (m, s, sp)) in odd {
                m.step(s, sp, f64::NAN);
            }
        } else {
            IrisModel::step_many(&mut batch, 0.05);
        }
    }
    for ((ma, sa), (mb, sb)) in a.iter().zip(&b) {
        assert_eq!(ma, mb);
        assert_eq!(sa.pose.x_m.to_bits(), sb.pose.x_m.to_bits());
        assert_eq!(sa.pose.y_m.to_bits(), sb.pose.y_m.to_bits());
        assert_eq!(sa.pose.yaw_rad.to_bits(), sb.pose.yaw_rad.to_bits());
        assert_eq!(sa.vel.vx_mps.to_bits(), sb.vel.vx_mps.to_bits());
        assert_eq!(sa.vel.vy_mps.to_bits(), sb.vel.vy_mps.to_bits());
        assert_eq!(
            sa.vel.yaw_rate_radps.to_bits(),
            sb.vel.yaw_rate_radps.to_bits()
        );
    }
}
