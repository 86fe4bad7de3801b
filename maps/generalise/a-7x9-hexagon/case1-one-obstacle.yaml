# Generalisation check (docs/eval/README.md, "Rooms the policies never saw"): a 7 m x 9 m room; with obstacle, a regular hexagon of circumradius 1.1 m off centre at (4.5, 5.0).
# Not a training room: the size is within the training range (random rooms of 4-10 m sides),
# the hexagon and the triangle are shapes no policy was trained on (training obstacles: one box
# of 1-3 m sides, random yaw), the bar is such a box, off centre. Flown with `scoutflow eval case1 --maps maps/generalise/a-7x9-hexagon`.
name: case1-one-obstacle
description: generalisation check a-7x9-hexagon, one-obstacle
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - id: room
    min: [0, 0]
    max: [7, 9]
    kind: one-obstacle
obstacles:
  - id: held-out
    shape: {polygon: {points: [[5.600, 5.000], [5.050, 5.953], [3.950, 5.953], [3.400, 5.000], [3.950, 4.047], [5.050, 4.047]]}}
starts:
  - position: [1.5, 1.5]
    yaw_rad: 0.0
