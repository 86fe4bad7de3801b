//! The rules of `nodes:`: ids, programs, machines, outputs, inputs and the clock source.

use std::collections::HashMap;
use std::path::Path;

use super::{Checker, MAX_ID_LEN, is_name};
use crate::model::{Input, Machine, MachineRole, Node, NodeConfig, Program, RestartPolicy};
use crate::operator::{InputRole, Operator, Placement, port_names};
use crate::raw::{RawMachine, RawNode};

/// A node as far as it could be checked; [`Draft::finish`] gives the [`Node`] when every part
/// is known.
#[derive(Debug, Clone)]
pub(crate) struct Draft {
    pub id: String,
    pub operator: Option<Operator>,
    pub program: Option<Program>,
    pub machine: String,
    pub inputs: Vec<Input>,
    /// For the cycle check: (source node index, input line) of each trigger input.
    pub triggers: Vec<(usize, Option<usize>)>,
    pub outputs: Vec<String>,
    pub group: Option<String>,
    pub restart: Option<RestartPolicy>,
    pub max_restarts: u32,
    pub config: Option<NodeConfig>,
    pub line: Option<usize>,
}

impl Draft {
    /// The node, if every part of it is known.
    pub fn finish(self) -> Option<Node> {
        Some(Node {
            id: self.id,
            operator: self.operator?,
            program: self.program?,
            machine: self.machine,
            inputs: self.inputs,
            outputs: self.outputs,
            group: self.group,
            restart: self.restart?,
            max_restarts: self.max_restarts,
            config: self.config?,
            line: self.line.unwrap_or(1),
        })
    }
}

fn known_crates() -> String {
    Operator::ALL.map(Operator::crate_name).join(", ")
}

fn known_operators() -> String {
    Operator::ALL.map(Operator::name).join(", ")
}

/// Why the file at `p` (written `written` in the graph) cannot be run, if it cannot.
fn binary_problem(written: &str, p: &Path) -> Option<String> {
    let meta = match std::fs::metadata(p) {
        Ok(m) => m,
        Err(e) if p == Path::new(written) => {
            return Some(format!("missing binary {written}: {e}"));
        }
        Err(e) => {
            return Some(format!(
                "missing binary {written} (looked for {}: {e})",
                p.display()
            ));
        }
    };
    if !meta.is_file() {
        return Some(format!(
            "missing binary {written}: {} is not a file",
            p.display()
        ));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        if meta.permissions().mode() & 0o111 == 0 {
            return Some(format!(
                "binary {written} is not executable (chmod +x {})",
                p.display()
            ));
        }
    }
    None
}

