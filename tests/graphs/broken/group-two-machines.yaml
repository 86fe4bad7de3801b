# expect: 38: group onboard runs on machine uav0 (node simulator), but this node on ground: a group is one process on one machine
# Broken on purpose: a process group split over two machines.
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
  - id: uav0
    role: vehicle
    vehicle: 0
nodes:
  - id: simulator
    crate: scoutflow-simulator
    machine: uav0
    group: onboard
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
  - id: global-planner
    crate: scoutflow-global-planner
    machine: ground
    group: onboard
    inputs:
      global: map-manager/global
    outputs: [plan]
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
