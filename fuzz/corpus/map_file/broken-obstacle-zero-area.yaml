# Broken on purpose: A polygon whose points lie on one line.
name: obstacle-zero-area
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
obstacles:
  - id: flat
    shape: {polygon: {points: [[12, 2], [13, 3], [14, 4]]}}
starts:
  - {position: [5, 5]}
