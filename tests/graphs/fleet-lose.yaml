# tests/graphs/fleet-lose.yaml: the shipped fleet graph (dataflow-fleet.yaml) with vehicles that
# are not restarted: a vehicle that dies is lost (tests/fleet_launch.rs).
# Scoutflow dataflow graph: a fleet. `scoutflow launch dataflow-fleet.yaml` flies it;
# `--vehicles N` flies N instead of four (the map needs N start poses: case 3a has four,
# ../../maps/floor-12.yaml twelve, generated buildings more).
#
# Four UAVs search the four rooms of case 3a together (../../maps/case3-four-rooms.yaml). One fleet
# simulator plays every vehicle's body in one world (the Iris swarm backend: models, pose noise,
# collisions, range sensing of the others, true coverage) and drives the clock. Each vehicle is
# one node: its on-board operators (map manager, global planner with room claims, local
# planner, low-level control, separation filter) in one process, the operator the in-process
# swarm runs (`scoutflow run --vehicles 4`), so that a launched fleet in lockstep gives that
# runner's trace byte for byte.
#
#   simulator --tick--> vehicle{v} --report--> simulator          (each tick, every vehicle)
#   vehicle{v} --swarm--> vehicle{w}.peers                          (every other vehicle)
#
# The edges (output -> input, type, transport; every one over Zenoh, through the launcher's
# router: the fleet's messages have no fixed-size shared-memory form):
#
#   simulator/tick      -> vehicle{v}.tick      fleet-tick     the measurement, the neighbours
#                                                              sensed, the peers whose frames
#                                                              to take, the vehicles lost
#   vehicle{v}/report   -> simulator.report     fleet-report   the command and what the world
#                                                              records (searched rooms, task)
#   vehicle{v}/swarm    -> vehicle{w}.peers     swarm-frame    the tick's map delta, room
#                                                              claims and pose broadcast
#
# Each vehicle also publishes its progress on scoutflow/<mission>/uav/<v>/status, which
# `scoutflow ground-station` and `scoutflow topic` follow.
#
# On several hosts: `scoutflow launch dataflow-fleet.yaml --machine ground` on the ground
# station (it opens the router and runs the simulator), and on each vehicle's host
# `scoutflow launch dataflow-fleet.yaml --machine uav1 --connect tcp/GROUND:7448`.

version: 1
mission: fleet

clock:
  mode: lockstep                  # a fleet flies in lockstep (the realtime swarm: `scoutflow swarm`)
  source: simulator
  dt_s: 0.05

world:
  map: ../../maps/case3-four-rooms.yaml # vehicle v starts at the map's start pose v
  model: iris
  pose: clean
  seed: 0
  time_limit_s: 1800

network:
  listen: tcp/127.0.0.1:7448

# How many vehicles the templates below are replicated for (`--vehicles N` overrides).
fleet:
  vehicles: 4

machines:
  - id: ground
    role: ground
  # A template: {v} in an id makes one machine per vehicle, uav0 .. uav3, vehicle number v.
  - id: uav{v}
    role: vehicle

nodes:
  - id: simulator
    crate: scoutflow-fleet-simulator
    machine: ground
    inputs:
      report: vehicle{*}/report   # {*}: every vehicle's report
    outputs: [tick]
    restart: on-failure           # a restarted fleet simulator replays its journal of the answers
    config: {}                    # optional `trace: PATH` writes the swarm's JSONL trace there

  - id: vehicle{v}
    crate: scoutflow-swarm-vehicle
    machine: uav{v}
    inputs:
      tick: simulator/tick
      peers: vehicle{*}/swarm     # in a template node, {*} is every OTHER vehicle
    outputs: [report, swarm, progress]
    restart: never                # a vehicle that dies is lost: landed, its rooms to the others
