# A floor of twelve rooms on two corridors.
#
# Three rows of four 7.5 m x 6 m rooms; corridor A runs between the south and middle rows,
# corridor B between the middle and north rows. Each corridor is 30 m x 2.5 m, so it is split
# into three 10 m sub-maps (kind general) joined by full-width openings. Every room has a 1.5 m
# door to a corridor; the middle rooms have one to each corridor, so the two corridors are
# joined four times over, and a few neighbouring rooms share a door.
#
#     y=23   +------+------+------+------+
#            |  n1  |  n2  |  n3  d  n4  |
#     y=17   +--d---+--d---+--d---+--d---+
#            | corridor B  :  b-mid : b-east |   y 14.5 to 17
#     y=14.5 +--d---+--d---+--d---+--d---+
#            |  m1  |  m2  |  m3  |  m4  |
#     y=8.5  +--d---+--d---+--d---+--d---+
#            | corridor A  :  a-mid : a-east |   y 6 to 8.5
#     y=6    +--d---+--d---+--d---+--d---+
#            |  s1  d  s2  |  s3  |  s4  |
#     y=0    +------+------+------+------+
#           x=0    7.5    15    22.5    30
#
# Obstacles: s2 and m3 hold one each (kind one-obstacle), n4 holds two (kind general).
# 64 start poses (the most a map names), for fleets of up to 64: two rows 0.8 m apart along
# each corridor, 1.85 m apart in each row (floor-12.yaml has ten, 3 m apart in corridor A).
name: floor-12-x64
description: >-
  Twelve 7.5 m x 6 m rooms in three rows on two 30 m corridors (each split into three sub-maps);
  obstacles in three rooms; 64 start poses in two rows along each corridor (fleets).
wall_thickness_m: 0.1
max_room_size_m: 10
rooms:
  # corridor A (y 6 to 8.5) and corridor B (y 14.5 to 17), three sub-maps each
  - {id: a-west, min: [0, 6], max: [10, 8.5], kind: general}
  - {id: a-mid, min: [10, 6], max: [20, 8.5], kind: general}
  - {id: a-east, min: [20, 6], max: [30, 8.5], kind: general}
  - {id: b-west, min: [0, 14.5], max: [10, 17], kind: general}
  - {id: b-mid, min: [10, 14.5], max: [20, 17], kind: general}
  - {id: b-east, min: [20, 14.5], max: [30, 17], kind: general}
  # south row
  - {id: s1, min: [0, 0], max: [7.5, 6], kind: empty}
  - {id: s2, min: [7.5, 0], max: [15, 6], kind: one-obstacle}
  - {id: s3, min: [15, 0], max: [22.5, 6], kind: empty}
  - {id: s4, min: [22.5, 0], max: [30, 6], kind: empty}
  # middle row
  - {id: m1, min: [0, 8.5], max: [7.5, 14.5], kind: empty}
  - {id: m2, min: [7.5, 8.5], max: [15, 14.5], kind: empty}
  - {id: m3, min: [15, 8.5], max: [22.5, 14.5], kind: one-obstacle}
  - {id: m4, min: [22.5, 8.5], max: [30, 14.5], kind: empty}
  # north row
  - {id: n1, min: [0, 17], max: [7.5, 23], kind: empty}
  - {id: n2, min: [7.5, 17], max: [15, 23], kind: empty}
  - {id: n3, min: [15, 17], max: [22.5, 23], kind: empty}
  - {id: n4, min: [22.5, 17], max: [30, 23], kind: general}
