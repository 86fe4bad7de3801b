//! The kinematic lower bounds of SPEC.md: times that no planner can beat on the vehicle model and
//! the marking rule actually used.
//!
//! **The marking rule.** A cell counts as explored when its centre lies within the view radius
//! `r` of the vehicle's true position with no wall between. The square of every such cell lies
//! within `rho = r + c / sqrt(2)` of the path (`c` the cell size, 0.5 m), so the cells one path
//! of length `L` marks cover at most the area of the path's `rho`-tube, `2 rho L + pi rho^2`.
//! A search that must mark `A` square metres of cells therefore flies at least
//! `(A - pi rho^2) / (2 rho)`: the swath is `2 rho` wide (2.71 m at r = 1 m, 1.71 m at 0.5 m),
//! wider than `2 r` by more than a cell, as SPEC.md asks.
//!
//! **Transit.** Let rooms reach their thresholds (by true area) in some order. When room `a`
//! reaches its threshold the vehicle is inside `a` or within `r` of one of `a`'s doors (it just
//! marked a cell of `a`, and a wall hides every cell of `a` from outside but through a door).
//! Until it is within `r` of a room still short of its threshold, no cell it marks counts: that
//! stretch is pure transit, at least the shortest way through the doors from a door of `a` to a
//! door of such a room, less `2 r`. Splitting the path there costs one more end cap of the tube
//! (`pi rho^2 / (2 rho) = pi rho / 2` of length), so each leg adds `max(0, d - 2 r - pi rho / 2)`,
//! and the bound takes the best order of rooms (dynamic programming over the set of rooms done).
//! Door-to-door distances are straight segment-to-segment distances chained through shared
//! rooms: shorter than any path the body can fly, so the bound stays a bound.
//!
//! **Speed.** Every length is flown at most at the model's top ground speed
//! (`scoutflow_vehicle::top_ground_speed_mps`: v_diag, or more where the model overshoots).
//!
//! **N vehicles.** Their paths together mark the area: `sum L_v >= A / (2 rho) - N pi rho / 2`,
//! and the mission lasts at least the longest, so at least that over `N v`. For one vehicle the
//! transit legs are added, so the N-vehicle formula with N = 1 is the one-vehicle bound.

use scoutflow_map::geom::dist_point_segment;
use scoutflow_map::{CELL_SIZE_M, Map, Vec2};

use crate::World;

/// Rooms above which the best room order is not searched for (2^n states): the transit term
/// is then left out, which keeps the bound a bound.
pub const MAX_ORDER_ROOMS: usize = 20;

/// Fastest ground speed with body x and y limited separately and no overshoot: sqrt(2) x
/// `v_axis_mps`.
pub fn v_diag_mps(v_axis_mps: f64) -> f64 {
    std::f64::consts::SQRT_2 * v_axis_mps
}

/// The half-width of the widest swath the marking rule can mark: view radius plus half a cell's
/// diagonal, metres.
pub fn swath_radius_m(view_radius_m: f64) -> f64 {
    view_radius_m.max(0.0) + CELL_SIZE_M / std::f64::consts::SQRT_2
}

/// Least path length that marks `area_m2` of cells in `intervals` separate stretches, metres:
/// `max(0, A - intervals pi rho^2) / (2 rho)`.
pub fn sweep_length_m(area_m2: f64, view_radius_m: f64, intervals: usize) -> f64 {
    let rho = swath_radius_m(view_radius_m);
    let caps = intervals as f64 * std::f64::consts::PI * rho * rho;
    (area_m2 - caps).max(0.0) / (2.0 * rho)
}

/// Least time to sweep `area_m2` in one stretch at `v_max_mps`, seconds.
pub fn sweep_bound_s(area_m2: f64, view_radius_m: f64, v_max_mps: f64) -> f64 {
    sweep_length_m(area_m2, view_radius_m, 1) / v_max_mps
}

