# Generalisation check (docs/eval/README.md, "Rooms the policies never saw"): a 6 m x 6 m room; with obstacle, a triangle with a 1.8 m base.
# Not a training room: the size is within the training range (random rooms of 4-10 m sides),
# the hexagon and the triangle are shapes no policy was trained on (training obstacles: one box
# of 1-3 m sides, random yaw), the bar is such a box, off centre. Flown with `scoutflow eval case1 --maps maps/generalise/b-6x6-triangle`.
name: case1-one-obstacle
description: generalisation check b-6x6-triangle, one-obstacle
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - id: room
    min: [0, 0]
    max: [6, 6]
    kind: one-obstacle
obstacles:
  - id: held-out
    shape: {polygon: {points: [[2.200, 2.400], [4.000, 2.400], [3.100, 3.900]]}}
starts:
  - position: [1.0, 1.0]
    yaw_rad: 0.0
