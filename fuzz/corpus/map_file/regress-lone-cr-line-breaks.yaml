# Case 2 of the paper (section 5, Figure 7): the four-room transit test environment.
#
# Four 10 m x 10 m rooms in a 2 x 2 grid, world frame y up:
#
#     y=20 +-------------+-------------+
#          |  sub-map-1  |             |
#          |  (start)    d1 upper-right|
#     y=10 +-------------+------d2-----+
#          |             |             |
#          |  lower-left d3  sub-map-2 |
#      y=0 +-------------+-------------+
#         x=0          x=10          x=20 17 m shared wall.
name: door-too-wide
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
@  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 9], width_m: 4}
starts:
  - {position: [5, 5]}
ty}
  - {id: lower-left, min: [0, 0], max: [10, 10], kind: empty}
  - [4, 15]   # middle-left of sub-map 1, facing +x (towards d1)
    yaw_rad: 0
