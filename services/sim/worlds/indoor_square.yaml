# indoor_square: the thesis' simple indoor world (Fig. 5.8): a 6 m x 6 m walled room.
#
# World format (map frame, metres, radians) — every world file:
#   name: <str>                       defaults to the file name
#   bounds: [xmin, ymin, xmax, ymax]  extent of the exported a-priori map
#   resolution: 0.05                  map resolution in m/px
#   start: [x, y, yaw]                robot start pose (inside bounds)
#   region: [[x, y], ...]             area-of-interest polygon (omit: all free space)
#   map_scan_height: 0.55             height of the 2D lidar that "mapped" the world: obstacles
#                                     that do not cross this plane are missing from the map
#   max_speed: 1.0                    the place's speed limit [m/s], at most the base's 2.0
#                                     (default 1.0: indoors); a mission may set a lower one
#   obstacles: list of
#     {shape: box, x, y, yaw, size: [sx, sy, sz], z}      yaw-rotated box, bottom at z (default 0)
#     {shape: cylinder, x, y, radius, height, z}          upright cylinder
#     mapped: false                                       keep it out of the a-priori map
# A from_map world instead extrudes a map's occupied cells into walls:
#   from_map: {map: <map_server yaml | image>, wall_height: 1.2,
#              resolution: 0.05, origin: [x, y]}           (the last two for a bare image)
#   start and obstacles as above (start default: the free cell farthest from any wall)
# A bare map_server YAML given as the world is the same as a from_map world of it.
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
