//! Writes a demo map-management view (four rooms, one UAV part-way through its search, a
//! transit sub-map to the lower-right room) and a demo chart.
//!
//! `cargo run -p scoutflow-render --example scene -- OUT.png [CHART.png] [PX_PER_M]`

use std::f64::consts::PI;

use scoutflow_map::{CELL_SIZE_M, Door, Map, Obstacle, Room, RoomKind, Vec2, Wall, WallSource};
use scoutflow_msg::Pose2;
use scoutflow_render::{
    CellMark, CellState, Chart, MapScene, PathMark, Series, VehicleMark, render_chart, render_map,
};

fn room(index: usize, min: Vec2) -> Room {
    Room {
        index,
        id: format!("r{index}"),
        min,
        max: [min[0] + 10.0, min[1] + 10.0],
        kind: RoomKind::Empty,
    }
}

fn wall(from: Vec2, to: Vec2) -> Wall {
    Wall {
        from,
        to,
        source: WallSource::Extra("demo".into()),
    }
}

/// Four 10 m rooms in a square (r0 upper left, r1 upper right, r2 lower left, r3 lower right),
/// doors 1 m wide, a central wall in r1 and a box in r3.
fn four_rooms() -> Map {
    let walls = vec![
        wall([0.0, 0.0], [20.0, 0.0]),
        wall([20.0, 0.0], [20.0, 20.0]),
        wall([20.0, 20.0], [0.0, 20.0]),
        wall([0.0, 20.0], [0.0, 0.0]),
        // x = 10 with doors at y = 5 and y = 15; y = 10 with doors at x = 5 and x = 15.
        wall([10.0, 0.0], [10.0, 4.5]),
        wall([10.0, 5.5], [10.0, 14.5]),
        wall([10.0, 15.5], [10.0, 20.0]),
        wall([0.0, 10.0], [4.5, 10.0]),
        wall([5.5, 10.0], [14.5, 10.0]),
        wall([15.5, 10.0], [20.0, 10.0]),
        wall([15.0, 13.0], [15.0, 17.0]),
    ];
    let door = |id: &str, rooms: [usize; 2], from: Vec2, to: Vec2| Door {
        id: id.into(),
        rooms,
        from,
        to,
    };
    Map {
        name: "four-rooms".into(),
        description: "demo".into(),
        wall_thickness_m: 0.1,
        max_room_size_m: 10.0,
        rooms: vec![
            room(0, [0.0, 10.0]),
            room(1, [10.0, 10.0]),
            room(2, [0.0, 0.0]),
            room(3, [10.0, 0.0]),
        ],
        walls,
        obstacles: vec![Obstacle {
            id: "box".into(),
            polygon: vec![[14.0, 4.0], [16.0, 4.0], [16.0, 6.0], [14.0, 6.0]],
        }],
        doors: vec![
            door("d01", [0, 1], [10.0, 14.5], [10.0, 15.5]),
            door("d02", [0, 2], [4.5, 10.0], [5.5, 10.0]),
            door("d13", [1, 3], [14.5, 10.0], [15.5, 10.0]),
            door("d23", [2, 3], [10.0, 4.5], [10.0, 5.5]),
        ],
        adjacency: vec![vec![1, 2], vec![0, 3], vec![0, 3], vec![1, 2]],
        starts: vec![],
    }
}

fn inside(poly: &[Vec2], p: Vec2) -> bool {
    (0..poly.len()).all(|k| {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
    })
}

