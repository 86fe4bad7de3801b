//! Every rule of the format, checked on the raw file; every problem collected, with its line.

pub(crate) mod config;
mod cycles;
mod nodes;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::GraphProblem;
use crate::lines::LineIndex;
use crate::load::Overrides;
use crate::model::{
    Clock, ClockMode, Graph, MODELS, Machine, MachineRole, Network, NodeConfig, PoseKind, WorldSpec,
};
use crate::raw::{RawGraph, RawMachine, RawWorld};

/// The most rooms a launched graph's map may have: the payloads between nodes carry at most
/// this many rooms.
pub const MAX_ROOMS: usize = 32;

/// The longest mission name.
pub const MAX_MISSION_LEN: usize = 32;

/// The longest node or machine id.
pub const MAX_ID_LEN: usize = 64;

/// The version of the format this crate reads.
pub const FORMAT_VERSION: u64 = 1;

/// What the checks share: the line index, the graph's folder, the problems so far.
pub(crate) struct Checker<'a> {
    ix: LineIndex,
    dir: PathBuf,
    pub(crate) overrides: &'a Overrides,
    problems: Vec<GraphProblem>,
    /// Where each machine and node of the expanded graph came from in the file.
    origins: Option<crate::fleet::Origins>,
}

/// Whether `s` is 1 to `max` characters from `A-Z a-z 0-9 _ -`.
pub(crate) fn is_name(s: &str, max: usize) -> bool {
    !s.is_empty()
        && s.len() <= max
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// `"overridden"` hint for messages about a value that came from the overrides.
fn origin(overridden: bool) -> &'static str {
    if overridden {
        " (from the overrides)"
    } else {
        ""
    }
}

impl<'a> Checker<'a> {
    /// The line of `path` (or its nearest ancestor) in the file; `nodes[k]` and `machines[k]`
    /// of the expanded graph are found at the entry they came from (a template's).
    pub(crate) fn line(&self, path: &str) -> Option<usize> {
        self.ix.line(&self.in_file(path))
    }

    /// The line of exactly `path`, if the file has it.
    pub(crate) fn exact(&self, path: &str) -> Option<usize> {
        self.ix.exact(&self.in_file(path))
    }

    /// `path` of the expanded graph as a path of the file.
    fn in_file(&self, path: &str) -> String {
        let Some(o) = &self.origins else {
            return path.to_string();
        };
        for (list, origin) in [("nodes[", &o.nodes), ("machines[", &o.machines)] {
            if let Some(rest) = path.strip_prefix(list)
                && let Some((k, tail)) = rest.split_once(']')
                && let Ok(k) = k.parse::<usize>()
                && let Some(from) = origin.get(k)
            {
                return format!("{list}{from}]{tail}");
            }
        }
        path.to_string()
    }

    /// Record a problem at the line of `path`.
    pub(crate) fn at(&mut self, path: &str, message: impl Into<String>) {
        let line = self.line(path);
        self.problems.push(GraphProblem::new(line, message));
    }

    /// Record a problem at `line`.
    pub(crate) fn at_line(&mut self, line: Option<usize>, message: impl Into<String>) {
        self.problems.push(GraphProblem::new(line, message));
    }

    /// Record a problem about a value that may have come from the overrides: no line then.
    fn at_value(&mut self, path: &str, overridden: bool, message: impl Into<String>) {
        let line = if overridden { None } else { self.line(path) };
        let message = format!("{}{}", message.into(), origin(overridden));
        self.problems.push(GraphProblem::new(line, message));
    }

    /// `p` resolved against the graph's folder (as written when that is `.`).
    pub(crate) fn resolve(&self, p: &str) -> PathBuf {
        if self.dir == Path::new(".") {
            PathBuf::from(p)
        } else {
            self.dir.join(p)
        }
    }
}

