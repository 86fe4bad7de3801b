# Broken on purpose: A start pose 0.2 m from an obstacle.
name: start-near-obstacle
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
obstacles:
  - id: crate
    shape: {box: {center: [15, 5], size: [2, 2]}}
starts:
  - {position: [5, 5]}
  - {position: [16.2, 5]}
