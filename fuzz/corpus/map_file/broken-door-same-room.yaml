# Broken on purpose: A door from r0 to r0.
name: door-same-room
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
  - {id: d00, rooms: [r0, r0], center: [5, 10], width_m: 1.5}
starts:
  - {position: [5, 5]}
