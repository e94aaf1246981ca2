# A person (a 0.25 m-radius, 1.7 m cylinder) walks across indoor_square and back, along y = 3 m,
# at 0.7 m/s, for the whole mission; it stands still while the robot is within 0.3 m ahead of
# it, so any contact is the robot's doing. Format: see services/sim/scenario.py.
world: indoor_square
events:
  - walk: {id: person, shape: cylinder, radius: 0.25, height: 1.7,
           path: [[0.6, 3.0], [5.4, 3.0]], speed_mps: 0.7, stop_within_m: 0.3}
