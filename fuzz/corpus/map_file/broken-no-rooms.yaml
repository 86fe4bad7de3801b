# Broken on purpose: An empty list of rooms.
name: no-rooms
rooms: []
starts:
  - {position: [5, 5]}
