# Broken on purpose: A 4 m door centred 1 m from the end of the 10 m shared wall.
name: door-too-wide
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 9], width_m: 4}
starts:
  - {position: [5, 5]}
