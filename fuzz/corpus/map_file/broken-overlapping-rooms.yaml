# Broken on purpose: r1 reaches 2 m into r0.
name: overlapping-rooms
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [8, 0], max: [18, 10]}
starts:
  - {position: [5, 5]}
