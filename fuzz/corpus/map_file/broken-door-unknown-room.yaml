# Broken on purpose: A door to a room that does not exist.
name: door-unknown-room
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
  - {id: d02, rooms: [r0, kitchen], center: [5, 10], width_m: 1.5}
starts:
  - {position: [5, 5]}
