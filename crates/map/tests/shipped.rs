//! Every shipped map in `maps/` loads, and facts about each hold.

use std::path::{Path, PathBuf};

use scoutflow_map::{CELL_SIZE_M, Map, RoomKind, WallSource, load_map};

fn maps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps")
}

fn load(name: &str) -> Map {
    let path = maps_dir().join(name);
    match load_map(&path) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    }
}

fn shipped() -> Vec<(String, Map)> {
    let Ok(dir) = std::fs::read_dir(maps_dir()) else {
        panic!("cannot list {}", maps_dir().display());
    };
    let mut names: Vec<String> = dir
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".yaml"))
        .collect();
    names.sort();
    names.into_iter().map(|n| (n.clone(), load(&n))).collect()
}

fn ids(map: &Map, of: &[usize]) -> Vec<String> {
    of.iter().map(|&i| map.rooms[i].id.clone()).collect()
}

#[test]
fn every_shipped_map_loads() {
    let maps = shipped();
    let names: Vec<&str> = maps.iter().map(|(n, _)| n.as_str()).collect();
    for expected in [
        "case1-empty.yaml",
        "case1-one-obstacle.yaml",
        "case2-transit.yaml",
        "case3-four-rooms.yaml",
        "case3-four-rooms-obstacles.yaml",
        "case3-hall.yaml",
        "floor-12.yaml",
        "office-8.yaml",
    ] {
        assert!(
            names.contains(&expected),
            "{expected} missing from {names:?}"
        );
    }
    for (file, map) in &maps {
        assert_eq!(format!("{}.yaml", map.name), *file, "name matches the file");
        assert!(!map.starts.is_empty() && map.starts.len() <= 16);
        for r in &map.rooms {
            assert!(
                !map.explorable_cells(r.index).is_empty(),
                "{file}: {}",
                r.id
            );
        }
    }
}

/// Start poses are well clear: a metre from every wall surface and obstacle.
#[test]
fn starts_are_well_clear() {
    for (file, map) in shipped() {
        for (i, s) in map.starts.iter().enumerate() {
            let c = map.hazard_clearance_m(s.position);
            assert!(c >= 1.0, "{file}: start {i} clearance {c}");
        }
    }
}

/// Whether a transit path of 0.5 m cells crosses `door` keeping `clearance_m` from every wall
/// and obstacle: some pair of cells, one each side of the door's line, has both centres clear.
fn door_fits(map: &Map, door: &scoutflow_map::Door, clearance_m: f64) -> bool {
    let vertical = (door.from[0] - door.to[0]).abs() < 1e-9;
    let (along, across) = if vertical { (1, 0) } else { (0, 1) };
    let line = door.from[across];
    let first = ((door.from[along] - 0.25) / CELL_SIZE_M).ceil() as i64;
    let last = ((door.to[along] - 0.25) / CELL_SIZE_M).floor() as i64;
    (first..=last).any(|k| {
        let s = k as f64 * CELL_SIZE_M + 0.25;
        [-0.25, 0.25].iter().all(|off| {
            let mut p = [0.0; 2];
            p[along] = s;
            p[across] = line + off;
            map.hazard_clearance_m(p) >= clearance_m - 1e-9
        })
    })
}

/// Every door is at least 1.5 m wide and a transit path keeping 0.5 m clearance fits through.
#[test]
fn a_transit_path_with_half_metre_clearance_fits_through_every_door() {
    for (file, map) in shipped() {
        for d in &map.doors {
            let width = (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]);
            assert!(width >= 1.5 - 1e-9, "{file}: door {} is {width} m", d.id);
            assert!(
                door_fits(&map, d, 0.5),
                "{file}: no 0.5 m-clear path through {}",
                d.id
            );
        }
    }
}