/// Cells of room `room` that must be explored for its area to reach `threshold`.
pub fn need_cells(world: &World, room: usize, threshold: f64) -> usize {
    let n = world.explorable_count(room);
    if threshold.is_nan() || threshold <= 0.0 {
        return 0;
    }
    let need = (threshold.min(1.0) * n as f64 - 1e-9).ceil();
    (need.max(0.0) as usize).min(n)
}

/// A mission's lower bound, with its parts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MissionBound {
    /// The bound, seconds.
    pub bound_s: f64,
    /// Of it, the sweep (the area every room must have marked), seconds.
    pub sweep_s: f64,
    /// Of it, the unavoidable transit, seconds.
    pub transit_s: f64,
    /// Vehicles it is for.
    pub vehicles: usize,
    /// Top ground speed it assumes, m/s.
    pub v_max_mps: f64,
    /// Swath width it assumes, metres (`2 rho`).
    pub swath_m: f64,
}

/// The lower bound of a search of every room of `world` to `threshold` (true area) by
/// `vehicles` vehicles flying at most `v_max_mps` (module docs).
pub fn mission_bound(
    world: &World,
    threshold: f64,
    v_max_mps: f64,
    vehicles: usize,
) -> MissionBound {
    let r = world.config().view_radius_m;
    let rho = swath_radius_m(r);
    let n = world.map().rooms.len();
    let cell_area = CELL_SIZE_M * CELL_SIZE_M;
    let need: Vec<usize> = (0..n)
        .map(|room| need_cells(world, room, threshold))
        .collect();
    let area: f64 = need.iter().map(|&k| k as f64 * cell_area).sum();
    let vehicles = vehicles.max(1);
    let sweep_len =
        (area / (2.0 * rho) - vehicles as f64 * std::f64::consts::PI * rho / 2.0).max(0.0);
    let transit_len = if vehicles == 1 {
        let d = room_door_distances(world.map());
        let todo: Vec<usize> = (0..n).filter(|&room| need[room] > 0).collect();
        best_transit_m(&d, &todo, 2.0 * r + std::f64::consts::PI * rho / 2.0)
    } else {
        0.0
    };
    let v = v_max_mps.max(1e-9);
    let nv = vehicles as f64 * v;
    MissionBound {
        bound_s: (sweep_len + transit_len) / nv,
        sweep_s: sweep_len / nv,
        transit_s: transit_len / nv,
        vehicles,
        v_max_mps,
        swath_m: 2.0 * rho,
    }
}

/// The least time for a vehicle at `from` to reach room `target` (to arrive, it must at least
/// see a cell of it: be inside, or within the view radius of one of its doors): the shortest
/// way through the doors, less the view radius, at `v_max_mps`.
pub fn transit_bound_s(world: &World, from: Vec2, target: usize, v_max_mps: f64) -> f64 {
    let map = world.map();
    if map.room_at(from) == Some(target) {
        return 0.0;
    }
    let Some(start_room) = map.room_at(from) else {
        return 0.0;
    };
    let doors = &map.doors;
    let m = doors.len();
    // Dijkstra over doors from the start point.
    let mut dist = vec![f64::INFINITY; m];
    for (i, d) in doors.iter().enumerate() {
        if d.rooms.contains(&start_room) {
            dist[i] = dist_point_segment(from, d.from, d.to);
        }
    }
    let dd = door_to_door(map);
    dijkstra_doors(&dd, &mut dist);
    let best = doors
        .iter()
        .enumerate()
        .filter(|(_, d)| d.rooms.contains(&target))
        .map(|(i, _)| dist[i])
        .fold(f64::INFINITY, f64::min);
    if best.is_infinite() {
        return f64::INFINITY;
    }
    (best - world.config().view_radius_m).max(0.0) / v_max_mps.max(1e-9)
}