impl Checker<'_> {
    /// Check each node on its own (everything but inputs), then the inputs against the others.
    pub(crate) fn nodes(
        &mut self,
        raw: &[RawNode],
        raw_machines: &[RawMachine],
        machines: &[Machine],
    ) -> Vec<Draft> {
        let mut ids: HashMap<&str, usize> = HashMap::new();
        let mut drafts = Vec::with_capacity(raw.len());
        for (k, n) in raw.iter().enumerate() {
            let at = format!("nodes[{k}]");
            if !is_name(&n.id, MAX_ID_LEN) {
                self.at(
                    &format!("{at}.id"),
                    format!(
                        "node id \"{}\" must be 1 to {MAX_ID_LEN} characters from A-Z a-z 0-9 _ -",
                        n.id
                    ),
                );
            }
            if let Some(first) = ids.get(n.id.as_str()) {
                let first_line = self.line(&format!("nodes[{first}]"));
                self.at(
                    &format!("{at}.id"),
                    format!(
                        "duplicate node id \"{}\" (first used{})",
                        n.id,
                        first_line.map_or(String::new(), |l| format!(" at line {l}"))
                    ),
                );
            } else {
                ids.insert(&n.id, k);
            }
            drafts.push(self.node_alone(k, n, raw_machines, machines));
        }
        for (k, n) in raw.iter().enumerate() {
            self.inputs(k, n, raw, &ids, &mut drafts);
        }
        drafts
    }

    fn node_alone(
        &mut self,
        k: usize,
        n: &RawNode,
        raw_machines: &[RawMachine],
        machines: &[Machine],
    ) -> Draft {
        let at = format!("nodes[{k}]");
        let id = &n.id;
        let (operator, program) = self.program(k, n);

        // The machine, and whether the operator may run there.
        if !raw_machines.iter().any(|m| m.id == n.machine) {
            let known: Vec<&str> = raw_machines.iter().map(|m| m.id.as_str()).collect();
            self.at(
                &format!("{at}.machine"),
                format!(
                    "node {id}: unknown machine \"{}\" (machines: {})",
                    n.machine,
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ),
            );
        } else if let (Some(op), Some(m)) = (operator, machines.iter().find(|m| m.id == n.machine))
        {
            let wanted = match op.placement() {
                Placement::Vehicle => Some(MachineRole::Vehicle),
                Placement::Ground => Some(MachineRole::Ground),
                Placement::Any => None,
            };
            if let Some(want) = wanted.filter(|w| *w != m.role) {
                self.at(
                    &format!("{at}.machine"),
                    format!(
                        "role mismatch: node {id} ({op}) must run on a {want} machine, but \
                         machine {} has role {}",
                        m.id, m.role
                    ),
                );
            }
        }

        let restart = match n.restart.parse::<RestartPolicy>() {
            Ok(r) => Some(r),
            Err(_) => {
                self.at(
                    &format!("{at}.restart"),
                    format!(
                        "node {id}: restart \"{}\" is not never, on-failure or always",
                        n.restart
                    ),
                );
                None
            }
        };

        let mut outputs: Vec<String> = Vec::new();
        for (j, o) in n.outputs.iter().enumerate() {
            let line = self
                .exact(&format!("{at}.outputs[{j}]"))
                .or_else(|| self.line(&format!("{at}.outputs")));
            if outputs.contains(o) {
                self.at_line(line, format!("node {id} lists output {o} twice"));
                continue;
            }
            if let Some(op) = operator
                && op.output(o).is_none()
            {
                self.at_line(
                    line,
                    format!(
                        "node {id} lists output {o}, which a {op} node does not have \
                         (outputs: {})",
                        port_names(op.outputs())
                    ),
                );
            }
            outputs.push(o.clone());
        }

        if let Some(g) = &n.group
            && !is_name(g, MAX_ID_LEN)
        {
            self.at(
                &format!("{at}.group"),
                format!(
                    "node {id}: group \"{g}\" must be 1 to {MAX_ID_LEN} characters from A-Z a-z \
                     0-9 _ -"
                ),
            );
        }
        let config = operator.and_then(|op| self.config(k, id, op, &n.config));
        Draft {
            id: id.clone(),
            operator,
            program,
            machine: n.machine.clone(),
            inputs: Vec::new(),
            triggers: Vec::new(),
            outputs,
            group: n.group.clone(),
            restart,
            max_restarts: n.max_restarts,
            config,
            line: self.line(&at),
        }
    }

    /// The operator and the program of node `k`: `crate`, or `path` with `interface`.
    fn program(&mut self, k: usize, n: &RawNode) -> (Option<Operator>, Option<Program>) {
        let at = format!("nodes[{k}]");
        let id = &n.id;
        match (&n.krate, &n.path) {
            (Some(_), Some(_)) => {
                self.at(
                    &at,
                    format!("node {id}: give either `crate` or `path`, not both"),
                );
                (None, None)
            }
            (None, None) => {
                self.at(
                    &at,
                    format!(
                        "node {id}: needs `crate:` (a built-in operator: {}) or `path:` (an \
                         executable) with `interface:`",
                        known_crates()
                    ),
                );
                (None, None)
            }
            (Some(krate), None) => {
                if n.interface.is_some() {
                    self.at(
                        &format!("{at}.interface"),
                        format!(
                            "node {id}: `interface` goes with `path`; a `crate` node has its \
                             crate's"
                        ),
                    );
                }
                match Operator::from_crate_name(krate) {
                    Some(op) => (Some(op), Some(Program::BuiltIn)),
                    None => {
                        self.at(
                            &format!("{at}.crate"),
                            format!("unknown node crate {krate} (known: {})", known_crates()),
                        );
                        (None, None)
                    }
                }
            }
            (None, Some(path)) => {
                let resolved = self.resolve(path);
                if let Some(why) = binary_problem(path, &resolved) {
                    self.at(&format!("{at}.path"), format!("node {id}: {why}"));
                }
                let program = Some(Program::External(resolved));
                match &n.interface {
                    None => {
                        self.at(
                            &format!("{at}.path"),
                            format!(
                                "node {id}: `path` needs `interface:` naming the operator the \
                                 program speaks ({})",
                                known_operators()
                            ),
                        );
                        (None, program)
                    }
                    Some(iface) => match iface.parse::<Operator>() {
                        Ok(op) => (Some(op), program),
                        Err(_) => {
                            self.at(
                                &format!("{at}.interface"),
                                format!(
                                    "node {id}: unknown interface {iface} (known: {})",
                                    known_operators()
                                ),
                            );
                            (None, program)
                        }
                    },
                }
            }
        }
    }

    /// Check the inputs of node `k` against the other nodes.
    fn inputs(
        &mut self,
        k: usize,
        n: &RawNode,
        raw: &[RawNode],
        ids: &HashMap<&str, usize>,
        drafts: &mut [Draft],
    ) {
        let at = format!("nodes[{k}]");
        let id = &n.id;
        let Some(op) = drafts[k].operator else {
            return;
        };
        let mut seen: Vec<&str> = Vec::new();
        for (name, source) in &n.inputs.0 {
            let line = self.line(&format!("{at}.inputs.{name}"));
            let many = op.input(name).is_some_and(|p| p.many);
            if seen.contains(&name.as_str()) && !many {
                self.at_line(
                    line,
                    format!(
                        "input {name} of node {id} is given twice (it takes one source; \
                         {} is for the inputs that take every vehicle's)",
                        crate::EVERY
                    ),
                );
                continue;
            }
            seen.push(name);
            let Some(port) = op.input(name) else {
                self.at_line(
                    line,
                    format!(
                        "unknown input: node {id} ({op}) has no input {name} (inputs: {})",
                        port_names(op.inputs())
                    ),
                );
                continue;
            };
            let parts = source
                .split_once('/')
                .filter(|(a, b)| !a.is_empty() && !b.is_empty() && !b.contains('/'));
            let Some((from, output)) = parts else {
                self.at_line(
                    line,
                    format!(
                        "input {name} of node {id}: source \"{source}\" is not of the form \
                         node/output"
                    ),
                );
                continue;
            };
            let Some(&src) = ids.get(from) else {
                self.at_line(
                    line,
                    format!(
                        "dangling input: no node {from} (input {name} of node {id} reads {source})"
                    ),
                );
                continue;
            };
            let src_op = drafts[src].operator;
            let src_port = src_op.and_then(|o| o.output(output));
            match (src_op, src_port) {
                (Some(o), None) => {
                    self.at_line(
                        line,
                        format!(
                            "input {name} of node {id}: node {from} is a {o}, which has no \
                             output {output} (outputs: {})",
                            port_names(o.outputs())
                        ),
                    );
                    continue;
                }
                (_, Some(out)) if out.ty != port.ty => {
                    self.at_line(
                        line,
                        format!(
                            "type mismatch: input {name} of node {id} expects {}, but \
                             {from}/{output} carries {}",
                            port.ty, out.ty
                        ),
                    );
                    continue;
                }
                _ => {}
            }
            if !raw[src].outputs.iter().any(|o| o == output) {
                self.at_line(
                    line,
                    format!(
                        "input {name} of node {id}: node {from} does not list {output} in its \
                         `outputs`"
                    ),
                );
            }
            if port.role == InputRole::Trigger {
                drafts[k].triggers.push((src, line));
            }
            drafts[k].inputs.push(Input {
                name: name.clone(),
                node: from.to_string(),
                output: output.to_string(),
                line: line.unwrap_or(1),
            });
        }
        for p in op.inputs() {
            if !seen.contains(&p.name) && !p.many {
                self.at(
                    &format!("{at}.inputs"),
                    format!(
                        "missing input: node {id} ({op}) needs input {} ({}); every input is \
                         required",
                        p.name, p.ty
                    ),
                );
            }
        }
    }

    /// Whether `clock.source` names a node of a clock-capable operator; a problem if not.
    pub(crate) fn clock_source(&mut self, source: &str, raw: &[RawNode], drafts: &[Draft]) -> bool {
        match raw.iter().position(|n| n.id == source) {
            None => {
                let ids: Vec<&str> = raw.iter().map(|n| n.id.as_str()).collect();
                self.at(
                    "clock.source",
                    format!(
                        "clock.source \"{source}\" names no node (nodes: {})",
                        if ids.is_empty() {
                            "none".to_string()
                        } else {
                            ids.join(", ")
                        }
                    ),
                );
                false
            }
            Some(k) => match drafts[k].operator {
                Some(op) if op.clock_capable() => true,
                Some(op) => {
                    self.at(
                        "clock.source",
                        format!(
                            "clock.source \"{source}\" is a {op} node; only a simulator or fleet-simulator node can \
                             drive the clock"
                        ),
                    );
                    false
                }
                None => false,
            },
        }
    }
}
