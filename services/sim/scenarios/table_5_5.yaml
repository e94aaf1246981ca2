# The thesis' unmapped-obstacle test (Table 5.5) in indoor_square: 60 s into the mission a 0.6 m
# box appears in the robot's way; once the robot has come within 2 m of it and moved on, it goes.
# Format: see services/sim/scenario.py.
world: indoor_square
events:
  - at_s: 60
    add: {id: box1, shape: box, x: 3.0, y: 3.0, size: [0.6, 0.6, 0.6]}
  - remove: box1
    passed_within_m: 2.0
