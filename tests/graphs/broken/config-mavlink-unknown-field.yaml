# expect: 52: unknown field `hold_altitude`; config.mavlink takes address, anchor
# expect: 53: config.mavlink.limits is not set in the graph
# Broken on purpose: a misspelt MAVLink field (hold_altitude for hold_altitude_m) and limits,
# which are the mission's.
version: 1
mission: broken
clock:
  mode: realtime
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
    config:
      backend: mavlink
      mavlink:
        address: udpin:0.0.0.0:14540
        hold_altitude: 2.0
        limits: {max_vel_xy_mps: 2.0, max_yaw_rate_radps: 1.0}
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
