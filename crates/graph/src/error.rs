//! Why a graph file was refused, and why a name did not parse.

use std::fmt;

/// One thing wrong with a graph file: where, and why.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GraphProblem {
    /// The line of the fault, from 1; `None` where it is not known (a value given as an
    /// override, a file that could not be read).
    pub line: Option<usize>,
    /// What is wrong, in words, on one line.
    pub message: String,
}

impl GraphProblem {
    /// A problem at `line` (if known) saying `message`; line breaks in it become spaces.
    pub fn new(line: Option<usize>, message: impl Into<String>) -> Self {
        let message: String = message.into();
        let message = if message.contains('\n') {
            message.replace("\r\n", " ").replace('\n', " ")
        } else {
            message
        };
        GraphProblem { line, message }
    }
}

impl fmt::Display for GraphProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{line}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// A graph file that was refused, with every problem found. Its `Display` is one line per
/// problem, `FILE:LINE: MESSAGE` (`FILE: MESSAGE` where the line is unknown), ready to print.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GraphError {
    /// The graph file, as given.
    pub file: String,
    /// Every problem, ordered by line (problems without a line last).
    pub problems: Vec<GraphProblem>,
}

impl GraphError {
    /// Whether some problem is at `line` and its message contains `text`.
    pub fn has(&self, line: Option<usize>, text: &str) -> bool {
        self.problems
            .iter()
            .any(|p| p.line == line && p.message.contains(text))
    }
}

impl fmt::Display for GraphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.problems.is_empty() {
            return write!(f, "{}: refused (no reason recorded)", self.file);
        }
        for (k, p) in self.problems.iter().enumerate() {
            if k > 0 {
                f.write_str("\n")?;
            }
            match p.line {
                Some(line) => write!(f, "{}:{line}: {}", self.file, p.message)?,
                None => write!(f, "{}: {}", self.file, p.message)?,
            }
        }
        Ok(())
    }
}

impl std::error::Error for GraphError {}

/// A name that is not one of the allowed values (an operator, a clock mode, a pose kind...).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} \"{value}\" (known: {known})")]
pub struct ParseNameError {
    /// What was being named, for example `clock mode`.
    pub kind: &'static str,
    /// The text that did not parse.
    pub value: String,
    /// The allowed names, joined by ", ".
    pub known: String,
}

impl ParseNameError {
    pub(crate) fn new<const N: usize>(kind: &'static str, value: &str, known: [&str; N]) -> Self {
        ParseNameError {
            kind,
            value: value.to_string(),
            known: known.join(", "),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_is_one_line_per_problem() {
        let e = GraphError {
            file: "g.yaml".into(),
            problems: vec![
                GraphProblem::new(Some(3), "first"),
                GraphProblem::new(None, "second\nhalf"),
            ],
        };
        assert_eq!(e.to_string(), "g.yaml:3: first\ng.yaml: second half");
        assert!(e.has(Some(3), "fir"));
        assert!(!e.has(Some(4), "fir"));
        assert_eq!(e.problems[0].to_string(), "3: first");
    }
}
