# Case 2 of the paper (section 5, Figure 7): the four-room transit test environment.
#
# Four 10 m x 10 m rooms in a 2 x 2 grid, world frame y up:
#
#     y=20 +-------------+-------------+
#          |  sub-map-1  |             |
#          |  (start)    d1 upper-right|
#     y=10 +-------------+------d2-----+
#          |             |             |
#          |  lower-left d3  sub-map-2 |
#      y=0 +-------------+-------------+
#         x=0          x=10          x=20
#
# The vehicle starts in the upper-left room (the paper's "Sub-Map 1") and must reach the
# lower-right room ("Sub-Map 2"). The two touch only at a corner, so every route passes through
# another room: here the doors form the chain sub-map-1 - upper-right - sub-map-2 - lower-left,
# and the shortest route goes through the upper-right room (d1, then d2). The doors sit off the
# middle of their walls so that the transit path has to turn. Doors are 1.5 m wide: a transit
# path of 0.5 m cells keeps 0.5 m from both jambs.
name: case2-transit
description: >-
  Case 2 (Walker et al. 2019, Figure 7): four 10 m x 10 m rooms; transit from the upper-left
  room (sub-map 1) to the lower-right room (sub-map 2) through the upper-right room.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - {id: sub-map-1, min: [0, 10], max: [10, 20], kind: empty}    # upper left, the start
  - {id: upper-right, min: [10, 10], max: [20, 20], kind: empty}
  - {id: lower-left, min: [0, 0], max: [10, 10], kind: empty}
  - {id: sub-map-2, min: [10, 0], max: [20, 10], kind: empty}    # lower right, the goal
doors:
  - {id: d1, rooms: [sub-map-1, upper-right], center: [10, 16], width_m: 1.5}
  - {id: d2, rooms: [upper-right, sub-map-2], center: [16, 10], width_m: 1.5}
  - {id: d3, rooms: [lower-left, sub-map-2], center: [10, 4], width_m: 1.5}
starts:
  - position: [4, 15]   # middle-left of sub-map 1, facing +x (towards d1)
    yaw_rad: 0
