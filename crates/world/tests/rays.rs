//! Hazard rays, collisions, clearance and line of sight, against hand-computed distances.

mod common;

use common::{boundary, close, map, room10, room10_box};
use scoutflow_msg::Pose2;
use scoutflow_world::{World, WorldConfig};
use std::f64::consts::{FRAC_PI_2, PI};

fn rays(world: &World, pose: Pose2, n: usize, max_m: f64, others: &[[f64; 2]]) -> Vec<f32> {
    let mut out = vec![0.0; n];
    world.hazard_rays(&pose, others, max_m, &mut out);
    out
}

#[test]
fn ray_to_wall_stops_at_half_thickness() {
    let w = room10();
    let r = rays(&w, Pose2::new(5.0, 5.0, 0.0), 36, 6.0, &[]);
    for k in [0, 9, 18, 27] {
        assert!(close(r[k], 4.95, 1e-6), "ray {k}: {}", r[k]);
    }
    // 10 degrees: the wall x = 9.95 at 4.95 / cos(10 deg).
    assert!(
        close(r[1], 4.95 / 10f64.to_radians().cos(), 1e-5),
        "{}",
        r[1]
    );
    // 40 degrees: 4.95 / cos(40 deg) = 6.46 m, clipped to 6.
    assert!(close(r[4], 6.0, 1e-6), "{}", r[4]);
    // 8 rays, 45 degrees: toward the corner (9.95, 9.95), 4.95 sqrt 2.
    let r8 = rays(&w, Pose2::new(5.0, 5.0, 0.0), 8, 10.0, &[]);
    assert!(close(r8[1], 4.95 * 2f64.sqrt(), 1e-5), "{}", r8[1]);
}

#[test]
fn rays_are_in_the_body_frame() {
    let w = room10();
    // Yaw 90 degrees: body x is world +y.
    let r = rays(&w, Pose2::new(3.0, 2.0, FRAC_PI_2), 36, 10.0, &[]);
    assert!(close(r[0], 7.95, 1e-6), "ray 0 points +y: {}", r[0]);
    assert!(
        close(r[9], 2.95, 1e-6),
        "ray 9 (body left) points -x: {}",
        r[9]
    );
    assert!(close(r[18], 1.95, 1e-6), "ray 18 points -y: {}", r[18]);
    assert!(
        close(r[27], 6.95, 1e-6),
        "ray 27 (body right) points +x: {}",
        r[27]
    );
}

#[test]
fn rays_clip_at_the_limit() {
    let w = room10();
    let r = rays(&w, Pose2::new(5.0, 5.0, 0.3), 36, 2.5, &[]);
    assert!(r.iter().all(|d| *d == 2.5), "{r:?}");
    let z = rays(&w, Pose2::new(5.0, 5.0, 0.0), 4, -1.0, &[]);
    assert!(z.iter().all(|d| *d == 0.0));
}

#[test]
fn ray_to_a_rotated_square() {
    // A square rotated 45 degrees about (5, 5), vertices 1 m from its centre.
    let diamond = vec![[6.0, 5.0], [5.0, 6.0], [4.0, 5.0], [5.0, 4.0]];
    let w = World::new(
        map(
            &[([0.0, 0.0], [10.0, 10.0])],
            &boundary([0.0, 0.0], [10.0, 10.0]),
            &[diamond],
        ),
        WorldConfig::default(),
    );
    // Straight at the vertex (4, 5).
    let r = rays(&w, Pose2::new(2.0, 5.0, 0.0), 36, 6.0, &[]);
    assert!(close(r[0], 2.0, 1e-9), "{}", r[0]);
    // 10 degrees: the edge y - 5 = x - 4, hit at t = 2 / (cos 10 - sin 10) = 2.46561.
    let (s, c) = 10f64.to_radians().sin_cos();
    assert!(close(r[1], 2.0 / (c - s), 1e-5), "{}", r[1]);
    // From (2, 5.5) the same edge at x = 4.5.
    let r = rays(&w, Pose2::new(2.0, 5.5, 0.0), 36, 6.0, &[]);
    assert!(close(r[0], 2.5, 1e-9), "{}", r[0]);
    // Backwards from inside the obstacle: 0.
    let r = rays(&w, Pose2::new(5.0, 5.0, 0.0), 4, 6.0, &[]);
    assert!(r.iter().all(|d| *d == 0.0));
}

