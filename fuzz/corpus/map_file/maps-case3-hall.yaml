# Case 3b of the paper (section 5, Figure 9b): a hall with an adjoined room.
#
# The hall is 20 m x 10 m, more than one sub-map may hold, so it is split into two 10 m x 10 m
# sub-maps, hall-west and hall-east, joined by an opening as wide as their shared edge (door
# "hall-split", 10 m): no wall stands between them, the vehicle sees one open space. The
# adjoined 10 m x 10 m room sits above hall-east behind a 1.5 m door.
#
#     y=20               +-------------+
#                        |    room     |
#                        |             |
#     y=10 +-------------+-----d-------+
#          |  hall-west  :  hall-east  |
#          |  (start)    :             |
#      y=0 +-------------+-------------+
#         x=0          x=10          x=20      (":" = the full-width opening)
name: case3-hall
description: >-
  Case 3b (Walker et al. 2019, Figure 9b): a 20 m x 10 m hall split into two sub-maps by a
  full-width opening, with a 10 m x 10 m room adjoined behind a door.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - {id: hall-west, min: [0, 0], max: [10, 10], kind: empty}
  - {id: hall-east, min: [10, 0], max: [20, 10], kind: empty}
  - {id: room, min: [10, 10], max: [20, 20], kind: empty}
doors:
  - {id: hall-split, rooms: [hall-west, hall-east], center: [10, 5], width_m: 10}
  - {id: room-door, rooms: [hall-east, room], center: [15, 10], width_m: 1.5}
starts:
  # Start 0 in the middle of hall-west; 1-7 complete an 8-vehicle swarm in hall-west.
  - {position: [5, 5], yaw_rad: 0}
  - {position: [7, 7], yaw_rad: 0}
  - {position: [3, 7], yaw_rad: 0}
  - {position: [3, 3], yaw_rad: 0}
  - {position: [7, 3], yaw_rad: 0}
  - {position: [5, 8.5], yaw_rad: 0}
  - {position: [5, 1.5], yaw_rad: 0}
  - {position: [1.5, 5], yaw_rad: 0}
