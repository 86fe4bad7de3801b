//! A line index of a YAML text: the line where each key path starts.
//!
//! serde gives positions only for errors it finds itself; the semantic checks need the line of
//! `nodes[2].inputs.command` or `world.map`. This is a small scan of the block structure
//! (indentation, `- ` items, `key:`), not a YAML parser: flow collections (`{...}`, `[...]`) and
//! block scalars are skipped whole, so a key inside them is not indexed and
//! [`LineIndex::line`] falls back to the nearest indexed ancestor.

use std::collections::HashMap;

/// Key paths (`world.map`, `nodes[3].inputs.pose`, `machines[0]`) to 1-based lines.
#[derive(Debug, Clone, Default)]
pub(crate) struct LineIndex {
    lines: HashMap<String, usize>,
}

#[derive(Debug)]
struct Level {
    /// The column of this level's keys or dashes.
    indent: usize,
    /// The path of the container.
    path: String,
    /// A sequence level (dashes) rather than a mapping level (keys).
    seq: bool,
    /// For a sequence, the index the next item gets.
    next: usize,
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// The text of `line` without a trailing comment (a `#` at the start or after white space,
/// outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_space = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '#' && prev_space => return &line[..i],
            None if (c == '\'' || c == '"') && prev_space => quote = Some(c),
            None => {}
        }
        prev_space = c == ' ' || c == '\t';
    }
    line
}

/// Split `key: value` (or `key:`) into the unquoted key and the trimmed value.
fn split_key(content: &str) -> Option<(String, &str)> {
    let first = content.chars().next()?;
    if matches!(
        first,
        '{' | '[' | '&' | '*' | '!' | '|' | '>' | '%' | '@' | '`'
    ) {
        return None;
    }
    let (key, rest) = if first == '"' || first == '\'' {
        let close = content[1..].find(first)? + 1;
        (content[1..close].to_string(), &content[close + 1..])
    } else {
        let colon = content
            .char_indices()
            .find(|&(i, c)| c == ':' && content[i + 1..].chars().next().is_none_or(|n| n == ' '))
            .map(|(i, _)| i)?;
        (content[..colon].trim_end().to_string(), &content[colon..])
    };
    let value = rest.strip_prefix(':')?;
    if !(value.is_empty() || value.starts_with(' ')) {
        return None;
    }
    Some((key, value.trim()))
}

/// The nesting depth change of a flow value: `[` and `{` open, `]` and `}` close, outside
/// quotes.
fn flow_depth(text: &str) -> i64 {
    let mut depth = 0i64;
    let mut quote: Option<char> = None;
    for c in text.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '"' | '\'' => quote = Some(c),
                '[' | '{' => depth += 1,
                ']' | '}' => depth -= 1,
                _ => {}
            },
        }
    }
    depth
}

impl LineIndex {
    /// Index `text`.
    pub(crate) fn new(text: &str) -> Self {
        let mut index = LineIndex::default();
        let mut stack = vec![Level {
            indent: 0,
            path: String::new(),
            seq: false,
            next: 0,
        }];
        // The path of the last key or item whose value follows on later lines.
        let mut pending = String::new();
        // Skip lines until this depth of flow brackets closes, or while indented more than this
        // (inside a block scalar).
        let mut flow_open = 0i64;
        let mut scalar_indent: Option<usize> = None;

        for (k, raw) in text.lines().enumerate() {
            let number = k + 1;
            let line = strip_comment(raw);
            let content = line.trim_start_matches(' ');
            let indent = line.len() - content.len();
            let content = content.trim_end();
            if let Some(limit) = scalar_indent {
                if content.is_empty() || indent > limit {
                    continue;
                }
                scalar_indent = None;
            }
            if flow_open > 0 {
                flow_open += flow_depth(content);
                continue;
            }
            if content.is_empty() || content == "---" || content == "..." {
                continue;
            }
            if content.starts_with('%') || content.starts_with('\t') {
                continue;
            }
            index.scan_line(&mut stack, &mut pending, indent, content, number);
            // What the line's value opens: a multi-line flow collection or a block scalar.
            let value = match split_key(content.trim_start_matches(['-', ' '])) {
                Some((_, v)) => v,
                None => content.trim_start_matches(['-', ' ']),
            };
            let depth = flow_depth(value);
            if depth > 0 && (value.starts_with('[') || value.starts_with('{')) {
                flow_open = depth;
            } else if value.starts_with('|') || value.starts_with('>') {
                scalar_indent = Some(indent);
            }
        }
        index
    }

