# Broken on purpose: A room corner off the 0.5 m cell grid.
name: off-grid
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [19.7, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
starts:
  - {position: [5, 5]}
