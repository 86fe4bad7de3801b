# A test map: two 5 m x 5 m rooms side by side, one 1.5 m door between them. A search of both
# lasts about half a minute of simulated time: short enough to fly in realtime in a test
# (tests/launch.rs kills every node of the demo graph in turn during one realtime mission;
# tests/fleet_launch.rs flies two vehicles in realtime and kills one).
#
#     y=5 +-----------+-----------+
#         |    r0     d01    r1   |
#     y=0 +-----------+-----------+
#        x=0         x=5         x=10
name: two-small-rooms
description: >-
  Two 5 m x 5 m rooms joined by one 1.5 m door: a short two-room mission for realtime tests.
wall_thickness_m: 0.1
max_room_size_m: 5
rooms:
  - {id: r0, min: [0, 0], max: [5, 5], kind: empty}
  - {id: r1, min: [5, 0], max: [10, 5], kind: empty}
doors:
  - {id: d01, rooms: [r0, r1], center: [5, 2.5], width_m: 1.5}
starts:
  - {position: [2.5, 2.5], yaw_rad: 0}     # the single vehicle's
  - {position: [7.5, 2.5], yaw_rad: 3.14}  # a second vehicle's (tests/fleet_launch.rs)