/// The check above has teeth: in a 1.2 m door from y = 4.4 to 5.6 the best cell centres,
/// y = 4.75 and 5.25 at 0.25 m either side of the wall line, are hypot(0.35, 0.25) - 0.05 =
/// 0.38 m from a jamb; a 1.5 m door leaves a 0.52 m band that always holds a cell centre.
#[test]
fn door_fit_check_refuses_a_narrow_door() {
    let text = |width: f64, y: f64| {
        format!(
            "name: t\nrooms:\n  - {{id: a, min: [0, 0], max: [10, 10]}}\n  - {{id: b, min: [10, 0], max: [20, 10]}}\n\
             doors:\n  - {{id: d, rooms: [a, b], center: [10, {y}], width_m: {width}}}\nstarts:\n  - {{position: [5, 5]}}\n"
        )
    };
    let fits = |width: f64, y: f64| {
        let map = scoutflow_map::parse_map(&text(width, y), "t.yaml").unwrap();
        door_fits(&map, &map.doors[0], 0.5)
    };
    assert!(!fits(1.2, 5.0));
    assert!(fits(1.5, 5.0));
    assert!(fits(1.5, 5.25));
    assert!(fits(1.5, 5.1));
}

/// Rooms of the larger maps are 4 m x 4 m to 10 m x 10 m; narrower sub-maps are corridors of
/// kind general.
#[test]
fn room_sizes() {
    for (file, map) in shipped() {
        for r in &map.rooms {
            let [w, h] = r.size();
            assert!(w <= 10.0 && h <= 10.0, "{file}: {}", r.id);
            if w.min(h) < 4.0 {
                assert_eq!(r.kind, RoomKind::General, "{file}: {} is narrow", r.id);
            }
        }
    }
}

#[test]
fn case1_rooms() {
    let empty = load("case1-empty.yaml");
    assert_eq!(empty.rooms.len(), 1);
    assert_eq!(empty.rooms[0].kind, RoomKind::Empty);
    assert_eq!(empty.walls.len(), 4);
    assert_eq!(empty.explorable_cells(0).len(), 400);
    assert_eq!(empty.adjacency, vec![Vec::<usize>::new()]);

    let one = load("case1-one-obstacle.yaml");
    assert_eq!(one.rooms[0].kind, RoomKind::OneObstacle);
    assert_eq!(
        one.obstacles[0].polygon,
        vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]
    );
    // The 2 m x 2 m box covers 4 x 4 cell centres.
    assert_eq!(one.explorable_cells(0).len(), 400 - 16);
}

#[test]
fn case2_transit_passes_through_another_room() {
    let map = load("case2-transit.yaml");
    assert_eq!(map.rooms.len(), 4);
    let from = map.room_index("sub-map-1").unwrap();
    let to = map.room_index("sub-map-2").unwrap();
    assert_eq!(map.rooms[from].min, [0.0, 10.0], "sub-map 1 is upper left");
    assert_eq!(map.rooms[to].min, [10.0, 0.0], "sub-map 2 is lower right");
    assert_eq!(map.room_at(map.starts[0].position), Some(from));
    assert!(!map.adjacency[from].contains(&to));
    assert_eq!(ids(&map, &map.adjacency[from]), vec!["upper-right"]);
    assert_eq!(
        ids(&map, &map.adjacency[to]),
        vec!["upper-right", "lower-left"]
    );
}

#[test]
fn case3a_is_a_ring_of_four_rooms() {
    let map = load("case3-four-rooms.yaml");
    assert_eq!(map.rooms.len(), 4);
    assert_eq!(
        map.adjacency,
        vec![vec![1, 2], vec![0, 3], vec![0, 3], vec![1, 2]]
    );
    assert_eq!(map.room_at(map.starts[0].position), Some(0));
    assert_eq!(map.starts.len(), 8);
    // Hand count: r0 6 pieces (two doors in its edges), r1 4, r2 4, r3 2 (both shared edges
    // belong to lower indices).
    assert_eq!(map.walls.len(), 16);
    for d in &map.doors {
        let w = (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]);
        assert!((1.0..=1.5).contains(&w));
    }
    assert!(map.rooms.iter().all(|r| r.kind == RoomKind::Empty));
}

