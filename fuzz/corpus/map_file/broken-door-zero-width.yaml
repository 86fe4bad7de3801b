# Broken on purpose: A door of width 0.
name: door-zero-width
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 0}
starts:
  - {position: [5, 5]}
