# two_rooms: two 4 m x 4 m rooms side by side, joined by a 1.4 m doorway in the wall between
# them (x = 4 m, doorway y 1.3 .. 2.7 m). Written for the closed_door scenario, which shuts the
# doorway for a while mid-mission. Format: see indoor_square.yaml.
name: two_rooms
resolution: 0.05
bounds: [-0.5, -0.5, 8.5, 4.5]
start: [1.0, 1.0, 0.0]
region: [[0.0, 0.0], [8.0, 0.0], [8.0, 4.0], [0.0, 4.0]]
obstacles:
  # outer walls
  - {shape: box, x: 4.0, y: -0.1, size: [8.4, 0.2, 1.2]}
  - {shape: box, x: 4.0, y: 4.1, size: [8.4, 0.2, 1.2]}
  - {shape: box, x: -0.1, y: 2.0, size: [0.2, 4.0, 1.2]}
  - {shape: box, x: 8.1, y: 2.0, size: [0.2, 4.0, 1.2]}
  # the wall between the rooms, either side of the doorway
  - {shape: box, x: 4.0, y: 0.65, size: [0.2, 1.3, 1.2]}
  - {shape: box, x: 4.0, y: 3.35, size: [0.2, 1.3, 1.2]}
