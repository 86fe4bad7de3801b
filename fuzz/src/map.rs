//! Map files (`scoutflow_map::parse_map`): what a map that loads promises, and a second parse of
//! its serialized form.

use std::collections::BTreeSet;

use scoutflow_map::{
    CELL_SIZE_M, MAX_ELEMENTS, MAX_ROOM_SIZE_LIMIT_M, MAX_STARTS, MAX_WALL_THICKNESS_M, Map,
    MapError, MapSpec, START_CLEARANCE_M, WallSource, parse_map,
};

/// The name the fuzz inputs are parsed under.
pub const SOURCE: &str = "fuzz.yaml";

/// The largest `cells x hazards` product for which the harness lists a map's explorable cells
/// (each cell is tested against every wall and obstacle); larger maps are checked without it,
/// so that one input stays well under a millisecond.
pub const CELL_WORK_BUDGET: usize = 200_000;

/// Tolerance of the map crate's geometric checks (`geom::EPS`).
const EPS: f64 = 1e-6;

/// Parses `text` and checks the result; then parses the YAML serialization of the file's
/// `MapSpec` again and checks that it gives the same map, or the same problems.
pub fn parse_and_check(text: &str) {
    let first = parse_map(text, SOURCE);
    match &first {
        Ok(map) => invariants(map),
        Err(e) => refusal(e, text),
    }
    let Ok(spec) = serde_yaml_ng::from_str::<MapSpec>(text) else {
        return;
    };
    let yaml = serde_yaml_ng::to_string(&spec).expect("a parsed MapSpec serializes");
    let spec2: MapSpec = serde_yaml_ng::from_str(&yaml)
        .unwrap_or_else(|e| panic!("the serialized MapSpec does not parse: {e}\n{yaml}"));
    assert_eq!(
        format!("{spec:?}"),
        format!("{spec2:?}"),
        "MapSpec changed through YAML:\n{yaml}"
    );
    let second = parse_map(&yaml, SOURCE);
    match (&first, &second) {
        (Ok(a), Ok(b)) => assert_eq!(format!("{a:?}"), format!("{b:?}"), "second parse differs"),
        (
            Err(MapError::Invalid { problems: a, .. }),
            Err(MapError::Invalid { problems: b, .. }),
        ) => {
            assert_eq!(a, b, "second parse gives other problems")
        }
        (a, b) => panic!("first parse {a:?}, second parse {b:?}"),
    }
}

/// A refusal names the file; a syntax error a position in the text (or none); an invalid map
/// at least one problem, each with an element and a reason.
fn refusal(e: &MapError, text: &str) {
    assert_eq!(e.file(), SOURCE);
    let shown = e.to_string();
    assert!(shown.starts_with(SOURCE), "{shown}");
    match e {
        MapError::Syntax { line, column, .. } => {
            let lines = crate::yaml_lines(text);
            assert!(*line <= lines + 1, "line {line} of a {lines}-line text");
            assert!(*line > 0 || *column == 0);
        }
        MapError::Invalid { problems, .. } => {
            assert!(!problems.is_empty(), "refused without a problem");
            for p in problems {
                assert!(!p.element.is_empty() && !p.reason.is_empty(), "{p:?}");
            }
        }
        MapError::Io { .. } => panic!("parse_map gave an I/O error"),
    }
}

fn finite(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

fn on_grid(v: f64) -> bool {
    (v / CELL_SIZE_M).round() * CELL_SIZE_M == v
}

fn distinct<'a>(what: &str, ids: impl Iterator<Item = &'a str>) {
    let mut seen = BTreeSet::new();
    for id in ids {
        assert!(!id.is_empty(), "{what} with an empty id");
        assert!(seen.insert(id), "{what} id {id:?} twice");
    }
}