doors:
  # full-width openings between corridor sub-maps
  - {id: a-split-1, rooms: [a-west, a-mid], center: [10, 7.25], width_m: 2.5}
  - {id: a-split-2, rooms: [a-mid, a-east], center: [20, 7.25], width_m: 2.5}
  - {id: b-split-1, rooms: [b-west, b-mid], center: [10, 15.75], width_m: 2.5}
  - {id: b-split-2, rooms: [b-mid, b-east], center: [20, 15.75], width_m: 2.5}
  # south row to corridor A (line y = 6)
  - {id: s1-a, rooms: [s1, a-west], center: [3.75, 6], width_m: 1.5}
  - {id: s2-a, rooms: [s2, a-mid], center: [12.5, 6], width_m: 1.5}
  - {id: s3-a, rooms: [s3, a-mid], center: [17.5, 6], width_m: 1.5}
  - {id: s4-a, rooms: [s4, a-east], center: [26.25, 6], width_m: 1.5}
  # middle row to corridor A (y = 8.5) and to corridor B (y = 14.5)
  - {id: m1-a, rooms: [m1, a-west], center: [3.75, 8.5], width_m: 1.5}
  - {id: m2-a, rooms: [m2, a-mid], center: [12.5, 8.5], width_m: 1.5}
  - {id: m3-a, rooms: [m3, a-mid], center: [17.5, 8.5], width_m: 1.5}
  - {id: m4-a, rooms: [m4, a-east], center: [26.25, 8.5], width_m: 1.5}
  - {id: m1-b, rooms: [m1, b-west], center: [3.75, 14.5], width_m: 1.5}
  - {id: m2-b, rooms: [m2, b-west], center: [8.75, 14.5], width_m: 1.5}
  - {id: m3-b, rooms: [m3, b-east], center: [21, 14.5], width_m: 1.5}
  - {id: m4-b, rooms: [m4, b-east], center: [26.25, 14.5], width_m: 1.5}
  # north row to corridor B (y = 17)
  - {id: n1-b, rooms: [n1, b-west], center: [3.75, 17], width_m: 1.5}
  - {id: n2-b, rooms: [n2, b-mid], center: [12.5, 17], width_m: 1.5}
  - {id: n3-b, rooms: [n3, b-mid], center: [17.5, 17], width_m: 1.5}
  - {id: n4-b, rooms: [n4, b-east], center: [26.25, 17], width_m: 1.5}
  # between neighbouring rooms
  - {id: s1-s2, rooms: [s1, s2], center: [7.5, 3], width_m: 1.5}
  - {id: n3-n4, rooms: [n3, n4], center: [22.5, 20], width_m: 1.5}
obstacles:
  - id: s2-table
    shape: {box: {center: [11.25, 3], size: [2, 1.5]}}
  - id: m3-pillar            # an octagonal pillar, 1.7 m across
    shape:
      polygon:
        points:
          - [19.35, 11.25]
          - [19.1, 11.85]
          - [18.5, 12.1]
          - [17.9, 11.85]
          - [17.65, 11.25]
          - [17.9, 10.65]
          - [18.5, 10.4]
          - [19.1, 10.65]
  - id: n4-shelf
    shape: {box: {center: [25, 21.5], size: [2, 0.6], yaw_rad: 0}}
  - id: n4-desk
    shape: {box: {center: [27.5, 19], size: [1.2, 1.2], yaw_rad: 0.7853981633974483}}
