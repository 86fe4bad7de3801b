# Case 1 of the paper (section 5): the 10 m x 10 m test area with a single obstacle in the
# middle. The obstacle is a 2 m x 2 m box centred in the room (x and y from 4 to 6), which
# blocks the 16 cells whose centres lie inside it: 384 of the 400 cells are explorable.
name: case1-one-obstacle
description: >-
  Case 1 (Walker et al. 2019, section 5): a 10 m x 10 m room with one central 2 m x 2 m obstacle.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - id: room
    min: [0, 0]
    max: [10, 10]
    kind: one-obstacle   # picks the single-obstacle search policy
obstacles:
  - id: central-box
    shape: {box: {center: [5, 5], size: [2, 2], yaw_rad: 0}}
starts:
  # Lower-left quarter, 2 m from both walls and 2.8 m from the box's corner, facing the room's
  # centre (45 degrees).
  - position: [2, 2]
    yaw_rad: 0.7853981633974483
