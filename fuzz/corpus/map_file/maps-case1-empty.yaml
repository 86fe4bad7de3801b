# Case 1 of the paper (section 5): the empty 10 m x 10 m test area for the search policies.
# One room, no obstacle. Its four edges are the walls. The vehicle starts in the middle,
# facing +x; trials differ by seed (pose noise), not by start.
name: case1-empty
description: >-
  Case 1 (Walker et al. 2019, section 5): an empty 10 m x 10 m room for testing search policies.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - id: room          # the paper's single sub-map
    min: [0, 0]
    max: [10, 10]
    kind: empty       # picks the zero-obstacle search policy
starts:
  - position: [5, 5]  # 4.95 m from every wall surface
    yaw_rad: 0