/// Every rule of `maps/README.md` that a validated map can be checked against from outside.
pub fn invariants(m: &Map) {
    let n = m.rooms.len();
    assert!((1..=MAX_ELEMENTS).contains(&n), "{n} rooms");
    assert!(m.doors.len() <= MAX_ELEMENTS && m.obstacles.len() <= MAX_ELEMENTS);
    assert!(!m.name.trim().is_empty());
    let t = m.wall_thickness_m;
    assert!(
        t.is_finite() && t > 0.0 && t < MAX_WALL_THICKNESS_M,
        "wall thickness {t}"
    );
    let max_side = m.max_room_size_m;
    assert!(
        max_side.is_finite() && max_side > 0.0 && max_side <= MAX_ROOM_SIZE_LIMIT_M,
        "max_room_size_m {max_side}"
    );

    distinct("room", m.rooms.iter().map(|r| r.id.as_str()));
    distinct("door", m.doors.iter().map(|d| d.id.as_str()));
    distinct("obstacle", m.obstacles.iter().map(|o| o.id.as_str()));
    for (i, r) in m.rooms.iter().enumerate() {
        assert_eq!(r.index, i);
        assert!(finite(r.min) && finite(r.max), "room {i} not finite");
        for k in 0..2 {
            assert!(r.min[k] < r.max[k], "room {i}: min not below max");
            assert!(
                on_grid(r.min[k]) && on_grid(r.max[k]),
                "room {i} off the grid"
            );
        }
        let [w, h] = r.size();
        assert!(
            w <= max_side + EPS && h <= max_side + EPS,
            "room {i} is {w} x {h}"
        );
        for other in &m.rooms[..i] {
            let lo = [r.min[0].max(other.min[0]), r.min[1].max(other.min[1])];
            let hi = [r.max[0].min(other.max[0]), r.max[1].min(other.max[1])];
            assert!(
                !(hi[0] - lo[0] > EPS && hi[1] - lo[1] > EPS),
                "rooms {} and {i} overlap",
                other.index
            );
        }
    }

    let mut from_doors: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    for d in &m.doors {
        let [a, b] = d.rooms;
        assert!(
            a < n && b < n && a != b,
            "door {:?} joins {a} and {b}",
            d.id
        );
        assert!(finite(d.from) && finite(d.to));
        from_doors[a].insert(b);
        from_doors[b].insert(a);
    }
    assert_eq!(m.adjacency.len(), n);
    for (i, adj) in m.adjacency.iter().enumerate() {
        let want: Vec<usize> = from_doors[i].iter().copied().collect();
        assert_eq!(
            adj, &want,
            "adjacency of room {i} is not what the doors say"
        );
    }
    let mut reached = vec![false; n];
    let mut stack = vec![0];
    reached[0] = true;
    while let Some(r) = stack.pop() {
        for &s in &m.adjacency[r] {
            if !reached[s] {
                reached[s] = true;
                stack.push(s);
            }
        }
    }
    assert!(
        reached.iter().all(|r| *r),
        "the room graph is not connected"
    );

    for (i, o) in m.obstacles.iter().enumerate() {
        assert!(
            o.polygon.len() >= 3,
            "obstacle {i} has {} points",
            o.polygon.len()
        );
        for p in &o.polygon {
            assert!(finite(*p), "obstacle {i} not finite");
            assert!(
                m.room_at(*p).is_some(),
                "obstacle {i} vertex {p:?} outside every room"
            );
        }
    }
    for w in &m.walls {
        assert!(finite(w.from) && finite(w.to), "wall not finite: {w:?}");
        match &w.source {
            WallSource::RoomEdge(r) => assert!(*r < n),
            WallSource::Extra(id) => assert!(!id.is_empty()),
        }
    }

    assert!(
        (1..=MAX_STARTS).contains(&m.starts.len()),
        "{} starts",
        m.starts.len()
    );
    for (i, s) in m.starts.iter().enumerate() {
        let p = s.position;
        assert!(finite(p) && s.yaw_rad.is_finite(), "start {i} not finite");
        assert!(m.room_at(p).is_some(), "start {i} outside every room");
        assert!(!m.is_blocked(p), "start {i} inside a wall or obstacle");
        let clearance = m.hazard_clearance_m(p);
        assert!(
            clearance >= START_CLEARANCE_M - 1e-9,
            "start {i} is {clearance} m from a hazard"
        );
        for (j, q) in m.starts[..i].iter().enumerate() {
            let d = (p[0] - q.position[0]).hypot(p[1] - q.position[1]);
            assert!(
                d >= 2.0 * START_CLEARANCE_M - 1e-9,
                "starts {j} and {i} {d} m apart"
            );
        }
    }

    // A room's cells are indexed in 16 bits (`SwarmCell::cell`, the swarm's bitsets).
    for (i, r) in m.rooms.iter().enumerate() {
        let [w, h] = r.size();
        let cells = (w / CELL_SIZE_M).round() * (h / CELL_SIZE_M).round();
        assert!(
            cells <= f64::from(u16::MAX) + 1.0,
            "room {i} has {cells} cells"
        );
    }
    let hazards = m.walls.len() + m.obstacles.len();
    let cells: usize = m
        .rooms
        .iter()
        .map(|r| {
            let [w, h] = r.size();
            ((w / CELL_SIZE_M).round() as usize).saturating_mul((h / CELL_SIZE_M).round() as usize)
        })
        .fold(0usize, usize::saturating_add);
    if cells.saturating_mul(hazards.max(1)) <= CELL_WORK_BUDGET {
        for (i, r) in m.rooms.iter().enumerate() {
            let centers = r.cell_centers();
            let free = m.explorable_cells(i);
            assert!(free.len() <= centers.len());
            for c in &free {
                assert!(r.contains(*c) && !m.is_blocked(*c), "room {i}: cell {c:?}");
            }
            for c in &centers {
                assert!(
                    r.contains(*c),
                    "room {i}: cell centre {c:?} outside the room"
                );
            }
        }
    }
}