    fn scan_line(
        &mut self,
        stack: &mut Vec<Level>,
        pending: &mut String,
        indent: usize,
        content: &str,
        number: usize,
    ) {
        let is_item = content == "-" || content.starts_with("- ");
        while stack.len() > 1 {
            let Some(top) = stack.last() else { break };
            let leave = top.indent > indent || (top.indent == indent && top.seq && !is_item);
            if !leave {
                break;
            }
            stack.pop();
        }
        let mut column = indent;
        let mut rest = content;
        // Sequence items, possibly nested on one line (`- - x`).
        while rest == "-" || rest.starts_with("- ") {
            let top_is_seq_here = stack.last().is_some_and(|t| t.seq && t.indent == column);
            if !top_is_seq_here {
                stack.push(Level {
                    indent: column,
                    path: pending.clone(),
                    seq: true,
                    next: 0,
                });
            }
            let Some(top) = stack.last_mut() else { return };
            let item = format!("{}[{}]", top.path, top.next);
            top.next += 1;
            self.lines.entry(item.clone()).or_insert(number);
            let after = rest[1..].trim_start_matches(' ');
            column += rest.len() - after.len();
            rest = after;
            *pending = item;
        }
        if rest.is_empty() {
            return;
        }
        let Some((key, value)) = split_key(rest) else {
            return;
        };
        let top_is_map_here = stack.last().is_some_and(|t| !t.seq && t.indent == column);
        if !top_is_map_here {
            let parent_indent = stack.last().map_or(0, |t| t.indent);
            if column < parent_indent {
                return;
            }
            stack.push(Level {
                indent: column,
                path: pending.clone(),
                seq: false,
                next: 0,
            });
        }
        let prefix = stack.last().map_or(String::new(), |t| t.path.clone());
        let path = join(&prefix, &key);
        self.lines.entry(path.clone()).or_insert(number);
        *pending = path;
        if !value.is_empty() && !value.starts_with('&') && !value.starts_with('!') {
            // A value on the line: nothing nests under this key.
            *pending = format!("{prefix}.\u{0}");
        }
    }

    /// The line where `path` starts, if indexed.
    pub(crate) fn exact(&self, path: &str) -> Option<usize> {
        self.lines.get(path).copied()
    }

    /// The line of `path`, or of its nearest indexed ancestor (`nodes[1].inputs.pose`, then
    /// `nodes[1].inputs`, then `nodes[1]`, then `nodes`); `None` when none is indexed.
    pub(crate) fn line(&self, path: &str) -> Option<usize> {
        let mut p = path;
        loop {
            if let Some(l) = self.exact(p) {
                return Some(l);
            }
            let cut = p.rfind(['.', '['])?;
            p = &p[..cut];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "\
# comment
version: 1   # trailing
clock:
  mode: lockstep
  source: simulator
machines:
  - id: ground
    role: ground
  - {id: uav0, role: vehicle, vehicle: 0}
nodes:
- id: simulator
  crate: scoutflow-simulator
  inputs:
    command: low-level-control/command   # a comment with: colon
    'status': map-manager/status
  outputs: [pose]
  config:
    trace: \"out/trace #1.jsonl\"
- id: map-manager
  outputs:
    - observation
    - global
  description: |
    id: not a key
    inputs: nor this
  inputs:
    pose: simulator/pose
  config: {
    a: 1,
    b: 2 }
  restart: never
top: {x: [1,
  2]}
last: 1
";

    #[test]
    fn paths_get_their_lines() {
        let ix = LineIndex::new(TEXT);
        let cases = [
            ("version", 2),
            ("clock", 3),
            ("clock.mode", 4),
            ("clock.source", 5),
            ("machines", 6),
            ("machines[0]", 7),
            ("machines[0].id", 7),
            ("machines[0].role", 8),
            ("machines[1]", 9),
            ("nodes", 10),
            ("nodes[0]", 11),
            ("nodes[0].id", 11),
            ("nodes[0].crate", 12),
            ("nodes[0].inputs", 13),
            ("nodes[0].inputs.command", 14),
            ("nodes[0].inputs.status", 15),
            ("nodes[0].outputs", 16),
            ("nodes[0].config.trace", 18),
            ("nodes[1]", 19),
            ("nodes[1].outputs[1]", 22),
            ("nodes[1].inputs", 26),
            ("nodes[1].inputs.pose", 27),
            ("nodes[1].config", 28),
            ("nodes[1].restart", 31),
            ("top", 32),
            ("last", 34),
        ];
        for (path, line) in cases {
            assert_eq!(ix.exact(path), Some(line), "{path}");
        }
        // Inside flow collections and block scalars nothing is indexed; ancestors answer.
        assert_eq!(ix.exact("machines[1].vehicle"), None);
        assert_eq!(ix.line("machines[1].vehicle"), Some(9));
        assert_eq!(ix.exact("nodes[1].description.id"), None);
        assert_eq!(ix.exact("nodes[1].id"), Some(19));
        assert_eq!(ix.exact("nodes[1].config.a"), None);
        assert_eq!(ix.line("nodes[1].config.a"), Some(28));
        assert_eq!(ix.line("nodes[7].inputs.x"), Some(10));
        assert_eq!(ix.line("nowhere.at.all"), None);
    }

    #[test]
    fn comment_and_key_splitting() {
        assert_eq!(strip_comment("a: b # c"), "a: b ");
        assert_eq!(strip_comment("a: 'b # c'"), "a: 'b # c'");
        assert_eq!(strip_comment("a: b#c"), "a: b#c");
        assert_eq!(split_key("a: b"), Some(("a".to_string(), "b")));
        assert_eq!(split_key("a:"), Some(("a".to_string(), "")));
        assert_eq!(
            split_key("listen: tcp/1.2.3.4:7447"),
            Some(("listen".to_string(), "tcp/1.2.3.4:7447"))
        );
        assert_eq!(split_key("tcp/1.2.3.4:7447"), None);
        assert_eq!(split_key("{a: 1}"), None);
        assert_eq!(split_key("\"a b\": 1"), Some(("a b".to_string(), "1")));
    }

    #[test]
    fn garbage_never_panics() {
        for text in [
            "",
            "-",
            "- -",
            ":",
            "::",
            "\"",
            "'a",
            "a: \"",
            "- a: [",
            "  - x\n- y\nz: 1\n  w: 2",
            "\t- a",
            "é: ü\n  ö: - ",
            "a:\n  - b:\n      - c: [1,\n  2",
        ] {
            let _ = LineIndex::new(text);
        }
    }
}
