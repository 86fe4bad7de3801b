//! Why a map file was refused.

use std::fmt;

/// One thing wrong with a map: which element, and why.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Problem {
    /// The element at fault, for example `room "r2"`, `door "d01"`, `start 3` (0-based position
    /// in `starts`), `obstacle "crate"`, `wall "w1"`, or a top-level field such as `rooms`.
    pub element: String,
    /// What is wrong with it, in words.
    pub reason: String,
}

impl Problem {
    /// A problem with `element` for `reason`.
    pub fn new(element: impl Into<String>, reason: impl Into<String>) -> Self {
        Problem {
            element: element.into(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.element, self.reason)
    }
}

/// A map file that could not be loaded. Its `Display` is meant to be printed as it is: every line
/// starts with the file name.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The file could not be read.
    #[error("{file}: cannot read the map file: {error}")]
    Io {
        /// The file, as given.
        file: String,
        /// What the operating system said.
        #[source]
        error: std::io::Error,
    },
    /// The text is not YAML, or does not fit the map format (a field of the wrong type, an
    /// unknown or a missing field).
    #[error("{}", syntax_text(file, *line, *column, message))]
    Syntax {
        /// The file, as given.
        file: String,
        /// Line of the fault, from 1; 0 where the parser gave none.
        line: usize,
        /// Column of the fault, from 1; 0 where the parser gave none.
        column: usize,
        /// What the parser said, without the position.
        message: String,
    },
    /// The file parses but breaks rules of the map format; every broken rule is listed.
    #[error("{}", problems_text(file, problems))]
    Invalid {
        /// The file, as given.
        file: String,
        /// Every problem found, in a fixed order (top-level fields, rooms, doors, the room
        /// graph, obstacles, walls, starts).
        problems: Vec<Problem>,
    },
}

impl MapError {
    /// The file the error is about.
    pub fn file(&self) -> &str {
        match self {
            MapError::Io { file, .. }
            | MapError::Syntax { file, .. }
            | MapError::Invalid { file, .. } => file,
        }
    }

    /// The problems of an [`MapError::Invalid`] error; empty for the other kinds.
    pub fn problems(&self) -> &[Problem] {
        match self {
            MapError::Invalid { problems, .. } => problems,
            _ => &[],
        }
    }

    /// A syntax error from `serde_yaml_ng`'s error, with its position.
    pub(crate) fn from_yaml(file: &str, error: &serde_yaml_ng::Error) -> Self {
        let (line, column) = error
            .location()
            .map_or((0, 0), |loc| (loc.line(), loc.column()));
        let mut message = error.to_string();
        // The position is in the fields; drop its first mention from the text.
        let position = format!(" at line {line} column {column}");
        if line > 0 {
            message = message.replacen(&position, "", 1);
        }
        MapError::Syntax {
            file: file.to_string(),
            line,
            column,
            message,
        }
    }
}

fn syntax_text(file: &str, line: usize, column: usize, message: &str) -> String {
    if line == 0 {
        format!("{file}: {message}")
    } else {
        format!("{file}:{line}:{column}: {message}")
    }
}

fn problems_text(file: &str, problems: &[Problem]) -> String {
    let lines: Vec<String> = problems.iter().map(|p| format!("{file}: {p}")).collect();
    lines.join("\n")
}
