name: huge
max_room_size_m: 1000000
rooms:
  - {id: r0, min: [0, 0], max: [1000000, 1000000]}
starts:
  - {position: [5, 5]}
