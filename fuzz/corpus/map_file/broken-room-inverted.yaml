# Broken on purpose: A room whose max x is below its min x.
name: room-inverted
rooms:
  - {id: r0, min: [0, 0], max: [10, 10]}
  - {id: r1, min: [20, 0], max: [10, 10]}
doors:
  - {id: d01, rooms: [r0, r1], center: [10, 5], width_m: 1.5}
starts:
  - {position: [5, 5]}
