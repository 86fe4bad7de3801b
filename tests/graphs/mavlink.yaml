# A good graph: the demo mission flown by a PX4 autopilot over MAVLink 2 instead of the
# simulator. The only changes from dataflow.yaml: low-level control's `backend: mavlink` with
# the autopilot's address, and a realtime clock (a real vehicle keeps the wall clock). The
# vehicle node (id simulator) then talks to the autopilot: pose from LOCAL_POSITION_NED and
# ATTITUDE, commands out as velocity setpoints with the height held; nothing else in the graph
# changes. Every field of config.mavlink is in docs/mavlink.md.
# PX4 SITL sends its offboard MAVLink stream to UDP 14540 (docs/mavlink.md); tests/mavlink_graph.rs
# flies this graph against a pymavlink autopilot stand-in on a port of its own.
version: 1
mission: mavlink-demo
clock:
  mode: realtime
  source: simulator
  dt_s: 0.05
world:
  map: ../../maps/case1-empty.yaml
  time_limit_s: 600
network:
  listen: tcp/127.0.0.1:7449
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
        address: udpin:0.0.0.0:14540   # where PX4 sends (SITL: 14540); serial:/dev/ttyACM0:57600 on a vehicle
        anchor: start                  # the autopilot's first pose is the map's start pose
        hold_altitude_m: 1.5           # the height flown (every setpoint's z)
        height_reference: auto         # above the floor from PX4's downward rangefinder when it reports one, else above PX4's local origin; estimate: always the latter
        takeover_modes: [hold, position]  # an airborne, armed vehicle in these modes is taken over
        takeoff: false                 # true: arm a landed vehicle, PX4's own take-off, then OFFBOARD
  - id: global-planner
    crate: scoutflow-global-planner
    machine: ground
    inputs:
      global: map-manager/global
    outputs: [plan]
    restart: on-failure
  - id: ground-station
    crate: scoutflow-ground-station
    machine: ground
    inputs:
      progress: map-manager/progress
    outputs: []
    restart: on-failure
