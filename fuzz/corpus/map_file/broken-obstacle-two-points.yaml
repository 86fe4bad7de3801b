# Broken on purpose: A polygon with two points.
name: obstacle-two-points
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
obstacles:
  - id: stick
    shape: {polygon: {points: [[12, 2], [14, 2]]}}
starts:
  - {position: [5, 5]}