#[test]
fn regression_ray_through_corner_where_two_walls_meet() {
    let w = room10();
    // 225 degrees from (1, 1) passes exactly through the corner (0, 0) where two walls meet:
    // the thick walls stop it at the inner corner (0.05, 0.05).
    let r = rays(&w, Pose2::new(1.0, 1.0, 0.0), 8, 6.0, &[]);
    assert!(close(r[5], 0.95 * 2f64.sqrt(), 1e-6), "{}", r[5]);
    // A wall split into two collinear segments meeting at (0, 5): a ray through the joint.
    let mut walls = boundary([0.0, 0.0], [10.0, 10.0]);
    walls.retain(|(a, b)| !(a[0] == 0.0 && b[0] == 0.0));
    walls.push(([0.0, 10.0], [0.0, 5.0]));
    walls.push(([0.0, 5.0], [0.0, 0.0]));
    let w = World::new(
        map(&[([0.0, 0.0], [10.0, 10.0])], &walls, &[]),
        WorldConfig::default(),
    );
    let r = rays(&w, Pose2::new(5.0, 5.0, PI), 36, 6.0, &[]);
    assert!(close(r[0], 4.95, 1e-6), "{}", r[0]);
    assert!(w.wall_between([5.0, 5.0], [-1.0, 5.0]));
    assert!(w.wall_between([1.0, 1.0], [-1.0, -1.0]));
}

#[test]
fn swarm_neighbour_disc_in_rays_and_collisions() {
    let w = room10();
    let others = [[7.0, 5.0]];
    let r = rays(&w, Pose2::new(5.0, 5.0, 0.0), 36, 6.0, &others);
    assert!(close(r[0], 1.7, 1e-6), "{}", r[0]);
    assert!(close(r[18], 4.95, 1e-6));
    // Discs of 0.3 m touch at 0.6 m.
    assert!(w.collides([5.0, 5.0], &[[5.6, 5.0]]));
    assert!(!w.collides([5.0, 5.0], &[[5.61, 5.0]]));
    assert!(!w.collides([5.0, 5.0], &[]));
}

#[test]
fn collisions_with_walls_and_obstacles() {
    let w = room10_box();
    // Wall surface at x = 0.05: the disc touches at x = 0.35.
    assert!(w.collides([0.35, 5.0], &[]));
    assert!(!w.collides([0.36, 5.0], &[]));
    // Box surface at x = 4: touches at 3.7.
    assert!(w.collides([3.7, 5.0], &[]));
    assert!(!w.collides([3.69, 5.0], &[]));
    // Corner of the box at (4, 4): 0.3 away along the diagonal.
    let d = 0.3 / 2f64.sqrt();
    assert!(w.collides([4.0 - d + 1e-9, 4.0 - d + 1e-9], &[]));
    assert!(!w.collides([4.0 - d - 1e-3, 4.0 - d - 1e-3], &[]));
    assert!(w.collides([f64::NAN, 1.0], &[]));
}

#[test]
fn clearance_and_line_of_sight() {
    let w = room10_box();
    assert!((w.clearance_m([2.0, 5.0]) - 1.95).abs() < 1e-9);
    assert!((w.clearance_m([0.5, 0.5]) - 0.45).abs() < 1e-9);
    assert!((w.clearance_m([3.0, 3.0]) - 2f64.sqrt()).abs() < 1e-9);
    assert_eq!(w.clearance_m([0.0, 5.0]), 0.0);
    assert_eq!(w.clearance_m([5.0, 5.0]), 0.0);
    // Obstacles do not block the camera, walls do.
    assert!(!w.wall_between([3.0, 5.0], [7.0, 5.0]));
    assert!(w.wall_between([9.0, 5.0], [11.0, 5.0]));
    assert!(!w.wall_between([9.0, 5.0], [9.9, 5.0]));
}

#[test]
fn any_ray_count_works() {
    let w = room10();
    for n in [0, 1, 7, 100] {
        let r = rays(&w, Pose2::new(5.0, 5.0, 0.0), n, 6.0, &[]);
        assert_eq!(r.len(), n);
        if n > 0 {
            assert!(close(r[0], 4.95, 1e-6));
        }
    }
    let r = rays(&w, Pose2::new(f64::NAN, 5.0, 0.0), 36, 6.0, &[]);
    assert!(r.iter().all(|d| *d == 0.0));
}
