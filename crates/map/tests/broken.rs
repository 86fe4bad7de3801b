//! Broken map files in `tests/maps/broken/` are refused with the right element and reason, and
//! bad input never panics.

use std::path::{Path, PathBuf};

use scoutflow_map::{MapError, load_map};

fn broken_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/maps/broken")
}

/// What loading a broken file must give.
enum Expect {
    /// A syntax error at this line, its message containing the text.
    Syntax(usize, &'static str),
    /// Exactly these problems (element, a piece of the reason), in this order.
    Invalid(&'static [(&'static str, &'static str)]),
}
use Expect::{Invalid, Syntax};

const TABLE: &[(&str, Expect)] = &[
    (
        "syntax-error",
        Syntax(4, "did not find expected ',' or ']'"),
    ),
    (
        "wrong-type",
        Syntax(10, "doors[0].width_m: invalid type: string \"wide\""),
    ),
    ("unknown-field", Syntax(8, "unknown field `colour`")),
    ("missing-field", Syntax(2, "missing field `starts`")),
    (
        "bad-shape",
        Syntax(9, "either `box` or `polygon`, not both"),
    ),
    ("no-rooms", Invalid(&[("rooms", "at least one room")])),
    (
        "duplicate-room-id",
        Invalid(&[("room \"r1\"", "id used twice (by rooms 1 and 2")]),
    ),
    (
        "duplicate-door-id",
        Invalid(&[("door \"d01\"", "id used twice (by doors 0 and 1")]),
    ),
    (
        "non-finite",
        Invalid(&[("room \"r1\"", "corner min (10, NaN) is not finite")]),
    ),
    (
        "room-inverted",
        Invalid(&[("room \"r1\"", "min x (20) is not below max x (10)")]),
    ),
    (
        "off-grid",
        Invalid(&[(
            "room \"r1\"",
            "corner max (19.7, 10) is off the 0.5 m cell grid",
        )]),
    ),
    (
        "room-too-large",
        Invalid(&[(
            "room \"r1\"",
            "is 12 m x 10 m; the largest side allowed is 10 m",
        )]),
    ),
    (
        "huge-values",
        Invalid(&[("room \"r1\"", "is 1e300 m x 10 m")]),
    ),
    (
        "overlapping-rooms",
        Invalid(&[(
            "room \"r1\"",
            "overlaps room \"r0\" (x from 8 to 10, y from 0 to 10)",
        )]),
    ),
    (
        "door-unknown-room",
        Invalid(&[("door \"d02\"", "names unknown room \"kitchen\"")]),
    ),
    (
        "door-same-room",
        Invalid(&[("door \"d00\"", "joins room \"r0\" to itself")]),
    ),
    (
        "door-no-shared-wall",
        Invalid(&[("door \"d02\"", "rooms \"r0\" and \"r2\" share no wall")]),
    ),
    (
        "door-off-wall",
        Invalid(&[(
            "door \"d01\"",
            "centre (11, 5) is not on the wall rooms \"r0\" and \"r1\" share (from (10, 0) to (10, 10))",
        )]),
    ),
    (
        "door-zero-width",
        Invalid(&[("door \"d01\"", "width_m is 0; it must be positive")]),
    ),
    (
        "door-too-wide",
        Invalid(&[(
            "door \"d01\"",
            "opening from (10, 7) to (10, 11) (width_m 4) extends beyond the wall",
        )]),
    ),
    (
        "disconnected",
        Invalid(&[(
            "room \"r2\"",
            "cannot be reached from room \"r0\" through any door",
        )]),
    ),
    (
        "no-starts",
        Invalid(&[("starts", "no start pose; a map needs 1 to 64")]),
    ),
    (
        "too-many-starts",
        Invalid(&[("starts", "65 start poses; a map may name at most 64")]),
    ),
    (
        "start-outside",
        Invalid(&[("start 1", "position (25, 5) lies outside every room")]),
    ),
    (
        "start-in-obstacle",
        Invalid(&[("start 1", "lies inside obstacle \"crate\"")]),
    ),
    (
        "start-near-wall",
        Invalid(&[(
            "start 1",
            "is 0.15 m from the wall of room \"r0\" from (0, 0) to (10, 0); it needs 0.3 m",
        )]),
    ),
    (
        "start-near-obstacle",
        Invalid(&[(
            "start 1",
            "is 0.2 m from obstacle \"crate\"; it needs 0.3 m",
        )]),
    ),
    (
        "starts-touching",
        Invalid(&[("start 1", "is 0.4 m from start 0")]),
    ),
    (
        "obstacle-two-points",
        Invalid(&[(
            "obstacle \"stick\"",
            "polygon has 2 distinct points; it needs at least 3",
        )]),
    ),
    (
        "obstacle-non-convex",
        Invalid(&[("obstacle \"dart\"", "polygon is not convex")]),
    ),
    (
        "obstacle-zero-area",
        Invalid(&[("obstacle \"flat\"", "polygon has zero area")]),
    ),
    (
        "obstacle-box-size",
        Invalid(&[("obstacle \"crate\"", "box size [0, -1] must be positive")]),
    ),
    (
        "obstacle-outside",
        Invalid(&[(
            "obstacle \"crate\"",
            "vertex (24.5, 4.5) lies outside every room",
        )]),
    ),
    (
        "wall-zero-length",
        Invalid(&[("wall \"w1\"", "has zero length")]),
    ),
    (
        "wall-thickness",
        Invalid(&[(
            "wall_thickness_m",
            "is 0.6; it must be more than 0 and less than 0.5 m",
        )]),
    ),
    (
        "max-room-size",
        Invalid(&[("max_room_size_m", "is 0; it must be a positive number")]),
    ),
    (
        "max-room-size-huge",
        Invalid(&[("max_room_size_m", "is 1000000; it must be at most 64 m")]),
    ),
    (
        "many-defects",
        Invalid(&[
            ("wall_thickness_m", "is 0;"),
            ("door \"d01\"", "width_m is -1"),
            ("start 0", "position (50, 50) lies outside every room"),
        ]),
    ),
];

#[test]
fn every_broken_file_is_refused_with_its_element_and_reason() {
    for (name, expect) in TABLE {
        let path = broken_dir().join(format!("{name}.yaml"));
        let file = path.display().to_string();
        let err = match load_map(&path) {
            Ok(_) => panic!("{name}: loaded, but it is broken"),
            Err(e) => e,
        };
        let text = err.to_string();
        assert_eq!(err.file(), file, "{name}");
        match (expect, &err) {
            (
                Syntax(want_line, want),
                MapError::Syntax {
                    line,
                    column,
                    message,
                    ..
                },
            ) => {
                assert_eq!(line, want_line, "{name}: {text}");
                assert!(*column >= 1, "{name}: {text}");
                assert!(message.contains(want), "{name}: {message}");
                assert!(
                    text.starts_with(&format!("{file}:{line}:{column}: ")),
                    "{text}"
                );
            }
            (Invalid(want), MapError::Invalid { problems, .. }) => {
                let got: Vec<(&str, &str)> = problems
                    .iter()
                    .map(|p| (p.element.as_str(), p.reason.as_str()))
                    .collect();
                assert_eq!(got.len(), want.len(), "{name}: {text}");
                for ((el, reason), (want_el, want_reason)) in got.iter().zip(want.iter()) {
                    assert_eq!(el, want_el, "{name}: {text}");
                    assert!(reason.contains(want_reason), "{name}: {reason}");
                }
                let lines: Vec<&str> = text.lines().collect();
                assert_eq!(lines.len(), want.len(), "{name}: one line per problem");
                for (line, (want_el, want_reason)) in lines.iter().zip(want.iter()) {
                    assert!(line.starts_with(&format!("{file}: {want_el}: ")), "{line}");
                    assert!(line.contains(want_reason), "{line}");
                }
            }
            _ => panic!("{name}: wrong kind of error: {text}"),
        }
    }
}

#[test]
fn every_broken_file_is_in_the_table() {
    let mut files: Vec<String> = std::fs::read_dir(broken_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut names: Vec<String> = TABLE.iter().map(|(n, _)| format!("{n}.yaml")).collect();
    names.sort();
    assert_eq!(files, names);
    assert!(TABLE.len() >= 15);
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let path = broken_dir().join("no-such-map.yaml");
    let err = load_map(&path).unwrap_err();
    assert!(matches!(err, MapError::Io { .. }));
    let text = err.to_string();
    assert!(text.starts_with(&path.display().to_string()), "{text}");
    assert!(text.contains("cannot read the map file"), "{text}");
    assert!(err.problems().is_empty());
}

#[test]
fn odd_texts_are_syntax_errors() {
    for text in [
        "",
        "just text",
        "[1, 2, 3]",
        "name: x\nrooms: 3\nstarts: []\n",
        "\u{0}\u{1}",
    ] {
        let err = scoutflow_map::parse_map(text, "odd.yaml").unwrap_err();
        assert!(matches!(err, MapError::Syntax { .. }), "{text:?}: {err}");
        assert!(err.to_string().starts_with("odd.yaml"), "{err}");
    }
}
