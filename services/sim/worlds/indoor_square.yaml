# indoor_square: the thesis' simple indoor world (Fig. 5.8): a 6 m x 6 m walled room.
# World format (map frame, metres, radians):
#   bounds: [xmin, ymin, xmax, ymax]  extent of the exported map
#   resolution: map resolution in m/px
#   start: [x, y, yaw]                robot start pose
#   region: [[x, y], ...]             area-of-interest polygon (omit: all free space)
#   obstacles: list of {shape: box, x, y, yaw, size: [sx, sy, sz]}
#                    or {shape: cylinder, x, y, radius, height}
#   mapped: false on an obstacle keeps it out of the a-priori map
name: indoor_square
resolution: 0.05
bounds: [-0.5, -0.5, 6.5, 6.5]
start: [1.0, 1.0, 0.0]
region: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [0.0, 6.0]]
obstacles:
  - {shape: box, x: 3.0, y: -0.1, yaw: 0.0, size: [6.4, 0.2, 1.2]}
  - {shape: box, x: 3.0, y: 6.1, yaw: 0.0, size: [6.4, 0.2, 1.2]}
  - {shape: box, x: -0.1, y: 3.0, yaw: 0.0, size: [0.2, 6.0, 1.2]}
  - {shape: box, x: 6.1, y: 3.0, yaw: 0.0, size: [0.2, 6.0, 1.2]}