/// Distance along the ray from `o` in direction `d` (unit) to segment a-b, if it hits.
fn ray_hit(o: Vec2, d: Vec2, a: Vec2, b: Vec2) -> Option<f64> {
    let e = [b[0] - a[0], b[1] - a[1]];
    let den = d[0] * e[1] - d[1] * e[0];
    if den.abs() < 1e-12 {
        return None;
    }
    let w = [a[0] - o[0], a[1] - o[1]];
    let t = (w[0] * e[1] - w[1] * e[0]) / den;
    let u = (w[0] * d[1] - w[1] * d[0]) / den;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first() else {
        return Err("usage: scene OUT.png [CHART.png]".into());
    };
    let map = four_rooms();
    // A lawnmower flown through the top of r0, ending at the current pose.
    let path: Vec<Vec2> = vec![
        [1.0, 19.0],
        [9.0, 19.0],
        [9.0, 17.0],
        [1.0, 17.0],
        [1.0, 15.0],
        [5.0, 15.0],
        [5.0, 13.5],
    ];
    let pose = Pose2::new(5.0, 13.5, -PI / 2.0);
    let seen = |c: Vec2| {
        path.windows(2).any(|s| {
            (0..=40).any(|k| {
                let t = f64::from(k) / 40.0;
                let p = [
                    s[0][0] + t * (s[1][0] - s[0][0]),
                    s[0][1] + t * (s[1][1] - s[0][1]),
                ];
                (p[0] - c[0]).hypot(p[1] - c[1]) <= 1.0
            })
        })
    };
    let mut cells = Vec::new();
    for r in &map.rooms {
        for i in 0..20 {
            for j in 0..20 {
                let center = [
                    r.min[0] + CELL_SIZE_M * (f64::from(i) + 0.5),
                    r.min[1] + CELL_SIZE_M * (f64::from(j) + 0.5),
                ];
                let state = if map.obstacles.iter().any(|o| inside(&o.polygon, center)) {
                    CellState::Blocked
                } else if r.index == 0 && seen(center) {
                    CellState::Explored
                } else {
                    CellState::Unexplored
                };
                cells.push(CellMark { center, state });
            }
        }
    }
    // Transit sub-map: down through door d02, then right through d23 into r3.
    let mut transit: Vec<Vec2> = (0..16)
        .map(|k| [5.25, 12.75 - 0.5 * f64::from(k)])
        .collect();
    transit.extend((1..13).map(|k| [5.25 + 0.5 * f64::from(k), 5.25]));
    // 36 hazard rays clipped to 6 m; 8 exploration rays to the nearest unexplored cell of r0.
    let segments: Vec<(Vec2, Vec2)> = map
        .walls
        .iter()
        .map(|w| (w.from, w.to))
        .chain(map.obstacles.iter().flat_map(|o| {
            (0..o.polygon.len()).map(|k| (o.polygon[k], o.polygon[(k + 1) % o.polygon.len()]))
        }))
        .collect();
    let o = pose.position();
    let hazard_ray_ends = (0..36)
        .map(|k| {
            let a = pose.yaw_rad + f64::from(k) * PI / 18.0;
            let d = [a.cos(), a.sin()];
            let t = segments
                .iter()
                .filter_map(|&(p, q)| ray_hit(o, d, p, q))
                .fold(6.0, f64::min);
            [o[0] + t * d[0], o[1] + t * d[1]]
        })
        .collect();
    let exploration_ray_ends = (0..8)
        .filter_map(|k| {
            let mid = pose.yaw_rad + f64::from(k) * PI / 4.0;
            cells
                .iter()
                .filter(|c| c.state == CellState::Unexplored && map.rooms[0].contains(c.center))
                .filter(|c| {
                    let b = (c.center[1] - o[1]).atan2(c.center[0] - o[0]) - mid;
                    b.sin().atan2(b.cos()).abs() <= PI / 8.0
                })
                .map(|c| c.center)
                .min_by(|a, b| {
                    (a[0] - o[0])
                        .hypot(a[1] - o[1])
                        .total_cmp(&(b[0] - o[0]).hypot(b[1] - o[1]))
                })
        })
        .collect();
    let explored = cells
        .iter()
        .filter(|c| c.state == CellState::Explored)
        .count();
    let scene = MapScene {
        map: &map,
        cells,
        transit_cells: transit,
        vehicles: vec![VehicleMark {
            pose,
            body_radius_m: 0.3,
            view_radius_m: 1.0,
            exploration_ray_ends,
            hazard_ray_ends,
            label: "uav0".into(),
        }],
        paths: vec![PathMark {
            points: path.clone(),
            color: 0,
        }],
        title: format!(
            "four-rooms, t = 61.0 s: r0 {:.0} % searched, transit to r3",
            100.0 * explored as f64 / 400.0
        ),
        px_per_m: args.get(2).map_or(Ok(32.0), |s| s.parse())?,
    };
    std::fs::write(out, render_map(&scene)?)?;
    if let Some(chart_out) = args.get(1) {
        let measured = (0..=80)
            .map(|i| {
                let t = 0.05 * f64::from(i);
                [
                    t,
                    0.5 * (1.0 - (-2.5 * t).exp() * (1.0 + 0.8 * (6.0 * t).sin())),
                ]
            })
            .collect();
        let chart = Chart {
            title: "Step response, body x velocity (iris model)".into(),
            x_label: "time (s)".into(),
            y_label: "velocity (m/s)".into(),
            series: vec![
                Series {
                    label: "measured".into(),
                    points: measured,
                    dashed: false,
                },
                Series {
                    label: "setpoint".into(),
                    points: vec![[0.0, 0.5], [4.0, 0.5]],
                    dashed: true,
                },
            ],
            size_px: (640, 400),
        };
        std::fs::write(chart_out, render_chart(&chart)?)?;
    }
    Ok(())
}
