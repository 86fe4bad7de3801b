//! Cells, exploration marking, area fraction and the 8 exploration sectors.

mod common;

use common::{boundary, close, map, map_with_thickness, room10, room10_box, two_rooms};
use scoutflow_msg::Pose2;
use scoutflow_world::{Exploration, World, WorldConfig, sector_index};
use std::f64::consts::{FRAC_PI_2, SQRT_2};

/// Index of the cell of room 0 whose centre is `c` (rooms start at the origin here).
fn idx(world: &World, c: [f64; 2]) -> usize {
    world
        .cells(0)
        .iter()
        .position(|cell| cell.center == c)
        .unwrap_or_else(|| panic!("no cell centre at {c:?}"))
}

#[test]
fn cells_tile_the_room_row_major() {
    let w = room10();
    let cells = w.cells(0);
    assert_eq!(cells.len(), 400);
    assert_eq!(w.grid_size(0), (20, 20));
    assert_eq!(cells[0].center, [0.25, 0.25]);
    assert_eq!(cells[1].center, [0.75, 0.25]);
    assert_eq!(cells[20].center, [0.25, 0.75]);
    assert_eq!(cells[399].center, [9.75, 9.75]);
    assert_eq!(w.explorable_count(0), 400);
    // The central 2 m box covers the 4 x 4 centres 4.25 .. 5.75.
    let b = room10_box();
    assert_eq!(b.explorable_count(0), 384);
    assert!(!b.cells(0)[idx(&b, [4.25, 5.75])].explorable);
    assert!(b.cells(0)[idx(&b, [3.75, 5.75])].explorable);
    assert!(w.cells(7).is_empty());
    assert_eq!(w.explorable_count(7), 0);
}

#[test]
fn cells_inside_thick_walls_are_not_explorable() {
    // 0.6 m walls cover 0.3 m either side of their line: the outer ring of cells (centres 0.25
    // from the boundary) and the two columns beside an interior wall at x = 5.
    let mut walls = boundary([0.0, 0.0], [10.0, 10.0]);
    walls.push(([5.0, 0.0], [5.0, 10.0]));
    let w = World::new(
        map_with_thickness(&[([0.0, 0.0], [10.0, 10.0])], &walls, &[], 0.6),
        WorldConfig::default(),
    );
    assert_eq!(w.explorable_count(0), 16 * 18);
}

#[test]
fn view_radius_marks_centres_within_one_metre() {
    let w = room10();
    let mut e = Exploration::new(&w);
    // At a cell centre: offsets (0.5a, 0.5b) with a^2 + b^2 <= 4: 13 cells.
    assert_eq!(e.mark_seen(&w, [5.25, 5.25]), 13);
    assert_eq!(e.mark_seen(&w, [5.25, 5.25]), 0);
    assert_eq!(e.explored_count(0), 13);
    assert_eq!(e.unexplored_count(0), 387);
    assert!((e.area_fraction(0) - 13.0 / 400.0).abs() < 1e-12);
    assert!(e.is_explored(0, idx(&w, [5.25, 6.25])));
    assert!(!e.is_explored(0, idx(&w, [5.75, 6.25])));
    // At a cell corner: 3 centres per quadrant (offsets 0.25 and 0.75) : 12.
    let mut e = Exploration::new(&w);
    assert_eq!(e.mark_seen(&w, [3.0, 3.0]), 12);
}

#[test]
fn no_marking_through_a_wall() {
    let w = two_rooms(None);
    let mut e = Exploration::new(&w);
    assert_eq!(e.mark_seen(&w, [9.75, 5.25]), 9);
    assert_eq!(e.explored_count(0), 9);
    assert_eq!(e.explored_count(1), 0);
    // Through the door (y in [4, 6]) the next room is seen: 4 cells.
    let w = two_rooms(Some((4.0, 6.0)));
    let mut e = Exploration::new(&w);
    assert_eq!(e.mark_seen(&w, [9.75, 5.25]), 13);
    assert_eq!(e.explored_count(1), 4);
    // An interior wall hides the cells behind it from a vehicle in the same room.
    let mut walls = boundary([0.0, 0.0], [10.0, 10.0]);
    walls.push(([5.0, 0.0], [5.0, 10.0]));
    let w = World::new(
        map(&[([0.0, 0.0], [10.0, 10.0])], &walls, &[]),
        WorldConfig::default(),
    );
    let mut e = Exploration::new(&w);
    assert_eq!(e.mark_seen(&w, [4.75, 5.25]), 9);
}

#[test]
fn positions_outside_every_room() {
    let w = room10();
    let mut e = Exploration::new(&w);
    assert_eq!(e.mark_seen(&w, [-3.0, 5.0]), 0);
    // Just outside the left wall: the cells within 1 m are behind it.
    assert_eq!(e.mark_seen(&w, [-0.5, 5.25]), 0);
    assert_eq!(e.mark_seen(&w, [f64::NAN, 5.0]), 0);
    assert_eq!(e.mark_seen(&w, [f64::INFINITY, 5.0]), 0);
}

#[test]
fn mark_cell_and_out_of_range() {
    let w = room10_box();
    let mut e = Exploration::new(&w);
    let c = idx(&w, [1.25, 1.25]);
    assert!(e.mark_cell(0, c));
    assert!(!e.mark_cell(0, c));
    assert!(e.is_explored(0, c));
    // A cell inside the obstacle is not explorable.
    assert!(!e.mark_cell(0, idx(&w, [4.75, 4.75])));
    assert!(!e.mark_cell(0, 10_000));
    assert!(!e.mark_cell(3, 0));
    assert!(!e.is_explored(3, 0));
    assert_eq!(e.explored_count(3), 0);
    assert_eq!(e.area_fraction(3), 0.0);
    assert!((e.area_fraction(0) - 1.0 / 384.0).abs() < 1e-12);
    let mut out = [1.0; 8];
    e.sector_distances(&w, 3, &Pose2::default(), &mut out);
    assert_eq!(out, [0.0; 8]);
}

