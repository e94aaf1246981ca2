# indoor_square furnished after it was mapped: two boxes, a bin (cylinder) and a table, none of
# them in the map. The table is four legs and a top at 0.72-0.76 m, above the map's 0.55 m scan
# plane and above the robot: the 2-D map and slice see only the legs. All appear at once.
# Format: see services/sim/scenario.py.
world: indoor_square
events:
  - add: {id: box_a, shape: box, x: 2.6, y: 4.6, size: [0.5, 0.5, 0.5]}
  - add: {id: box_b, shape: box, x: 4.7, y: 2.0, yaw: 0.5, size: [0.8, 0.4, 0.9]}
  - add: {id: bin, shape: cylinder, x: 4.9, y: 4.9, radius: 0.25, height: 0.8}
  - add: {id: table_top, shape: box, x: 2.4, y: 2.6, size: [1.2, 0.8, 0.04], z: 0.72}
  - add: {id: table_leg_1, shape: cylinder, x: 1.85, y: 2.25, radius: 0.03, height: 0.72}
  - add: {id: table_leg_2, shape: cylinder, x: 2.95, y: 2.25, radius: 0.03, height: 0.72}
  - add: {id: table_leg_3, shape: cylinder, x: 1.85, y: 2.95, radius: 0.03, height: 0.72}
  - add: {id: table_leg_4, shape: cylinder, x: 2.95, y: 2.95, radius: 0.03, height: 0.72}
