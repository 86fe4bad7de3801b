//! Deriving the wall segments of a map from its rooms and doors.
//!
//! Every room edge lies on an axis-aligned line. On each line the edges of all rooms are
//! united (a wall two rooms share is listed once, under the lower room index) and the door
//! openings on that line are cut out.

use crate::geom::EPS;
use crate::model::{Door, Room, Vec2, Wall, WallSource};

/// An axis-aligned line: `axis` 0 is `y = c` (the edge runs along x), 1 is `x = c`.
#[derive(Debug, Clone, Copy)]
struct Line {
    axis: usize,
    c: f64,
}

impl Line {
    fn same(self, other: Line) -> bool {
        self.axis == other.axis && (self.c - other.c).abs() < EPS
    }

    /// The point at coordinate `s` along the line.
    fn point(self, s: f64) -> Vec2 {
        if self.axis == 0 {
            [s, self.c]
        } else {
            [self.c, s]
        }
    }
}

/// The four edges of a room, counter-clockwise from the bottom: (line, start, end).
fn edges(room: &Room) -> [(Line, f64, f64); 4] {
    let (lo, hi) = (room.min, room.max);
    [
        (Line { axis: 0, c: lo[1] }, lo[0], hi[0]),
        (Line { axis: 1, c: hi[0] }, lo[1], hi[1]),
        (Line { axis: 0, c: hi[1] }, lo[0], hi[0]),
        (Line { axis: 1, c: lo[0] }, lo[1], hi[1]),
    ]
}

/// The line and interval of a door's opening; `None` for a door that is not axis-aligned.
fn door_span(door: &Door) -> Option<(Line, f64, f64)> {
    let (a, b) = (door.from, door.to);
    if (a[0] - b[0]).abs() < EPS {
        Some((Line { axis: 1, c: a[0] }, a[1].min(b[1]), a[1].max(b[1])))
    } else if (a[1] - b[1]).abs() < EPS {
        Some((Line { axis: 0, c: a[1] }, a[0].min(b[0]), a[0].max(b[0])))
    } else {
        None
    }
}

/// The wall segments of the room edges, in a fixed order: by room index, then the room's
/// edges counter-clockwise from the bottom (bottom, right, top, left), each piece running from
/// its lower to its higher coordinate. `rooms` may be any subset of a map's rooms (each keeps its
/// own `index`); `doors` must join rooms of that subset.
pub(crate) fn room_walls(rooms: &[&Room], doors: &[&Door]) -> Vec<Wall> {
    let all_edges: Vec<(usize, Line, f64, f64)> = rooms
        .iter()
        .flat_map(|r| edges(r).map(|(l, s, t)| (r.index, l, s, t)))
        .collect();
    let openings: Vec<(Line, f64, f64)> = doors.iter().filter_map(|d| door_span(d)).collect();
    let mut walls = Vec::new();
    for room in rooms {
        for (line, start, end) in edges(room) {
            let mut cuts = vec![start, end];
            for &(_, l, s, t) in &all_edges {
                if l.same(line) {
                    cuts.extend([s, t].into_iter().filter(|v| *v > start && *v < end));
                }
            }
            for &(l, s, t) in &openings {
                if l.same(line) {
                    cuts.extend([s, t].into_iter().filter(|v| *v > start && *v < end));
                }
            }
            cuts.sort_by(f64::total_cmp);
            cuts.dedup_by(|a, b| (*a - *b).abs() < EPS);
            let mut run: Option<(f64, f64)> = None;
            for w in cuts.windows(2) {
                let (s, t) = (w[0], w[1]);
                let mid = 0.5 * (s + t);
                let open = openings
                    .iter()
                    .any(|&(l, a, b)| l.same(line) && a < mid && mid < b);
                let owner = all_edges
                    .iter()
                    .filter(|&&(_, l, a, b)| l.same(line) && a < mid && mid < b)
                    .map(|&(i, ..)| i)
                    .min();
                if !open && owner == Some(room.index) {
                    run = Some(run.map_or((s, t), |(a, _)| (a, t)));
                } else if let Some((a, b)) = run.take() {
                    walls.push(piece(line, a, b, room.index));
                }
            }
            if let Some((a, b)) = run {
                walls.push(piece(line, a, b, room.index));
            }
        }
    }
    walls
}

