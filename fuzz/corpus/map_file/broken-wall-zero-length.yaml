# Broken on purpose: An extra wall from a point to the same point.
name: wall-zero-length
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
walls:
  - {id: w1, from: [15, 2], to: [15, 2]}
starts:
  - {position: [5, 5]}
