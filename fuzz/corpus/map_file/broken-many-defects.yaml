# Broken on purpose: Three defects at once: all three are reported.
name: many-defects
wall_thickness_m: 0
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: -1}
starts:
  - {position: [50, 50]}
