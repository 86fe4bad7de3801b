# Broken on purpose: r0 and r2 touch only at a corner, yet a door joins them.
name: door-no-shared-wall
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
  - {id: r2, min: [10, 10], max: [20, 20]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
  - {id: d12, rooms: [r1, r2], center: [15, 10], width_m: 1.5}
  - {id: d02, rooms: [r0, r2], center: [10, 10], width_m: 1.5}
starts:
  - {position: [5, 5]}
