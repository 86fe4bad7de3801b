# expect: 17: machine uav{v}: a template machine's vehicle number is its {v}; leave `vehicle:` out
# expect: 41: input progress of node ground-station is given twice (it takes one source; {*}
# Broken on purpose: {*} on an input that takes one source (the ground station follows one
# vehicle here), and a template machine with a number of its own.
version: 1
mission: broken
clock:
  mode: lockstep
  source: simulator
  dt_s: 0.05
fleet:
  vehicles: 3
world:
  map: ../../../maps/case3-four-rooms.yaml
machines:
  - id: uav{v}
    vehicle: 3
    role: vehicle
  - id: ground
    role: ground
network:
  listen: tcp/127.0.0.1:7447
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
  - id: ground-station
    crate: scoutflow-ground-station
    machine: ground
    inputs:
      progress: vehicle{*}/progress
