# Broken on purpose: A door width that is a word, not a number.
name: wrong-type
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [10, 0], max: [20, 10]}
doors:
  - id: d01
    rooms: [r0, r1]
    center: [10, 5]
    width_m: wide
starts:
  - {position: [5, 5]}
