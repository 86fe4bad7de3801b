# Broken on purpose: An arrow-head (non-convex) polygon.
name: obstacle-non-convex
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
obstacles:
  - id: dart
    shape: {polygon: {points: [[12, 2], [16, 4], [12, 6], [13, 4]]}}
starts:
  - {position: [5, 5]}
