# An office: eight offices along one 20 m x 2.5 m corridor.
#
# The corridor is longer than a sub-map may be (10 m), so it is split into two sub-maps,
# corridor-west and corridor-east, joined by a full-width opening (no wall between them); both
# are of kind general. Each office has a 1.5 m door to the corridor; office-1 and office-2 also
# share a door, so there is more than one route between them.
#
#     y=13.5 +-----+---+----+----+
#            | o5  |o6 | o7 | o8 |      offices 4 m to 6 m wide, 5 m or 6 m deep
#     y=7.5  +--d--+-d-+--d-+--d-+
#            | corridor-w : c-e  |      corridor y 5 to 7.5 (":" = full-width opening)
#     y=5    +--d--+-d-+--d-+--d-+
#            | o1  d o2| o3 | o4 |
#     y=0    +-----+---+----+----+
#           x=0    5   10   14   20
#
# Offices 2 and 4 hold one obstacle each (kind one-obstacle); office 8 holds two (kind general).
# Eight start poses line the corridor's centre line, 2.5 m apart, 1.2 m from its walls.
name: office-8
description: >-
  Eight offices (4 m x 5 m to 6 m x 6 m) along a 20 m corridor split into two sub-maps;
  obstacles in three offices; eight start poses in the corridor.
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  - {id: corridor-west, min: [0, 5], max: [10, 7.5], kind: general}
  - {id: corridor-east, min: [10, 5], max: [20, 7.5], kind: general}
  - {id: office-1, min: [0, 0], max: [5, 5], kind: empty}
  - {id: office-2, min: [5, 0], max: [10, 5], kind: one-obstacle}
  - {id: office-3, min: [10, 0], max: [14, 5], kind: empty}
  - {id: office-4, min: [14, 0], max: [20, 5], kind: one-obstacle}
  - {id: office-5, min: [0, 7.5], max: [6, 13.5], kind: empty}
  - {id: office-6, min: [6, 7.5], max: [10, 13.5], kind: empty}
  - {id: office-7, min: [10, 7.5], max: [15, 13.5], kind: empty}
  - {id: office-8, min: [15, 7.5], max: [20, 13.5], kind: general}
doors:
  - {id: corridor-split, rooms: [corridor-west, corridor-east], center: [10, 6.25], width_m: 2.5}
  - {id: door-1, rooms: [office-1, corridor-west], center: [2.5, 5], width_m: 1.5}
  - {id: door-2, rooms: [office-2, corridor-west], center: [7.5, 5], width_m: 1.5}
  - {id: door-3, rooms: [office-3, corridor-east], center: [12, 5], width_m: 1.5}
  - {id: door-4, rooms: [office-4, corridor-east], center: [17, 5], width_m: 1.5}
  - {id: door-5, rooms: [office-5, corridor-west], center: [3, 7.5], width_m: 1.5}
  - {id: door-6, rooms: [office-6, corridor-west], center: [8, 7.5], width_m: 1.5}
  - {id: door-7, rooms: [office-7, corridor-east], center: [12.5, 7.5], width_m: 1.5}
  - {id: door-8, rooms: [office-8, corridor-east], center: [17.5, 7.5], width_m: 1.5}
  - {id: door-1-2, rooms: [office-1, office-2], center: [5, 2], width_m: 1.5}
obstacles:
  - id: office-2-desk          # a 1.6 m x 0.8 m desk in the middle of office 2
    shape: {box: {center: [7.5, 2.5], size: [1.6, 0.8]}}
  - id: office-4-table         # a hexagonal table, 1.2 m across, in the middle of office 4
    shape:
      polygon:
        points: [[17.6, 2.5], [17.3, 3.02], [16.7, 3.02], [16.4, 2.5], [16.7, 1.98], [17.3, 1.98]]
  - id: office-8-cabinet       # a cabinet, rotated 30 degrees
    shape: {box: {center: [16.5, 11.5], size: [1.0, 0.6], yaw_rad: 0.5235987755982988}}
  - id: office-8-desk
    shape: {box: {center: [18.5, 9.5], size: [1.2, 0.8]}}
starts:
  - {position: [1.5, 6.25], yaw_rad: 0}
  - {position: [4, 6.25], yaw_rad: 0}
  - {position: [6.5, 6.25], yaw_rad: 0}
  - {position: [9, 6.25], yaw_rad: 0}
  - {position: [11.5, 6.25], yaw_rad: 3.141592653589793}
  - {position: [14, 6.25], yaw_rad: 3.141592653589793}
  - {position: [16.5, 6.25], yaw_rad: 3.141592653589793}
  - {position: [18.5, 6.25], yaw_rad: 3.141592653589793}
