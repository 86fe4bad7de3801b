# expect: 27: a fleet simulator is not restarted (it keeps no journal
# Broken on purpose: a fleet simulator with a restart policy.
version: 1
mission: broken
clock:
  mode: lockstep
  source: simulator
  dt_s: 0.05
fleet:
  vehicles: 2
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
    restart: on-failure
  - id: vehicle{v}
    crate: scoutflow-swarm-vehicle
    machine: uav{v}
    inputs:
      tick: simulator/tick
      peers: vehicle{*}/swarm
    outputs: [report, swarm, progress]
