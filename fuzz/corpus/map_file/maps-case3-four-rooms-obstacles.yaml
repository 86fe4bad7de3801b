# Case 3c of the paper (section 5, Figure 9c): four rooms with central walls and obstacles.
#
# The layout of case3-four-rooms.yaml (a cross of walls, one 1.5 m door in each arm, a ring
# r0 - r1 - r3 - r2 - r0), but the two diagonal rooms r1 and r2 each hold one central
# 2 m x 2 m box (as in Case 1) and are of kind one-obstacle, so the framework runs three local
# policies: transit, zero-obstacle search and single-obstacle search.
#
#     y=20 +-------------+-------------+
#          |     r0      |     r1      |
#          |  (start)    d01   [#]     |
#     y=10 +-----d02-----+-----d13-----+
#          |     r2 [#]  d23    r3     |
#          |             |             |
#      y=0 +-------------+-------------+
#         x=0          x=10          x=20
name: case3-four-rooms-obstacles
description: >-
  Case 3c (Walker et al. 2019, Figure 9c): four 10 m x 10 m rooms separated by central walls,
  one door per arm; rooms r1 and r2 hold one central obstacle each.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - {id: r0, min: [0, 10], max: [10, 20], kind: empty}          # upper left
  - {id: r1, min: [10, 10], max: [20, 20], kind: one-obstacle}  # upper right
  - {id: r2, min: [0, 0], max: [10, 10], kind: one-obstacle}    # lower left
  - {id: r3, min: [10, 0], max: [20, 10], kind: empty}          # lower right
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 15], width_m: 1.5}
  - {id: d02, rooms: [r0, r2], center: [5, 10], width_m: 1.5}
  - {id: d13, rooms: [r1, r3], center: [15, 10], width_m: 1.5}
  - {id: d23, rooms: [r2, r3], center: [10, 5], width_m: 1.5}
obstacles:
  - id: r1-box
    shape: {box: {center: [15, 15], size: [2, 2]}}
  - id: r2-box
    shape: {box: {center: [5, 5], size: [2, 2]}}
starts:
  # As in case3-four-rooms.yaml: start 0 in the middle of r0, an 8-vehicle swarm around it.
  - {position: [5, 15], yaw_rad: 0}
  - {position: [7, 17], yaw_rad: 0}
  - {position: [3, 17], yaw_rad: 0}
  - {position: [3, 13], yaw_rad: 0}
  - {position: [7, 13], yaw_rad: 0}
  - {position: [5, 18.5], yaw_rad: 0}
  - {position: [5, 11.5], yaw_rad: 0}
  - {position: [8.5, 15], yaw_rad: 0}
