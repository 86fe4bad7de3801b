# expect: 16: needs a `fleet:` section
# Broken on purpose: a template ({v} in an id) without a `fleet:` section.
version: 1
mission: broken
clock:
  mode: lockstep
  source: simulator
  dt_s: 0.05
world:
  map: ../../../maps/case3-four-rooms.yaml
network:
  listen: tcp/127.0.0.1:7447
machines:
  - id: ground
    role: ground
  - id: uav{v}
    role: vehicle
nodes:
  - id: simulator
    crate: scoutflow-fleet-simulator
    machine: ground
    inputs:
      report: vehicle{*}/report
    outputs: [tick]
  - id: vehicle{v}
    crate: scoutflow-swarm-vehicle
    machine: uav{v}
    inputs:
      tick: simulator/tick
      peers: vehicle{*}/swarm
    outputs: [report, swarm, progress]
