# Broken on purpose: The door's centre is 1 m inside r1, not on the shared wall x = 10.
name: door-off-wall
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [11, 5], width_m: 1.5}
starts:
  - {position: [5, 5]}
