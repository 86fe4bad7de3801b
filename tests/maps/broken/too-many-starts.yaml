# Broken on purpose: Seventeen start poses; at most 16 vehicles.
name: too-many-starts
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
starts:
  - {position: [1.5, 2]}
  - {position: [2.5, 2]}
  - {position: [3.5, 2]}
  - {position: [4.5, 2]}
  - {position: [5.5, 2]}
  - {position: [6.5, 2]}
  - {position: [7.5, 2]}
  - {position: [8.5, 2]}
  - {position: [1.5, 6]}
  - {position: [2.5, 6]}
  - {position: [3.5, 6]}
  - {position: [4.5, 6]}
  - {position: [5.5, 6]}
  - {position: [6.5, 6]}
  - {position: [7.5, 6]}
  - {position: [8.5, 6]}
  - {position: [1.5, 9]}
