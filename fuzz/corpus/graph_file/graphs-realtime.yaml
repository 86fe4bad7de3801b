# A good graph: the demo mission on a realtime clock (one 0.05 s tick per 0.05 s of wall time)
# with every optional config field of the simulator, low-level control and ground station set.
# Transports are the demo's: the loop on uav0 in shared memory, global/plan/progress over Zenoh.
version: 1
mission: realtime-demo
clock:
  mode: realtime
  source: simulator
  dt_s: 0.05
world:
  map: ../../maps/case3-four-rooms.yaml
  start: 0
  model: iris
  pose: noisy
  seed: 7
  time_limit_s: 600
  threshold: 0.5
  view_radius_m: 1.0
network:
  listen: tcp/127.0.0.1:7448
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
    config:
      trace: out/realtime-trace.jsonl   # written, relative to this file's folder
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
    config:
      backend: simulator
      setpoint_timeout_s: 0.5
  - id: global-planner
    crate: scoutflow-global-planner
    machine: ground
    inputs:
      global: map-manager/global
    outputs: [plan]
    restart: on-failure
    config:
      planner: exact
  - id: ground-station
    crate: scoutflow-ground-station
    machine: ground
    inputs:
      progress: map-manager/progress
    outputs: []
    restart: always
    max_restarts: 5
    config:
      print_every_s: 2