/// Explores every cell of room 0 but `keep`.
fn all_but(w: &World, keep: &[[f64; 2]]) -> Exploration {
    let mut e = Exploration::new(w);
    for (i, c) in w.cells(0).iter().enumerate() {
        if !keep.contains(&c.center) {
            e.mark_cell(0, i);
        }
    }
    e
}

#[test]
fn each_sector_gets_its_cell() {
    let w = room10();
    let diag = 10.0 * SQRT_2;
    let p = [5.25, 5.25];
    let targets = [
        ([7.25, 5.25], 2.0),
        ([6.75, 6.75], 1.5 * SQRT_2),
        ([5.25, 7.25], 2.0),
        ([3.75, 6.75], 1.5 * SQRT_2),
        ([3.25, 5.25], 2.0),
        ([3.75, 3.75], 1.5 * SQRT_2),
        ([5.25, 3.25], 2.0),
        ([6.75, 3.75], 1.5 * SQRT_2),
    ];
    for (k, (c, d)) in targets.iter().enumerate() {
        let e = all_but(&w, &[*c]);
        let mut out = [0.0; 8];
        e.sector_distances(&w, 0, &Pose2::new(p[0], p[1], 0.0), &mut out);
        for (j, v) in out.iter().enumerate() {
            let want = if j == k { *d } else { diag };
            assert!(
                close(*v, want, 1e-5),
                "cell {c:?}: sector {j} = {v}, want {want}"
            );
        }
        // Turned by 90 degrees, the same cell lies two sectors clockwise.
        e.sector_distances(&w, 0, &Pose2::new(p[0], p[1], FRAC_PI_2), &mut out);
        assert!(close(out[(k + 6) % 8], *d, 1e-5), "yaw 90: {out:?}");
    }
}

#[test]
fn empty_sectors_read_the_diagonal() {
    let w = room10();
    let e = all_but(&w, &[]);
    let mut out = [0.0; 8];
    e.sector_distances(&w, 0, &Pose2::new(5.0, 5.0, 0.3), &mut out);
    assert!(out.iter().all(|v| close(*v, 10.0 * SQRT_2, 1e-5)));
    // Only the cells behind the vehicle remain: the front sectors read the diagonal.
    let e = all_but(&w, &[[0.25, 5.25], [0.25, 5.75]]);
    e.sector_distances(&w, 0, &Pose2::new(5.25, 5.25, 0.0), &mut out);
    assert!(close(out[4], 5.0, 1e-6), "{out:?}");
    for j in [0, 1, 2, 3, 5, 6, 7] {
        assert!(close(out[j], 10.0 * SQRT_2, 1e-5), "{out:?}");
    }
}

#[test]
fn sector_boundaries() {
    let p = Pose2::new(0.0, 0.0, 0.0);
    let at = |deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        sector_index(&p, [c, s])
    };
    assert_eq!(at(0.0), 0);
    assert_eq!(at(22.4), 0);
    assert_eq!(at(22.6), 1);
    assert_eq!(at(-22.4), 0);
    assert_eq!(at(-22.6), 7);
    assert_eq!(at(157.4), 3);
    assert_eq!(at(157.6), 4);
    assert_eq!(at(180.0), 4);
    assert_eq!(at(270.0), 6);
    assert_eq!(sector_index(&p, [0.0, 0.0]), 0);
    // Yaw turns the sectors with the body.
    let q = Pose2::new(1.0, 1.0, FRAC_PI_2);
    assert_eq!(sector_index(&q, [1.0, 3.0]), 0);
    assert_eq!(sector_index(&q, [3.0, 1.0]), 6);
}

/// Deterministic pseudo-random numbers in [0, 1) (no RNG crate needed here).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn sectors_match_brute_force() {
    let w = room10_box();
    let mut rng = 7u64;
    for trial in 0..300 {
        let mut e = Exploration::new(&w);
        let keep = 0.02 + 0.5 * lcg(&mut rng);
        for i in 0..w.cells(0).len() {
            if lcg(&mut rng) > keep {
                e.mark_cell(0, i);
            }
        }
        // Poses inside and outside the room.
        let pose = Pose2::new(
            -2.0 + 14.0 * lcg(&mut rng),
            -2.0 + 14.0 * lcg(&mut rng),
            7.0 * lcg(&mut rng) - 3.5,
        );
        let mut want = [(10.0 * SQRT_2) as f32; 8];
        let mut best = [f64::INFINITY; 8];
        for (i, c) in w.cells(0).iter().enumerate() {
            if c.explorable && !e.is_explored(0, i) {
                let k = sector_index(&pose, c.center);
                let d = (c.center[0] - pose.x_m).hypot(c.center[1] - pose.y_m);
                if d < best[k] {
                    best[k] = d;
                    want[k] = d as f32;
                }
            }
        }
        let mut got = [0.0; 8];
        e.sector_distances(&w, 0, &pose, &mut got);
        for k in 0..8 {
            assert!(
                (got[k] - want[k]).abs() < 1e-4,
                "trial {trial} sector {k}: {got:?} vs {want:?}"
            );
        }
    }
}
