# two_rooms: a 3.9 m x 3.5 m room and a 2.9 m x 3.5 m one side by side, joined by a 1.4 m
# doorway in the wall between them (x = 3.9 .. 4.1 m, doorway y 0.8 .. 2.2 m, off-centre). Rooms
# of different sizes and an off-centre doorway leave the map without a symmetry a localizer could
# confuse. Written for the closed_door scenario, which shuts the doorway for a while
# mid-mission. Format: see indoor_square.yaml.
name: two_rooms
resolution: 0.05
bounds: [-0.5, -0.5, 7.5, 4.0]
start: [1.0, 1.0, 0.0]
region: [[0.0, 0.0], [7.0, 0.0], [7.0, 3.5], [0.0, 3.5]]
obstacles:
  # outer walls
  - {shape: box, x: 3.5, y: -0.1, size: [7.4, 0.2, 1.2]}
  - {shape: box, x: 3.5, y: 3.6, size: [7.4, 0.2, 1.2]}
  - {shape: box, x: -0.1, y: 1.75, size: [0.2, 3.5, 1.2]}
  - {shape: box, x: 7.1, y: 1.75, size: [0.2, 3.5, 1.2]}
  # the wall between the rooms, either side of the doorway
  - {shape: box, x: 4.0, y: 0.4, size: [0.2, 0.8, 1.2]}
  - {shape: box, x: 4.0, y: 2.85, size: [0.2, 1.3, 1.2]}
