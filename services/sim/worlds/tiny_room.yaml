# tiny_room: a 3 m x 2 m area of interest in the middle of a 6 m x 5 m walled room, for quick
# multi-process tests: with the virtual boundary on, the area's edge is the robot's only limit,
# and no wall is near enough to make a corner. Format: see indoor_square.yaml.
name: tiny_room
resolution: 0.05
bounds: [-0.5, -0.5, 6.5, 5.5]
start: [2.0, 2.0, 0.0]
region: [[1.5, 1.5], [4.5, 1.5], [4.5, 3.5], [1.5, 3.5]]
obstacles:
  - {shape: box, x: 3.0, y: -0.1, yaw: 0.0, size: [6.4, 0.2, 1.2]}
  - {shape: box, x: 3.0, y: 5.1, yaw: 0.0, size: [6.4, 0.2, 1.2]}
  - {shape: box, x: -0.1, y: 2.5, yaw: 0.0, size: [0.2, 5.0, 1.2]}
  - {shape: box, x: 6.1, y: 2.5, yaw: 0.0, size: [0.2, 5.0, 1.2]}
