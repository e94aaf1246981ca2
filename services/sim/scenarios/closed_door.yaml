# The doorway of two_rooms shuts for a minute mid-mission: a door (not in the map) closes at 30 s
# and opens again at 90 s. If the robot stands in the doorway at 30 s the door waits (the sim
# retries every tick) until it has left. Format: see services/sim/scenario.py.
world: two_rooms
events:
  - at_s: 30
    add: {id: door, shape: box, x: 4.0, y: 1.5, size: [0.2, 1.4, 1.2]}
  - at_s: 90
    remove: door