starts:
  - {position: [1.00, 6.85], yaw_rad: 0}
  - {position: [2.85, 6.85], yaw_rad: 0}
  - {position: [4.70, 6.85], yaw_rad: 0}
  - {position: [6.55, 6.85], yaw_rad: 0}
  - {position: [8.40, 6.85], yaw_rad: 0}
  - {position: [10.25, 6.85], yaw_rad: 0}
  - {position: [12.10, 6.85], yaw_rad: 0}
  - {position: [13.95, 6.85], yaw_rad: 0}
  - {position: [15.80, 6.85], yaw_rad: 3.141592653589793}
  - {position: [17.65, 6.85], yaw_rad: 3.141592653589793}
  - {position: [19.50, 6.85], yaw_rad: 3.141592653589793}
  - {position: [21.35, 6.85], yaw_rad: 3.141592653589793}
  - {position: [23.20, 6.85], yaw_rad: 3.141592653589793}
  - {position: [25.05, 6.85], yaw_rad: 3.141592653589793}
  - {position: [26.90, 6.85], yaw_rad: 3.141592653589793}
  - {position: [28.75, 6.85], yaw_rad: 3.141592653589793}
  - {position: [1.00, 7.65], yaw_rad: 0}
  - {position: [2.85, 7.65], yaw_rad: 0}
  - {position: [4.70, 7.65], yaw_rad: 0}
  - {position: [6.55, 7.65], yaw_rad: 0}
  - {position: [8.40, 7.65], yaw_rad: 0}
  - {position: [10.25, 7.65], yaw_rad: 0}
  - {position: [12.10, 7.65], yaw_rad: 0}
  - {position: [13.95, 7.65], yaw_rad: 0}
  - {position: [15.80, 7.65], yaw_rad: 3.141592653589793}
  - {position: [17.65, 7.65], yaw_rad: 3.141592653589793}
  - {position: [19.50, 7.65], yaw_rad: 3.141592653589793}
  - {position: [21.35, 7.65], yaw_rad: 3.141592653589793}
  - {position: [23.20, 7.65], yaw_rad: 3.141592653589793}
  - {position: [25.05, 7.65], yaw_rad: 3.141592653589793}
  - {position: [26.90, 7.65], yaw_rad: 3.141592653589793}
  - {position: [28.75, 7.65], yaw_rad: 3.141592653589793}
  - {position: [1.00, 15.35], yaw_rad: 0}
  - {position: [2.85, 15.35], yaw_rad: 0}
  - {position: [4.70, 15.35], yaw_rad: 0}
  - {position: [6.55, 15.35], yaw_rad: 0}
  - {position: [8.40, 15.35], yaw_rad: 0}
  - {position: [10.25, 15.35], yaw_rad: 0}
  - {position: [12.10, 15.35], yaw_rad: 0}
  - {position: [13.95, 15.35], yaw_rad: 0}
  - {position: [15.80, 15.35], yaw_rad: 3.141592653589793}
  - {position: [17.65, 15.35], yaw_rad: 3.141592653589793}
  - {position: [19.50, 15.35], yaw_rad: 3.141592653589793}
  - {position: [21.35, 15.35], yaw_rad: 3.141592653589793}
  - {position: [23.20, 15.35], yaw_rad: 3.141592653589793}
  - {position: [25.05, 15.35], yaw_rad: 3.141592653589793}
  - {position: [26.90, 15.35], yaw_rad: 3.141592653589793}
  - {position: [28.75, 15.35], yaw_rad: 3.141592653589793}
  - {position: [1.00, 16.15], yaw_rad: 0}
  - {position: [2.85, 16.15], yaw_rad: 0}
  - {position: [4.70, 16.15], yaw_rad: 0}
  - {position: [6.55, 16.15], yaw_rad: 0}
  - {position: [8.40, 16.15], yaw_rad: 0}
  - {position: [10.25, 16.15], yaw_rad: 0}
  - {position: [12.10, 16.15], yaw_rad: 0}
  - {position: [13.95, 16.15], yaw_rad: 0}
  - {position: [15.80, 16.15], yaw_rad: 3.141592653589793}
  - {position: [17.65, 16.15], yaw_rad: 3.141592653589793}
  - {position: [19.50, 16.15], yaw_rad: 3.141592653589793}
  - {position: [21.35, 16.15], yaw_rad: 3.141592653589793}
  - {position: [23.20, 16.15], yaw_rad: 3.141592653589793}
  - {position: [25.05, 16.15], yaw_rad: 3.141592653589793}
  - {position: [26.90, 16.15], yaw_rad: 3.141592653589793}
  - {position: [28.75, 16.15], yaw_rad: 3.141592653589793}
