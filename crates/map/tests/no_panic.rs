//! Whatever the input, the loader answers with a map or an error, and never panics.

use proptest::prelude::*;
use scoutflow_map::{
    DoorSpec, Map, MapError, MapSpec, ObstacleSpec, RoomKind, RoomSpec, ShapeSpec, StartPoseSpec,
    WallSpec, parse_map,
};

/// Numbers of every sort: ordinary, on the grid, zero, huge, infinite, NaN.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (-40i32..40).prop_map(|k| f64::from(k) * 0.5),
        2 => -50.0..50.0f64,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e308),
        1 => Just(0.0),
    ]
}

fn point() -> impl Strategy<Value = [f64; 2]> {
    [number(), number()]
}

fn id() -> impl Strategy<Value = String> {
    prop_oneof![Just(String::new()), (0u8..5).prop_map(|k| format!("r{k}"))]
}

fn spec() -> impl Strategy<Value = MapSpec> {
    let room = (id(), point(), point()).prop_map(|(id, min, max)| RoomSpec {
        id,
        min,
        max,
        kind: RoomKind::Empty,
    });
    let door =
        (id(), id(), id(), point(), number()).prop_map(|(id, a, b, center, width_m)| DoorSpec {
            id,
            rooms: [a, b],
            center,
            width_m,
        });
    let shape = prop_oneof![
        (point(), point(), number()).prop_map(|(center, size, yaw_rad)| ShapeSpec::Box {
            center,
            size,
            yaw_rad
        }),
        prop::collection::vec(point(), 0..7).prop_map(|points| ShapeSpec::Polygon { points }),
    ];
    let obstacle = (id(), shape).prop_map(|(id, shape)| ObstacleSpec { id, shape });
    let wall = (id(), point(), point()).prop_map(|(id, from, to)| WallSpec { id, from, to });
    let start =
        (point(), number()).prop_map(|(position, yaw_rad)| StartPoseSpec { position, yaw_rad });
    (
        (number(), number()),
        prop::collection::vec(room, 0..6),
        prop::collection::vec(door, 0..6),
        prop::collection::vec(obstacle, 0..4),
        prop::collection::vec(wall, 0..3),
        prop::collection::vec(start, 0..20),
    )
        .prop_map(|((t, s), rooms, doors, obstacles, walls, starts)| MapSpec {
            name: "fuzz".into(),
            description: String::new(),
            wall_thickness_m: t,
            max_room_size_m: s,
            rooms,
            walls,
            obstacles,
            doors,
            starts,
        })
}

/// Every number of a spec, in a fixed order, for `perturb`.
fn numbers(spec: &mut MapSpec) -> Vec<&mut f64> {
    let mut out: Vec<&mut f64> = vec![&mut spec.wall_thickness_m, &mut spec.max_room_size_m];
    for r in &mut spec.rooms {
        out.extend(r.min.iter_mut().chain(r.max.iter_mut()));
    }
    for d in &mut spec.doors {
        out.extend(d.center.iter_mut());
        out.push(&mut d.width_m);
    }
    for o in &mut spec.obstacles {
        match &mut o.shape {
            ShapeSpec::Box {
                center,
                size,
                yaw_rad,
            } => {
                out.extend(center.iter_mut().chain(size.iter_mut()));
                out.push(yaw_rad);
            }
            ShapeSpec::Polygon { points } => out.extend(points.iter_mut().flatten()),
        }
    }
    for s in &mut spec.starts {
        out.extend(s.position.iter_mut());
        out.push(&mut s.yaw_rad);
    }
    out
}

/// A shipped map with its `k`-th number (modulo the count) set to `v`.
fn perturb(file: &str, k: usize, v: f64) -> MapSpec {
    let mut spec: MapSpec = match serde_yaml_ng::from_str(file) {
        Ok(s) => s,
        Err(e) => panic!("a shipped map does not parse: {e}"),
    };
    let mut slots = numbers(&mut spec);
    let n = slots.len();
    *slots[k % n] = v;
    spec
}

const SHIPPED: [&str; 3] = [
    include_str!("../../../maps/case3-four-rooms-obstacles.yaml"),
    include_str!("../../../maps/case3-hall.yaml"),
    include_str!("../../../maps/office-8.yaml"),
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn from_spec_never_panics(spec in spec()) {
        match Map::from_spec(spec, "fuzz.yaml") {
            Ok(map) => {
                prop_assert!(!map.rooms.is_empty());
                prop_assert!(!map.starts.is_empty() && map.starts.len() <= 16);
            }
            Err(MapError::Invalid { problems, .. }) => {
                prop_assert!(!problems.is_empty());
            }
            Err(e) => prop_assert!(false, "unexpected error kind: {e}"),
        }
    }

    #[test]
    fn one_bad_number_in_a_good_map_never_panics(f in 0usize..3, k in 0usize..400, v in number()) {
        let spec = perturb(SHIPPED[f], k, v);
        match Map::from_spec(spec, "perturbed.yaml") {
            Ok(map) => prop_assert!(!map.walls.is_empty()),
            Err(e) => {
                prop_assert!(!e.problems().is_empty(), "{e}");
                prop_assert_eq!(e.to_string().lines().count(), e.problems().len());
            }
        }
    }

    #[test]
    fn parse_map_never_panics_on_any_text(text in ".{0,200}") {
        let _ = parse_map(&text, "fuzz.yaml");
    }

    #[test]
    fn parse_map_never_panics_on_a_damaged_map(cut in 0usize..2000, junk in "[\\[\\]{}:, a-z0-9.-]{0,8}") {
        let text = include_str!("../../../maps/case3-four-rooms.yaml");
        let mut at = cut.min(text.len());
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        let damaged = format!("{}{}{}", &text[..at], junk, &text[at..]);
        if let Err(e) = parse_map(&damaged, "damaged.yaml") {
            prop_assert!(e.to_string().starts_with("damaged.yaml"));
        }
    }
}