/// Check `raw` (the text of the file at `path`, with `overrides` applied) and build the graph,
/// or give every problem found.
pub(crate) fn build(
    raw: RawGraph,
    text: &str,
    path: &Path,
    overrides: &Overrides,
) -> Result<Graph, Vec<GraphProblem>> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut c = Checker {
        ix: LineIndex::new(text),
        dir: dir.clone(),
        overrides,
        problems: Vec::new(),
        origins: None,
    };
    let (raw, fleet, origins) = c.expand(&raw);
    c.origins = Some(origins);

    if raw.version != FORMAT_VERSION {
        c.at(
            "version",
            format!(
                "version {} is not supported; this build reads version {FORMAT_VERSION}",
                raw.version
            ),
        );
    }
    let mission = overrides
        .mission
        .clone()
        .unwrap_or_else(|| raw.mission.clone());
    if !is_name(&mission, MAX_MISSION_LEN) {
        c.at_value(
            "mission",
            overrides.mission.is_some(),
            format!(
                "mission name \"{mission}\" must be 1 to {MAX_MISSION_LEN} characters from \
                 A-Z a-z 0-9 _ - (it names Zenoh keys and shared-memory files)"
            ),
        );
    }

    let clock = c.clock(&raw);
    let (world, map) = c.world(&raw.world);
    let network = c.network(&raw.network.listen);
    let machines = c.machines(&raw.machines);
    let nodes = c.nodes(&raw.nodes, &raw.machines, &machines);
    // A real autopilot keeps the wall clock: MAVLink backends fly realtime graphs only.
    for (k, d) in nodes.iter().enumerate() {
        if let Some(NodeConfig::LowLevelControl {
            backend: crate::model::Backend::Mavlink { .. },
            ..
        }) = &d.config
            && clock.mode == ClockMode::Lockstep
        {
            c.at(
                &format!("nodes[{k}].config.backend"),
                format!(
                    "node {}: backend mavlink flies a real autopilot, which keeps the wall clock: set clock.mode: realtime",
                    d.id
                ),
            );
        }
    }
    // A process group is one process: on one machine.
    let mut group_machine: HashMap<&str, (&str, &str)> = HashMap::new();
    for (k, d) in nodes.iter().enumerate() {
        let Some(g) = &d.group else { continue };
        match group_machine.get(g.as_str()) {
            Some((m, first)) if *m != d.machine => {
                c.at(
                    &format!("nodes[{k}].group"),
                    format!(
                        "node {}: group {g} runs on machine {m} (node {first}), but this node on \
                         {}: a group is one process on one machine",
                        d.id, d.machine
                    ),
                );
            }
            Some(_) => {}
            None => {
                group_machine.insert(g, (&d.machine, &d.id));
            }
        }
        if matches!(d.program, Some(crate::model::Program::External(_))) {
            c.at(
                &format!("nodes[{k}].group"),
                format!(
                    "node {}: a process group runs built-in operators (`crate:`) as threads; \
                     a `path:` program is a process of its own",
                    d.id
                ),
            );
        }
        if nodes.iter().any(|n| n.id == *g) {
            c.at(
                &format!("nodes[{k}].group"),
                format!(
                    "node {}: group {g} has the name of a node; name it apart",
                    d.id
                ),
            );
        }
    }
    // Loops are judged against a valid clock source only; a bad one is reported by itself.
    if c.clock_source(&clock.source, &raw.nodes, &nodes) {
        c.cycles(&clock.source, &nodes);
    }

    let mut problems = c.problems;
    problems.sort_by_key(|p| (p.line.is_none(), p.line));
    // A template's replicas share its lines: one problem each.
    problems.dedup_by(|a, b| a.line == b.line && a.message == b.message);
    let nodes: Option<Vec<_>> = nodes.into_iter().map(nodes::Draft::finish).collect();
    match (problems.is_empty(), map, nodes) {
        (true, Some(map), Some(nodes)) => Ok(Graph {
            path: path.to_path_buf(),
            dir,
            mission,
            clock,
            world,
            network,
            fleet,
            machines,
            nodes,
            map,
        }),
        _ if problems.is_empty() => Err(vec![GraphProblem::new(
            None,
            "the graph is incomplete although no rule is broken (a bug: please report it)",
        )]),
        _ => Err(problems),
    }
}

