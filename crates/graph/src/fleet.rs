//! Fleet graphs: a vehicle template replicated once per vehicle, before any rule is checked.
//!
//! A graph with a `fleet:` section (`vehicles: N`, or `scoutflow launch --vehicles N`) may
//! give machines and nodes ids with `{v}` in them: each such entry is a template, written once
//! and replicated for v = 0 .. N-1, `{v}` replaced by the number in its id, its `machine` and
//! its inputs' sources; a template machine must be a vehicle, and its vehicle number is v. An
//! input source with `{*}` (`vehicle{*}/report`) stands for every vehicle's: the input gets
//! one source per vehicle, except, in a template node, its own vehicle's (so `peers:
//! vehicle{*}/swarm` is every other vehicle's). Only inputs that take many sources accept it
//! ([`crate::PortSpec::many`]). Every check then runs on the replicas, and a problem in a
//! replica is reported at the template's line.

use crate::raw::{RawGraph, RawMachine, RawNode};

use super::validate::Checker;

/// In an id, the vehicle number of the replica.
pub const TEMPLATE: &str = "{v}";
/// In an input source, every vehicle.
pub const EVERY: &str = "{*}";
/// The most vehicles a fleet graph replicates (vehicle sets are 64-bit masks).
pub const MAX_FLEET: u32 = 64;

/// Where each entry of the expanded graph came from: its index in the file.
#[derive(Debug, Clone, Default)]
pub(crate) struct Origins {
    pub machines: Vec<usize>,
    pub nodes: Vec<usize>,
}

impl Checker<'_> {
    /// `raw` with its templates replicated (the file's `fleet.vehicles`, or the override),
    /// and where each entry came from; problems with the templates are recorded.
    pub(crate) fn expand(&mut self, raw: &RawGraph) -> (RawGraph, Option<u32>, Origins) {
        let overridden = self.overrides.vehicles;
        let vehicles = match (&raw.fleet, overridden) {
            (None, Some(n)) => {
                self.at_line(
                    None,
                    format!(
                        "--vehicles {n} (from the overrides): the graph has no `fleet:` section, \
                         so it flies the vehicles it lists; a fleet graph replicates a vehicle \
                         template (see dataflow-fleet.yaml)"
                    ),
                );
                None
            }
            (Some(f), o) => {
                let n = o.unwrap_or(f.vehicles);
                if n == 0 || n > MAX_FLEET {
                    let at = if o.is_some() {
                        None
                    } else {
                        self.line("fleet.vehicles")
                    };
                    self.at_line(
                        at,
                        format!(
                            "fleet.vehicles is {n}; a fleet flies 1 to {MAX_FLEET} vehicles{}",
                            if o.is_some() {
                                " (from the overrides)"
                            } else {
                                ""
                            }
                        ),
                    );
                    None
                } else {
                    Some(n)
                }
            }
            (None, None) => None,
        };
        let count = vehicles.unwrap_or(0);
        let mut out = raw.clone();
        let mut origins = Origins::default();
        out.machines.clear();
        for (k, m) in raw.machines.iter().enumerate() {
            if !m.id.contains(TEMPLATE) {
                out.machines.push(m.clone());
                origins.machines.push(k);
                continue;
            }
            self.template_machine(k, m, raw.fleet.is_some());
            for v in 0..count {
                out.machines.push(RawMachine {
                    id: m.id.replace(TEMPLATE, &v.to_string()),
                    role: m.role.clone(),
                    vehicle: Some(v),
                });
                origins.machines.push(k);
            }
        }
        out.nodes.clear();
        for (k, n) in raw.nodes.iter().enumerate() {
            let template = n.id.contains(TEMPLATE);
            if !template {
                if n.machine.contains(TEMPLATE)
                    || n.inputs.0.iter().any(|(_, s)| s.contains(TEMPLATE))
                {
                    self.at(
                        &format!("nodes[{k}]"),
                        format!(
                            "node {}: only a template node ({TEMPLATE} in its id) may use \
                             {TEMPLATE}; write {EVERY} for every vehicle's output",
                            n.id
                        ),
                    );
                }
                out.nodes.push(replica(n, None, count));
                origins.nodes.push(k);
                continue;
            }
            if raw.fleet.is_none() {
                self.at(
                    &format!("nodes[{k}].id"),
                    format!(
                        "node {}: {TEMPLATE} in an id replicates it once per vehicle, which \
                         needs a `fleet:` section (fleet: {{vehicles: 4}})",
                        n.id
                    ),
                );
            }
            for v in 0..count {
                out.nodes.push(replica(n, Some(v), count));
                origins.nodes.push(k);
            }
        }
        (out, vehicles, origins)
    }

    fn template_machine(&mut self, k: usize, m: &RawMachine, fleet: bool) {
        let at = format!("machines[{k}]");
        if !fleet {
            self.at(
                &format!("{at}.id"),
                format!(
                    "machine {}: {TEMPLATE} in an id replicates it once per vehicle, which needs \
                     a `fleet:` section (fleet: {{vehicles: 4}})",
                    m.id
                ),
            );
        }
        if m.role != "vehicle" {
            self.at(
                &format!("{at}.role"),
                format!(
                    "machine {}: a template machine ({TEMPLATE} in its id) is a vehicle, not {}",
                    m.id, m.role
                ),
            );
        }
        if m.vehicle.is_some() {
            self.at(
                &format!("{at}.vehicle"),
                format!(
                    "machine {}: a template machine's vehicle number is its {TEMPLATE}; leave \
                     `vehicle:` out",
                    m.id
                ),
            );
        }
    }
}

/// Node `n` for vehicle `v` (`None`: not a template), its `{*}` sources expanded over `count`
/// vehicles.
fn replica(n: &RawNode, v: Option<u32>, count: u32) -> RawNode {
    let sub = |s: &str| match v {
        Some(v) => s.replace(TEMPLATE, &v.to_string()),
        None => s.to_string(),
    };
    let mut r = n.clone();
    r.id = sub(&n.id);
    r.machine = sub(&n.machine);
    r.inputs.0.clear();
    for (name, source) in &n.inputs.0 {
        if source.contains(EVERY) {
            for w in (0..count).filter(|w| Some(*w) != v) {
                r.inputs
                    .0
                    .push((name.clone(), sub(&source.replace(EVERY, &w.to_string()))));
            }
        } else {
            r.inputs.0.push((name.clone(), sub(source)));
        }
    }
    r
}
