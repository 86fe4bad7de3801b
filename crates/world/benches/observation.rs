//! One search observation in the Case 1 rooms (10 m x 10 m, 0.1 m walls), empty and with the
//! central 2 m x 2 m box, with the exploration partly done (a short path marked seen).
//! Goal: at most 5 us per observation on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use scoutflow_map::{Map, Obstacle, Room, RoomKind, StartPose, Vec2, Wall, WallSource};
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_world::{Exploration, World, WorldConfig, search_observation};
use std::hint::black_box;

fn case1(obstacle: bool) -> World {
    let c = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
    let walls = (0..4)
        .map(|k| Wall {
            from: c[k],
            to: c[(k + 1) % 4],
            source: WallSource::RoomEdge(0),
        })
        .collect();
    let obstacles = if obstacle {
        vec![Obstacle {
            id: "box".into(),
            polygon: vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]],
        }]
    } else {
        vec![]
    };
    let map = Map {
        name: "case1".into(),
        description: String::new(),
        wall_thickness_m: 0.1,
        max_room_size_m: 10.0,
        rooms: vec![Room {
            index: 0,
            id: "r0".into(),
            min: [0.0, 0.0],
            max: [10.0, 10.0],
            kind: if obstacle {
                RoomKind::OneObstacle
            } else {
                RoomKind::Empty
            },
        }],
        walls,
        obstacles,
        doors: vec![],
        adjacency: vec![vec![]],
        starts: vec![StartPose {
            position: [1.0, 1.0],
            yaw_rad: 0.0,
        }],
    };
    World::new(map, WorldConfig::default())
}

/// Marks seen along a lawnmower stripe y = 1 and back along y = 3 (x 1..9, every 0.1 m).
fn partly_explored(world: &World) -> Exploration {
    let mut e = Exploration::new(world);
    for i in 0..=80 {
        let x = 1.0 + 0.1 * i as f64;
        e.mark_seen(world, [x, 1.0]);
        e.mark_seen(world, [10.0 - x, 3.0]);
    }
    e
}

fn bench(c: &mut Criterion) {
    let vel = BodyVelocity::new(0.3, 0.1, 0.05);
    let poses: [(&str, Pose2); 3] = [
        ("start", Pose2::new(1.5, 3.0, 0.4)),
        ("centre-ish", Pose2::new(2.5, 7.0, 2.0)),
        ("corner", Pose2::new(9.0, 9.0, -2.5)),
    ];
    for (name, obstacle) in [("empty", false), ("one-obstacle", true)] {
        let world = case1(obstacle);
        let exploration = partly_explored(&world);
        for (pname, pose) in &poses {
            c.bench_function(&format!("search_observation/{name}/{pname}"), |b| {
                b.iter(|| {
                    search_observation(
                        black_box(&world),
                        &exploration,
                        0,
                        black_box(pose),
                        &vel,
                        &[],
                    )
                })
            });
        }
        let start = poses[0].1;
        c.bench_function(&format!("hazard_rays36/{name}"), |b| {
            let mut out = [0.0f32; 36];
            b.iter(|| world.hazard_rays(black_box(&start), &[], 6.0, &mut out))
        });
        c.bench_function(&format!("sector_distances/{name}/start"), |b| {
            let mut out = [0.0f32; 8];
            b.iter(|| exploration.sector_distances(&world, 0, black_box(&start), &mut out))
        });
        // The same with the exploration nearly done (few cells left: long R-tree walks).
        let mut late = partly_explored(&world);
        for j in 0..=8 {
            for i in 0..=80 {
                let y = 5.0 + 0.5 * j as f64;
                late.mark_seen(&world, [1.0 + 0.1 * i as f64, y.min(9.0)]);
            }
        }
        let pose = Pose2::new(5.0, 2.0, 1.0);
        c.bench_function(&format!("search_observation/{name}/late"), |b| {
            b.iter(|| search_observation(black_box(&world), &late, 0, black_box(&pose), &vel, &[]))
        });
        let others: Vec<Vec2> = vec![[3.0, 3.0], [7.0, 8.0], [8.0, 2.0]];
        c.bench_function(&format!("search_observation/{name}/swarm3"), |b| {
            b.iter(|| {
                search_observation(
                    black_box(&world),
                    &exploration,
                    0,
                    black_box(&poses[0].1),
                    &vel,
                    &others,
                )
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
