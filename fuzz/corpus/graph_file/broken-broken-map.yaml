# expect: 10: room "r1": overlaps room "r0"
# Broken on purpose: a map the map loader refuses (its own problems appear under world.map).
version: 1
mission: broken
clock:
  mode: lockstep
  source: simulator
  dt_s: 0.05
world:
  map: ../../maps/broken/overlapping-rooms.yaml
network:
  listen: tcp/127.0.0.1:7447
machines:
  - id: ground
    role: ground
  - id: uav0
    role: vehicle
    vehicle: 0
nodes:
  - id: simulator
    crate: scoutflow-simulator
    machine: uav0
    inputs:
      command: low-level-control/command
      status: map-manager/status
    outputs: [pose]
  - id: map-manager
    crate: scoutflow-map-manager
    machine: uav0
    inputs:
      pose: simulator/pose
      plan: global-planner/plan
    outputs: [observation, global, status, progress]
  - id: local-planner
    crate: scoutflow-local-planner
    machine: uav0
    inputs:
      observation: map-manager/observation
    outputs: [setpoint]
  - id: low-level-control
    crate: scoutflow-low-level-control
    machine: uav0
    inputs:
      setpoint: local-planner/setpoint
    outputs: [command]
  - id: global-planner
    crate: scoutflow-global-planner
    machine: ground
    inputs:
      global: map-manager/global
    outputs: [plan]
  - id: ground-station
    crate: scoutflow-ground-station
    machine: ground
    inputs:
      progress: map-manager/progress
    outputs: []