impl Checker<'_> {
    fn clock(&mut self, raw: &RawGraph) -> Clock {
        let mode = match self.overrides.clock_mode {
            Some(m) => m,
            None => match raw.clock.mode.parse::<ClockMode>() {
                Ok(m) => m,
                Err(_) => {
                    self.at(
                        "clock.mode",
                        format!(
                            "clock.mode \"{}\" is not lockstep or realtime",
                            raw.clock.mode
                        ),
                    );
                    ClockMode::Lockstep
                }
            },
        };
        let dt_s = raw.clock.dt_s;
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0) {
            self.at(
                "clock.dt_s",
                format!("clock.dt_s is {dt_s}; a tick must be > 0 and <= 1 second"),
            );
        }
        Clock {
            mode,
            source: raw.clock.source.clone(),
            dt_s,
        }
    }

    fn world(&mut self, raw: &RawWorld) -> (WorldSpec, Option<scoutflow_map::Map>) {
        let ov = self.overrides;
        let map_path = match &ov.map {
            Some(p) => p.clone(),
            None => self.resolve(&raw.map),
        };
        let map_overridden = ov.map.is_some();
        let map = if !map_overridden && raw.map.trim().is_empty() {
            self.at("world.map", "world.map is empty; name a map file");
            None
        } else {
            match scoutflow_map::load_map(&map_path) {
                Ok(map) => Some(map),
                Err(e) => {
                    for line in e.to_string().lines() {
                        self.at_value("world.map", map_overridden, format!("world.map: {line}"));
                    }
                    None
                }
            }
        };
        if let Some(m) = &map {
            if m.rooms.len() > MAX_ROOMS {
                self.at_value(
                    "world.map",
                    map_overridden,
                    format!(
                        "world.map: map {} has {} rooms; a launched graph carries at most \
                         {MAX_ROOMS}",
                        map_path.display(),
                        m.rooms.len()
                    ),
                );
            }
            if raw.start >= m.starts.len() {
                self.at(
                    "world.start",
                    format!(
                        "world.start is {}, but map {} has {} start pose(s) (0 to {})",
                        raw.start,
                        map_path.display(),
                        m.starts.len(),
                        m.starts.len().saturating_sub(1)
                    ),
                );
            }
        }
        if !MODELS.contains(&raw.model.as_str()) {
            self.at(
                "world.model",
                format!(
                    "world.model \"{}\" is not one of {}",
                    raw.model,
                    MODELS.join(", ")
                ),
            );
        }
        let pose = match ov.pose {
            Some(p) => p,
            None => raw.pose.parse::<PoseKind>().unwrap_or_else(|_| {
                self.at(
                    "world.pose",
                    format!("world.pose \"{}\" is not clean or noisy", raw.pose),
                );
                PoseKind::Clean
            }),
        };
        let time_limit_s = ov.time_limit_s.unwrap_or(raw.time_limit_s);
        if !(time_limit_s.is_finite() && time_limit_s > 0.0) {
            self.at_value(
                "world.time_limit_s",
                ov.time_limit_s.is_some(),
                format!("world.time_limit_s is {time_limit_s}; it must be > 0"),
            );
        }
        if !(raw.threshold.is_finite() && raw.threshold > 0.0 && raw.threshold <= 1.0) {
            self.at(
                "world.threshold",
                format!("world.threshold is {}; it must be in (0, 1]", raw.threshold),
            );
        }
        if !(raw.view_radius_m.is_finite() && raw.view_radius_m > 0.0) {
            self.at(
                "world.view_radius_m",
                format!(
                    "world.view_radius_m is {}; it must be > 0",
                    raw.view_radius_m
                ),
            );
        }
        let world = WorldSpec {
            map: map_path,
            start: raw.start,
            model: raw.model.clone(),
            pose,
            seed: ov.seed.unwrap_or(raw.seed),
            time_limit_s,
            threshold: raw.threshold,
            view_radius_m: raw.view_radius_m,
        };
        (world, map)
    }

    fn network(&mut self, listen: &str) -> Network {
        let listen = self
            .overrides
            .listen
            .clone()
            .unwrap_or_else(|| listen.to_string());
        if let Err(why) = check_endpoint(&listen) {
            self.at_value(
                "network.listen",
                self.overrides.listen.is_some(),
                format!("network.listen \"{listen}\" is not tcp/HOST:PORT or udp/HOST:PORT: {why}"),
            );
        }
        Network { listen }
    }

    fn machines(&mut self, raw: &[RawMachine]) -> Vec<Machine> {
        let mut out = Vec::new();
        let mut ids: HashMap<&str, usize> = HashMap::new();
        let mut vehicles: HashMap<u32, &str> = HashMap::new();
        for (k, m) in raw.iter().enumerate() {
            let at = format!("machines[{k}]");
            if !is_name(&m.id, MAX_ID_LEN) {
                self.at(
                    &format!("{at}.id"),
                    format!(
                        "machine id \"{}\" must be 1 to {MAX_ID_LEN} characters from \
                         A-Z a-z 0-9 _ -",
                        m.id
                    ),
                );
            }
            if let Some(first) = ids.get(m.id.as_str()) {
                let first_line = self.line(&format!("machines[{first}]"));
                self.at(
                    &format!("{at}.id"),
                    format!(
                        "duplicate machine id \"{}\" (first used{})",
                        m.id,
                        first_line.map_or(String::new(), |l| format!(" at line {l}"))
                    ),
                );
                continue;
            }
            ids.insert(&m.id, k);
            let role = match m.role.parse::<MachineRole>() {
                Ok(r) => r,
                Err(_) => {
                    self.at(
                        &format!("{at}.role"),
                        format!(
                            "machine {}: role \"{}\" is not ground or vehicle",
                            m.id, m.role
                        ),
                    );
                    continue;
                }
            };
            match (role, m.vehicle) {
                (MachineRole::Vehicle, None) => self.at(
                    &at,
                    format!("machine {} is a vehicle but has no `vehicle:` number", m.id),
                ),
                (MachineRole::Ground, Some(_)) => self.at(
                    &format!("{at}.vehicle"),
                    format!(
                        "machine {} is ground; `vehicle:` is only for vehicle machines",
                        m.id
                    ),
                ),
                (MachineRole::Vehicle, Some(v)) => {
                    if let Some(other) = vehicles.get(&v) {
                        self.at(
                            &format!("{at}.vehicle"),
                            format!(
                                "vehicle number {v} of machine {} is already machine {other}'s",
                                m.id
                            ),
                        );
                    } else {
                        vehicles.insert(v, &m.id);
                    }
                }
                (MachineRole::Ground, None) => {}
            }
            out.push(Machine {
                id: m.id.clone(),
                role,
                vehicle: m.vehicle,
            });
        }
        out
    }
}

