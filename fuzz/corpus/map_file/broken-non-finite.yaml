# Broken on purpose: A room corner that is not a number (.nan).
name: non-finite
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, .nan], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
starts:
  - {position: [5, 5]}
