# expect: 10: fleet.vehicles is 0; a fleet flies 1 to 64 vehicles
# Broken on purpose: a fleet of no vehicles.
version: 1
mission: broken
clock:
  mode: lockstep
  source: simulator
  dt_s: 0.05
fleet:
  vehicles: 0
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