/// Shortest way through the doors between any door of room a and any door of room b, metres
/// (0 when they share a door; infinite when no chain of doors joins them).
pub fn room_door_distances(map: &Map) -> Vec<Vec<f64>> {
    let n = map.rooms.len();
    let m = map.doors.len();
    let dd = door_to_door(map);
    let mut out = vec![vec![f64::INFINITY; n]; n];
    for (a, row) in out.iter_mut().enumerate() {
        row[a] = 0.0;
        let mut dist: Vec<f64> = (0..m)
            .map(|i| {
                if map.doors[i].rooms.contains(&a) {
                    0.0
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        dijkstra_doors(&dd, &mut dist);
        for (i, d) in map.doors.iter().enumerate() {
            for &b in &d.rooms {
                if b != a {
                    row[b] = row[b].min(dist[i]);
                }
            }
        }
    }
    out
}

/// Door-to-door distances for doors that share a room (infinite otherwise).
fn door_to_door(map: &Map) -> Vec<Vec<f64>> {
    let doors = &map.doors;
    (0..doors.len())
        .map(|i| {
            (0..doors.len())
                .map(|j| {
                    let (a, b) = (&doors[i], &doors[j]);
                    if i == j {
                        0.0
                    } else if a.rooms.iter().any(|r| b.rooms.contains(r)) {
                        segment_segment(a.from, a.to, b.from, b.to)
                    } else {
                        f64::INFINITY
                    }
                })
                .collect()
        })
        .collect()
}

/// Dijkstra on a dense graph: `dist` holds the sources' distances and ends with the shortest.
fn dijkstra_doors(w: &[Vec<f64>], dist: &mut [f64]) {
    let m = dist.len();
    let mut done = vec![false; m];
    for _ in 0..m {
        let Some(u) = (0..m)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        else {
            break;
        };
        done[u] = true;
        for v in 0..m {
            let alt = dist[u] + w[u][v];
            if alt < dist[v] {
                dist[v] = alt;
            }
        }
    }
}

/// The least total transit over every order of the rooms in `todo` (module docs): leg costs
/// `max(0, d - allowance)`, `d` from the room just done to the nearest room not yet done.
fn best_transit_m(d: &[Vec<f64>], todo: &[usize], allowance: f64) -> f64 {
    let k = todo.len();
    if k <= 1 || k > MAX_ORDER_ROOMS {
        return 0.0;
    }
    let full = (1usize << k) - 1;
    // leg[last][done-set]: the cost of the leg after `last` completes with `done` complete.
    let leg = |last: usize, done: usize| -> f64 {
        let nearest = (0..k)
            .filter(|&j| done & (1 << j) == 0)
            .map(|j| d[todo[last]][todo[j]])
            .fold(f64::INFINITY, f64::min);
        if nearest.is_infinite() {
            f64::INFINITY
        } else {
            (nearest - allowance).max(0.0)
        }
    };
    let mut f = vec![vec![f64::INFINITY; k]; 1 << k];
    for (i, row) in f.iter_mut().skip(1).enumerate() {
        let set = i + 1;
        if set.count_ones() == 1 {
            row[set.trailing_zeros() as usize] = 0.0;
        }
    }
    for set in 1..=full {
        for last in 0..k {
            let here = f[set][last];
            if set & (1 << last) == 0 || !here.is_finite() || set == full {
                continue;
            }
            let cost = here + leg(last, set);
            for next in (0..k).filter(|&j| set & (1 << j) == 0) {
                let slot = &mut f[set | (1 << next)][next];
                if cost < *slot {
                    *slot = cost;
                }
            }
        }
    }
    f[full].iter().copied().fold(f64::INFINITY, f64::min)
}

fn segment_segment(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2) -> f64 {
    if segments_cross(a0, a1, b0, b1) {
        return 0.0;
    }
    dist_point_segment(a0, b0, b1)
        .min(dist_point_segment(a1, b0, b1))
        .min(dist_point_segment(b0, a0, a1))
        .min(dist_point_segment(b1, a0, a1))
}

fn segments_cross(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2) -> bool {
    let cross =
        |o: Vec2, p: Vec2, q: Vec2| (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0]);
    let d1 = cross(b0, b1, a0);
    let d2 = cross(b0, b1, a1);
    let d3 = cross(a0, a1, b0);
    let d4 = cross(a0, a1, b1);
    (d1 * d2 < 0.0) && (d3 * d4 < 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WorldConfig;
    use scoutflow_map::parse_map;

    #[test]
    fn swath_and_sweep() {
        let rho = swath_radius_m(1.0);
        assert!((rho - (1.0 + 0.25 * std::f64::consts::SQRT_2)).abs() < 1e-12);
        // 100 m^2 at r = 1: (100 - pi rho^2) / (2 rho).
        let want = (100.0 - std::f64::consts::PI * rho * rho) / (2.0 * rho);
        assert!((sweep_length_m(100.0, 1.0, 1) - want).abs() < 1e-9);
        assert_eq!(sweep_length_m(1.0, 1.0, 1), 0.0);
    }

    fn line_of_rooms(n: usize) -> World {
        let mut s = String::from("name: line\nrooms:\n");
        for i in 0..n {
            s += &format!(
                "  - {{id: r{i}, min: [{}, 0], max: [{}, 4]}}\n",
                4 * i,
                4 * (i + 1)
            );
        }
        s += "doors:\n";
        for i in 0..n - 1 {
            s += &format!(
                "  - {{id: d{i}, rooms: [r{i}, r{}], center: [{}, 2], width_m: 1.2}}\n",
                i + 1,
                4 * (i + 1)
            );
        }
        s += "starts:\n  - {position: [2, 2]}\n";
        World::new(parse_map(&s, "test").unwrap(), WorldConfig::default())
    }

    #[test]
    fn door_distances_chain_through_rooms() {
        let w = line_of_rooms(4);
        let d = room_door_distances(w.map());
        assert_eq!(d[0][1], 0.0);
        assert!((d[0][2] - 4.0).abs() < 1e-9, "{}", d[0][2]);
        assert!((d[0][3] - 8.0).abs() < 1e-9, "{}", d[0][3]);
    }

    #[test]
    fn a_line_of_rooms_needs_no_transit_but_a_star_may() {
        // Along a line the best order walks it: no leg is pure transit.
        let w = line_of_rooms(4);
        let b = mission_bound(&w, 0.5, 0.7, 1);
        assert_eq!(b.transit_s, 0.0);
        // Leaves 10 m apart around a hub: after the hub is done, leaves far from each other.
        let d = vec![
            vec![0.0, 0.0, 0.0, 0.0],
            vec![0.0, 0.0, 10.0, 10.0],
            vec![0.0, 10.0, 0.0, 10.0],
            vec![0.0, 10.0, 10.0, 0.0],
        ];
        // Best: leaf, hub... no: any order has one leaf-to-leaf leg after the hub is done
        // except leaf, leaf (via the undone hub: 0), hub, leaf: the hub's leg to the last leaf
        // is 0 too. So 0.
        assert_eq!(best_transit_m(&d, &[0, 1, 2, 3], 1.0), 0.0);
        // With the hub needing no search, two of the three leaf-to-leaf legs remain.
        assert!((best_transit_m(&d, &[1, 2, 3], 1.0) - 18.0).abs() < 1e-9);
    }

    #[test]
    fn n_vehicles_share_the_sweep() {
        let w = line_of_rooms(2);
        let one = mission_bound(&w, 0.5, 0.7, 1);
        let four = mission_bound(&w, 0.5, 0.7, 4);
        assert!(four.bound_s < one.bound_s / 4.0 + 1e-9);
        assert!(four.bound_s >= 0.0);
    }

    #[test]
    fn transit_bound_goes_through_the_doors() {
        let w = line_of_rooms(3);
        // From (2, 2) in r0 to r2: to door d0 at x = 4 (2 m), on to d1 at x = 8 (4 m), less r.
        let t = transit_bound_s(&w, [2.0, 2.0], 2, 1.0);
        assert!((t - 5.0).abs() < 1e-9, "{t}");
        assert_eq!(transit_bound_s(&w, [2.0, 2.0], 0, 1.0), 0.0);
    }
}
