#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Bad input never panics: random text and random mutations of the demo graph give a graph or
//! problems, each on one line and at a line the text has.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use scoutflow_graph::{GraphError, Overrides, parse_graph};

fn demo_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../dataflow.yaml")
}

fn demo_text() -> String {
    std::fs::read_to_string(demo_path()).unwrap()
}

/// Parse, and check what came back is well formed.
fn check(text: &str) {
    let lines = text.lines().count().max(1);
    match parse_graph(text, &demo_path(), &Overrides::default()) {
        Ok(g) => {
            // A graph that loads is consistent: every edge joins ports of one type.
            for e in g.edges() {
                let from = g.node(&e.from_node).unwrap();
                let out = from.operator.output(&e.output).unwrap();
                assert_eq!(out.ty, e.ty);
                assert!(from.outputs.contains(&e.output));
            }
        }
        Err(GraphError { problems, .. }) => {
            assert!(!problems.is_empty());
            for p in problems {
                assert!(!p.message.contains('\n'), "{p}");
                if let Some(l) = p.line {
                    assert!(l >= 1 && l <= lines + 1, "line {l} of {lines}: {p}");
                }
            }
        }
    }
}

const TOKENS: &[&str] = &[
    ":",
    "- ",
    "{",
    "}",
    "[",
    "]",
    "\n",
    "  ",
    "#",
    "'",
    "\"",
    "&a ",
    "*a",
    "!tag ",
    "~",
    "-1",
    "1e999",
    ".nan",
    "|",
    ">",
    "\t",
    "nodes:",
    "id: x",
    "/",
    "simulator",
    "version: 2",
    "ü",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_text_never_panics(text in "\\PC{0,300}") {
        check(&text);
    }

    #[test]
    fn yaml_shaped_garbage_never_panics(parts in prop::collection::vec(0..TOKENS.len(), 0..60)) {
        let text: String = parts.iter().map(|&i| TOKENS[i]).collect();
        check(&text);
    }

    #[test]
    fn mutated_demo_never_panics(
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0usize..8, 0..TOKENS.len()), 1..6)
    ) {
        let mut chars: Vec<char> = demo_text().chars().collect();
        for (at, cut, token) in edits {
            let i = at.index(chars.len() + 1);
            let end = (i + cut).min(chars.len());
            chars.splice(i..end, TOKENS[token].chars());
        }
        check(&chars.into_iter().collect::<String>());
    }

    #[test]
    fn demo_with_lines_dropped_swapped_or_indented_never_panics(
        ops in prop::collection::vec((0u8..3, any::<prop::sample::Index>(), any::<prop::sample::Index>()), 1..4)
    ) {
        let text = demo_text();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        for (op, a, b) in ops {
            if lines.is_empty() {
                break;
            }
            let (i, j) = (a.index(lines.len()), b.index(lines.len()));
            match op {
                0 => {
                    lines.remove(i);
                }
                1 => lines.swap(i, j),
                _ => lines[i] = format!("  {}", lines[i]),
            }
        }
        check(&lines.join("\n"));
    }
}

#[test]
fn dropping_any_one_line_of_the_demo_never_panics() {
    let text = demo_text();
    let lines: Vec<&str> = text.lines().collect();
    let mut refused = 0;
    for k in 0..lines.len() {
        let mut l = lines.clone();
        l.remove(k);
        let t = l.join("\n");
        check(&t);
        if parse_graph(&t, &demo_path(), &Overrides::default()).is_err() {
            refused += 1;
        }
    }
    // Dropping a required line (an input, an id, a top-level key) is caught.
    assert!(refused > 20, "only {refused} of {} refused", lines.len());
}