#[test]
fn case3b_hall_is_one_open_space_plus_a_room() {
    let map = load("case3-hall.yaml");
    assert_eq!(map.rooms.len(), 3);
    assert_eq!(map.adjacency, vec![vec![1], vec![0, 2], vec![1]]);
    // No wall on x = 10 between the hall's halves; the room's left edge stays.
    let on_split = |w: &&scoutflow_map::Wall| w.from[0] == 10.0 && w.to[0] == 10.0;
    let split: Vec<_> = map.walls.iter().filter(on_split).collect();
    assert_eq!(split.len(), 1);
    assert_eq!((split[0].from, split[0].to), ([10.0, 10.0], [10.0, 20.0]));
    assert_eq!(split[0].source, WallSource::RoomEdge(2));
    assert_eq!(map.walls.len(), 10);
    assert_eq!(map.hazard_clearance_m([10.0, 5.0]), 4.95);
}

#[test]
fn case3c_has_two_obstacle_rooms() {
    let map = load("case3-four-rooms-obstacles.yaml");
    assert_eq!(
        map.adjacency,
        vec![vec![1, 2], vec![0, 3], vec![0, 3], vec![1, 2]]
    );
    let kinds: Vec<RoomKind> = map.rooms.iter().map(|r| r.kind).collect();
    use RoomKind::{Empty, OneObstacle};
    assert_eq!(kinds, vec![Empty, OneObstacle, OneObstacle, Empty]);
    assert_eq!(map.obstacles.len(), 2);
    for r in &map.rooms {
        let inside = map
            .obstacles
            .iter()
            .filter(|o| r.contains(o.polygon[0]))
            .count();
        assert_eq!(inside, usize::from(r.kind == OneObstacle), "{}", r.id);
    }
    assert_eq!(map.explorable_cells(1).len(), 384);
}

#[test]
fn office_and_floor() {
    let office = load("office-8.yaml");
    let offices = office.rooms.iter().filter(|r| r.id.starts_with("office-"));
    assert_eq!(offices.count(), 8);
    assert_eq!(office.rooms.len(), 10);
    assert_eq!(office.starts.len(), 8);
    assert_eq!(office.obstacles.len(), 4);

    let floor = load("floor-12.yaml");
    let corridors = floor.rooms.iter().filter(|r| r.kind == RoomKind::General);
    assert_eq!(corridors.count(), 7, "six corridor sub-maps and n4");
    assert_eq!(floor.rooms.len(), 18);
    assert!(floor.starts.len() >= 8);
    // Each middle room opens to both corridors.
    let a_west = floor.room_index("a-west").unwrap();
    let b_west = floor.room_index("b-west").unwrap();
    let m1 = floor.room_index("m1").unwrap();
    assert!(floor.adjacency[m1].contains(&a_west) && floor.adjacency[m1].contains(&b_west));
}

/// The fleet maps (`maps/fleet/`, for fleets of up to 64): each loads with 17 to 64 start poses,
/// every start at least 0.6 m from every wall and obstacle (the body radius 0.15 m plus the
/// search's safe distance 0.45 m) and 0.8 m from every other start.
#[test]
fn fleet_maps_hold_their_fleets() {
    let dir = maps_dir().join("fleet");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no map in {}", dir.display());
    for f in files {
        let map = load_map(&f).unwrap_or_else(|e| panic!("{e}"));
        let n = map.starts.len();
        assert!((17..=64).contains(&n), "{}: {n} starts", f.display());
        for (i, s) in map.starts.iter().enumerate() {
            let c = map.hazard_clearance_m(s.position);
            assert!(c >= 0.6, "{}: start {i} clearance {c}", f.display());
            for (j, t) in map.starts.iter().enumerate().skip(i + 1) {
                let d = (s.position[0] - t.position[0]).hypot(s.position[1] - t.position[1]);
                assert!(
                    d >= 0.8 - 1e-9,
                    "{}: starts {i} and {j} {d} m apart",
                    f.display()
                );
            }
        }
    }
}
