# Case 3a of the paper (section 5, Figure 9a): four rooms with central walls.
#
# A 20 m x 20 m square split by a cross of walls into four 10 m x 10 m rooms. Each of the four
# arms of the cross has one 1.5 m door at its middle, so the room graph is a ring
# r0 - r1 - r3 - r2 - r0. The paper's Figure 10 searches sub-map 0, then 2, then 3, then 1:
# once round the ring.
#
#     y=20 +-------------+-------------+
#          |     r0      |     r1      |
#          |  (start)    d01           |
#     y=10 +-----d02-----+-----d13-----+
#          |     r2      d23    r3     |
#          |             |             |
#      y=0 +-------------+-------------+
#         x=0          x=10          x=20
#
# Start 0 (the single-vehicle start) is the middle of r0; starts 1-7 are the rest of an
# 8-vehicle swarm, launched from r0, at least 2 m apart and 1.45 m from every wall.
name: case3-four-rooms
description: >-
  Case 3a (Walker et al. 2019, Figure 9a): four 10 m x 10 m rooms separated by central walls,
  one door in each arm of the cross; the room graph is a ring.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - {id: r0, min: [0, 10], max: [10, 20], kind: empty}     # upper left
  - {id: r1, min: [10, 10], max: [20, 20], kind: empty}    # upper right
  - {id: r2, min: [0, 0], max: [10, 10], kind: empty}      # lower left
  - {id: r3, min: [10, 0], max: [20, 10], kind: empty}     # lower right
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 15], width_m: 1.5}   # upper arm
  - {id: d02, rooms: [r0, r2], center: [5, 10], width_m: 1.5}    # left arm
  - {id: d13, rooms: [r1, r3], center: [15, 10], width_m: 1.5}   # right arm
  - {id: d23, rooms: [r2, r3], center: [10, 5], width_m: 1.5}    # lower arm
starts:
  - {position: [5, 15], yaw_rad: 0}
  - {position: [7, 17], yaw_rad: 0}
  - {position: [3, 17], yaw_rad: 0}
  - {position: [3, 13], yaw_rad: 0}
  - {position: [7, 13], yaw_rad: 0}
  - {position: [5, 18.5], yaw_rad: 0}
  - {position: [5, 11.5], yaw_rad: 0}
  - {position: [8.5, 15], yaw_rad: 0}
