# Generalisation check (docs/eval/README.md, "Rooms the policies never saw"): a 10 m x 8 m room; with obstacle, a 3 m x 1 m bar turned 0.6 rad, off centre at (6, 4).
# Not a training room: the size is within the training range (random rooms of 4-10 m sides),
# the hexagon and the triangle are shapes no policy was trained on (training obstacles: one box
# of 1-3 m sides, random yaw), the bar is such a box, off centre. Flown with `scoutflow eval case1 --maps maps/generalise/c-10x8-bar`.
name: case1-one-obstacle
description: generalisation check c-10x8-bar, one-obstacle
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - id: room
    min: [0, 0]
    max: [10, 8]
    kind: one-obstacle
obstacles:
  - id: held-out
    shape: {box: {center: [6.0, 4.0], size: [3.0, 1.0], yaw_rad: 0.6}}
starts:
  - position: [1.5, 1.5]
    yaw_rad: 0.0