/// Why `s` is not `tcp/HOST:PORT` or `udp/HOST:PORT` with a numeric port.
pub(crate) fn check_endpoint(s: &str) -> Result<(), String> {
    let Some((proto, addr)) = s.split_once('/') else {
        return Err("no protocol (tcp/ or udp/)".to_string());
    };
    if proto != "tcp" && proto != "udp" {
        return Err(format!("protocol \"{proto}\" is not tcp or udp"));
    }
    let Some((host, port)) = addr.rsplit_once(':') else {
        return Err("no :PORT".to_string());
    };
    if host.is_empty() {
        return Err("no HOST".to_string());
    }
    if host.chars().any(|c| c.is_whitespace() || c == '/') {
        return Err(format!("host \"{host}\" has a space or a /"));
    }
    let bracketed = host.starts_with('[') || host.ends_with(']');
    if bracketed && !(host.len() > 2 && host.starts_with('[') && host.ends_with(']')) {
        return Err(format!("host \"{host}\" has unbalanced brackets"));
    }
    if !bracketed && host.contains(':') {
        return Err("an IPv6 host must be in brackets, [::1]".to_string());
    }
    if port.is_empty() || !port.chars().all(|c| c.is_ascii_digit()) {
        return Err(format!("port \"{port}\" is not a number"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(format!("port {port} is not in 1 to 65535")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints() {
        for good in [
            "tcp/127.0.0.1:7447",
            "udp/0.0.0.0:1",
            "tcp/localhost:65535",
            "tcp/[::1]:7447",
        ] {
            assert_eq!(check_endpoint(good), Ok(()), "{good}");
        }
        for bad in [
            "",
            "127.0.0.1:7447",
            "http/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/:7447",
            "tcp/127.0.0.1:port",
            "tcp/127.0.0.1:70000",
            "tcp/127.0.0.1:0",
            "tcp/127.0.0.1:-1",
            "tcp/::1:7447",
            "tcp/[::1:7447",
            "tcp/a b:1",
        ] {
            assert!(check_endpoint(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn names() {
        assert!(is_name("demo_2-x", 32));
        assert!(!is_name("", 32));
        assert!(!is_name("a b", 32));
        assert!(!is_name("a/b", 32));
        assert!(!is_name("é", 32));
        assert!(is_name(&"a".repeat(32), 32));
        assert!(!is_name(&"a".repeat(33), 32));
    }
}
