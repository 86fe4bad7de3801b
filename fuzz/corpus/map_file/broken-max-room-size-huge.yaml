# Broken on purpose: a room size limit past what a room's 16-bit cell index names (found by
# the map_file fuzz target: a 1000 km room validated and World::new tried to allocate 4e12 cells).
name: huge
max_room_size_m: 1000000
rooms:
  - {id: r0, min: [0, 0], max: [1000000, 1000000]}
starts:
  - {position: [5, 5]}