fn piece(line: Line, s: f64, t: f64, room: usize) -> Wall {
    Wall {
        from: line.point(s),
        to: line.point(t),
        source: WallSource::RoomEdge(room),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RoomKind;

    fn room(index: usize, min: Vec2, max: Vec2) -> Room {
        Room {
            index,
            id: format!("r{index}"),
            min,
            max,
            kind: RoomKind::Empty,
        }
    }

    fn seg(w: &Wall) -> (Vec2, Vec2, usize) {
        match w.source {
            WallSource::RoomEdge(i) => (w.from, w.to, i),
            WallSource::Extra(_) => panic!("no extra walls here"),
        }
    }

    #[test]
    fn two_rooms_with_a_door_in_the_shared_wall() {
        let a = room(0, [0.0, 0.0], [10.0, 10.0]);
        let b = room(1, [10.0, 0.0], [20.0, 10.0]);
        let door = Door {
            id: "d".into(),
            rooms: [0, 1],
            from: [10.0, 4.0],
            to: [10.0, 6.0],
        };
        let walls = room_walls(&[&a, &b], &[&door]);
        let got: Vec<_> = walls.iter().map(seg).collect();
        assert_eq!(
            got,
            vec![
                ([0.0, 0.0], [10.0, 0.0], 0),
                ([10.0, 0.0], [10.0, 4.0], 0),
                ([10.0, 6.0], [10.0, 10.0], 0),
                ([0.0, 10.0], [10.0, 10.0], 0),
                ([0.0, 0.0], [0.0, 10.0], 0),
                ([10.0, 0.0], [20.0, 0.0], 1),
                ([20.0, 0.0], [20.0, 10.0], 1),
                ([10.0, 10.0], [20.0, 10.0], 1),
            ]
        );
    }

    #[test]
    fn full_width_opening_and_partly_shared_edge() {
        // r0 is 10 m tall, r1 beside it only 5 m: the shared part x = 10, y 0..5 is open, the
        // rest of r0's right edge stays a wall.
        let a = room(0, [0.0, 0.0], [10.0, 10.0]);
        let b = room(1, [10.0, 0.0], [15.0, 5.0]);
        let door = Door {
            id: "open".into(),
            rooms: [0, 1],
            from: [10.0, 0.0],
            to: [10.0, 5.0],
        };
        let walls = room_walls(&[&a, &b], &[&door]);
        let got: Vec<_> = walls.iter().map(seg).collect();
        assert!(got.contains(&([10.0, 5.0], [10.0, 10.0], 0)));
        assert!(
            !got.iter()
                .any(|(f, t, _)| f[0] == 10.0 && t[0] == 10.0 && f[1] < 5.0)
        );
        // r1's left edge is entirely the opening: r1 has bottom, right and top only.
        let of_b: Vec<_> = got.iter().filter(|s| s.2 == 1).collect();
        assert_eq!(
            of_b,
            vec![
                &([10.0, 0.0], [15.0, 0.0], 1),
                &([15.0, 0.0], [15.0, 5.0], 1),
                &([10.0, 5.0], [15.0, 5.0], 1),
            ]
        );
    }

    #[test]
    fn shared_edge_without_door_listed_once_under_lower_index() {
        let a = room(0, [0.0, 0.0], [5.0, 5.0]);
        let b = room(1, [0.0, 5.0], [5.0, 10.0]);
        let walls = room_walls(&[&a, &b], &[]);
        let shared: Vec<_> = walls
            .iter()
            .map(seg)
            .filter(|(f, t, _)| f[1] == 5.0 && t[1] == 5.0)
            .collect();
        assert_eq!(shared, vec![([0.0, 5.0], [5.0, 5.0], 0)]);
        assert_eq!(walls.len(), 7);
    }
}
