#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Every broken graph in `tests/graphs/broken/` is refused with the problem its header names:
//! each `# expect: LINE: SUBSTRING` line at the top must match one problem, at that line.

use std::path::{Path, PathBuf};

use scoutflow_graph::{Overrides, load_graph};

fn broken_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/graphs/broken")
}

/// The `(line, substring)` pairs of the leading `# expect:` lines.
fn expectations(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix("# expect: ") else {
            break;
        };
        let (n, sub) = rest
            .split_once(": ")
            .unwrap_or_else(|| panic!("{}: bad expect line {line:?}", path.display()));
        out.push((n.parse().unwrap(), sub.to_string()));
    }
    assert!(
        !out.is_empty(),
        "{}: the first line must be `# expect: LINE: SUBSTRING`",
        path.display()
    );
    out
}

fn fixtures() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(broken_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_broken_graph_is_refused_at_the_expected_line() {
    let files = fixtures();
    assert!(files.len() >= 40, "only {} fixtures", files.len());
    let mut failures = Vec::new();
    for path in &files {
        let err = match load_graph(path, &Overrides::default()) {
            Ok(_) => {
                failures.push(format!("{}: accepted", path.display()));
                continue;
            }
            Err(e) => e,
        };
        assert_eq!(err.file, path.display().to_string());
        for (line, sub) in expectations(path) {
            if !err.has(Some(line), &sub) {
                failures.push(format!(
                    "{}: no problem at line {line} containing {sub:?}; got:\n{err}",
                    path.display()
                ));
            }
        }
        // Display: one line per problem, each starting with FILE:LINE: (or FILE: ).
        let text = err.to_string();
        assert_eq!(text.lines().count(), err.problems.len(), "{text}");
        for l in text.lines() {
            assert!(l.starts_with(&format!("{}:", err.file)), "{l}");
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_check_class_has_a_fixture() {
    let names: Vec<String> = fixtures()
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for needed in [
        "unknown-crate",
        "dangling-input",
        "cycle-no-clock",
        "missing-binary",
        "type-mismatch",
        "unknown-input",
        "missing-input",
        "bad-yaml",
        "unknown-field",
        "bad-map-path",
        "duplicate-id",
        "role-mismatch",
        "bad-listen",
    ] {
        assert!(names.iter().any(|n| n == needed), "no fixture {needed}");
    }
}

#[test]
fn many_defects_are_all_reported_in_line_order() {
    let path = broken_dir().join("many-defects.yaml");
    let err = load_graph(&path, &Overrides::default()).unwrap_err();
    assert_eq!(expectations(&path).len(), 4);
    assert_eq!(err.problems.len(), 4, "{err}");
    let lines: Vec<usize> = err.problems.iter().map(|p| p.line.unwrap()).collect();
    let mut sorted = lines.clone();
    sorted.sort_unstable();
    assert_eq!(lines, sorted);
}

#[test]
fn a_cycle_without_the_clock_names_each_loop() {
    let path = broken_dir().join("cycle-no-clock.yaml");
    let err = load_graph(&path, &Overrides::default()).unwrap_err();
    let cycles: Vec<&str> = err
        .problems
        .iter()
        .map(|p| p.message.as_str())
        .filter(|m| m.starts_with("cycle "))
        .collect();
    // shadow-simulator feeds map-manager; the loops through status and through the planners
    // both avoid the clock source.
    assert_eq!(cycles.len(), 2, "{err}");
    assert!(
        cycles.iter().any(|m| m.contains(
            "shadow-simulator -> map-manager -> local-planner -> low-level-control -> \
             shadow-simulator"
        )),
        "{err}"
    );
    assert_eq!(err.problems.len(), 2, "only the cycles are wrong: {err}");
}

#[test]
fn a_missing_file_is_one_problem_without_a_line() {
    let path = broken_dir().join("no-such-graph.yaml");
    let err = load_graph(&path, &Overrides::default()).unwrap_err();
    assert_eq!(err.problems.len(), 1);
    assert_eq!(err.problems[0].line, None);
    assert!(
        err.to_string().contains("cannot read the graph file"),
        "{err}"
    );
}
