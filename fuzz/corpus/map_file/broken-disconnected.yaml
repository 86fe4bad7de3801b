# Broken on purpose: r2 adjoins r1 but no door leads to it.
name: disconnected
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
  - {id: r2, min: [20, 0], max: [30, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
starts:
  - {position: [5, 5]}
