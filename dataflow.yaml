# Scoutflow dataflow graph: the demo mission. `scoutflow launch dataflow.yaml` runs it.
#
# One UAV searches the four rooms of case 3a (maps/case3-four-rooms.yaml). Each of the paper's
# modules is a node, one process each, running a built-in operator. The loop on the vehicle,
#
#   simulator --pose--> map-manager --observation--> local-planner --setpoint--> low-level-control
#       ^                                                                                |
#       +----------------------------------- command ------------------------------------+
#
# is driven by the simulator's clock; the map manager also answers each tick with its status,
# asks the global planner (on the ground) for the next room, and reports progress to the ground
# station.
#
# How each edge travels: over iceoryx2 shared memory (zero-copy) when both nodes run on the
# same machine, that machine is a vehicle, and the message type has a shared-memory form
# (every type but vehicle-status); over Zenoh, through the launcher's router at
# network.listen, otherwise. The edges of this graph (output -> input, type, transport):
#
#   low-level-control/command -> simulator.command           velocity-setpoint   shared memory
#   map-manager/status        -> simulator.status            map-status          shared memory
#   simulator/pose            -> map-manager.pose            pose                shared memory
#   global-planner/plan       -> map-manager.plan            plan                zenoh
#   map-manager/observation   -> local-planner.observation   observation         shared memory
#   local-planner/setpoint    -> low-level-control.setpoint  velocity-setpoint   shared memory
#   map-manager/global        -> global-planner.global       global-observation  zenoh
#   map-manager/progress      -> ground-station.progress     vehicle-status      zenoh
#
# Every relative path below is relative to this file's folder. The JSON schema
# crates/graph/dataflow.schema.json describes the format; the loader (crates/graph) checks
# far more and names the line of every problem before anything starts.

version: 1                        # the format version; only 1 exists
mission: demo                     # [A-Za-z0-9_-], 1-32 chars: names Zenoh keys and shared-memory files

clock:
  mode: lockstep                  # lockstep (sim advances when every node answered the tick) | realtime
  source: simulator               # id of the node that drives the clock (a simulator node);
                                  # every loop of trigger inputs must pass through it
  dt_s: 0.05                      # tick, seconds; > 0 and <= 1 (0.05 s: the map manager's 20 Hz)

world:
  map: maps/case3-four-rooms.yaml # relative to this file's folder; at most 32 rooms
  start: 0                        # index into the map's start poses (default 0)
  model: iris                     # vehicle model: basic | approximate | iris (default iris)
  pose: clean                     # clean | noisy pose for the map manager (default clean)
  seed: 0                         # seeds the simulator's pose noise (default 0)
  time_limit_s: 1800              # simulated seconds before the mission gives up (default 1800)
  threshold: 0.5                  # fraction of a room's cells that makes it searched, in (0, 1] (default 0.5)
  view_radius_m: 1.0              # cells this close to the vehicle count as explored (default 1.0)

network:
  listen: tcp/127.0.0.1:7447      # the Zenoh endpoint the launcher's router listens on (tcp/HOST:PORT or udp/HOST:PORT)

# Where nodes run. A vehicle machine has a vehicle number (unique): it names the vehicle's
# shared-memory domain. A ground machine has none.
machines:
  - id: ground
    role: ground                  # ground | vehicle
  - id: uav0
    role: vehicle
    vehicle: 0                    # required for role vehicle, unique, forbidden for ground

# The nodes. Each names its program: `crate:` a built-in operator, or `path:` an executable
# (relative to this file's folder) plus `interface:` the operator whose ports it speaks.
# `inputs:` maps each input of the operator (all are required) to `node/output`; `outputs:`
# lists what the node publishes. Optional: restart (never | on-failure | always, default
# never), max_restarts (default 3), config (per operator; unknown fields are refused).
nodes:
  # The swarm simulator: vehicle model, pose noise, collisions, true coverage; it drives the
  # clock. Each tick it waits for the low-level command and the map manager's status, and
  # journals what it took, so that a restarted simulator flies on from the tick it reached.
  - id: simulator
    crate: scoutflow-simulator
    machine: uav0                 # simulator, map-manager, local-planner and low-level-control run on a vehicle
    inputs:
      command: low-level-control/command   # velocity-setpoint (trigger)
      status: map-manager/status           # map-status (trigger)
    outputs: [pose]                        # pose
    restart: on-failure           # a restarted simulator replays its journal (RUN/journal/) to the tick it reached
    config: {}                    # optional `trace: PATH` writes a JSONL trace there

  # Map management: belief map, tasks (search / transit), the observations of both planners.
  - id: map-manager
    crate: scoutflow-map-manager
    machine: uav0
    inputs:
      pose: simulator/pose                 # pose (trigger)
      plan: global-planner/plan            # plan (reply: answers its own request, starts no tick)
    outputs: [observation, global, status, progress]
    restart: on-failure           # a restarted map manager replays its journal (RUN/journal/) to its belief and task

  # The local planner: a policy per room kind plus transit; no policies = the scripted planner.
  - id: local-planner
    crate: scoutflow-local-planner
    machine: uav0
    inputs:
      observation: map-manager/observation # observation (trigger)
    outputs: [setpoint]                    # velocity-setpoint
    restart: on-failure           # a restarted planner answers the tick its input is sent again for
    # config: {search_policies: [policies/search-iris-general.onnx], transit_policy: policies/transit.onnx}
    # (add guard: true for collision prevention between the policies and low-level control)

  # Low-level control: limits and the setpoint-timeout failsafe in front of the simulator.
  - id: low-level-control
    crate: scoutflow-low-level-control
    machine: uav0
    inputs:
      setpoint: local-planner/setpoint     # velocity-setpoint (trigger)
    outputs: [command]                     # velocity-setpoint
    restart: on-failure           # as the local planner: the simulator sends a tick's pose again until it is answered

  # The global planner, on the ground: asked only when a macro action completes.
  - id: global-planner
    crate: scoutflow-global-planner
    machine: ground               # ground or vehicle; on uav0, global and plan would use shared memory
    inputs:
      global: map-manager/global           # global-observation (trigger)
    outputs: [plan]                        # plan
    restart: on-failure           # it keeps no state between questions: safe to restart
    max_restarts: 3
    config:
      planner: exact              # exact | greedy | policy (policy needs `policy: FILE.onnx`)

  # The ground station: prints each vehicle's progress as it comes.
  - id: ground-station
    crate: scoutflow-ground-station
    machine: ground               # ground only
    inputs:
      progress: map-manager/progress       # vehicle-status (event; network only)
    outputs: []
    restart: on-failure
