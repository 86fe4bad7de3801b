# Broken on purpose: Two start poses 0.4 m apart: the vehicles would touch.
name: starts-touching
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
starts:
  - {position: [5, 5]}
  - {position: [5.4, 5]}
