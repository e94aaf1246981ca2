# outdoor_open: the thesis' outdoor test site, re-imagined: a 34 m x 55 m yard closed by building
# walls and fences, with a 22 m x 14 m area of interest. Inside the area: a fountain with one flat
# and one curved side (a D: a square-cornered west half and a half-disc east half), trees, lamp poles and a garden
# table whose top (0.72-0.76 m) is above the 2D mapping lidar's plane (0.55 m): the a-priori map
# shows only its four legs, the 3D lidar sees the top. Format: see indoor_square.yaml.
name: outdoor_open
resolution: 0.05
bounds: [-1.0, -1.0, 35.0, 56.0]
start: [7.0, 21.0, 0.0]
max_speed: 2.0  # outdoors: the Panther's rated top speed
region: [[6.0, 20.0], [28.0, 20.0], [28.0, 34.0], [6.0, 34.0]]
obstacles:
  # perimeter: buildings (south, north) and fences (west, east)
  - {shape: box, x: 17.0, y: -0.2, size: [34.8, 0.4, 6.0]}
  - {shape: box, x: 17.0, y: 55.2, size: [34.8, 0.4, 6.0]}
  - {shape: box, x: -0.2, y: 27.5, size: [0.4, 55.0, 1.5]}
  - {shape: box, x: 34.2, y: 27.5, size: [0.4, 55.0, 1.5]}
  # fountain: flat west side, curved east side, 0.8 m high basin
  - {shape: box, x: 16.3, y: 27.0, size: [1.8, 3.6, 0.8]}  # west half: square corners
  - {shape: cylinder, x: 17.2, y: 27.0, radius: 1.8, height: 0.8}  # east half: round
  # trees and lamp poles in the area of interest
  - {shape: cylinder, x: 10.0, y: 31.0, radius: 0.22, height: 5.0}
  - {shape: cylinder, x: 24.5, y: 23.0, radius: 0.25, height: 5.0}
  - {shape: cylinder, x: 12.0, y: 24.0, radius: 0.06, height: 3.5}
  - {shape: cylinder, x: 23.0, y: 31.5, radius: 0.06, height: 3.5}
  # garden table: four legs (mapped) and a top above the mapping plane (not in the map)
  - {shape: box, x: 21.0, y: 26.5, size: [1.2, 0.8, 0.04], z: 0.72}
  - {shape: cylinder, x: 20.47, y: 26.17, radius: 0.03, height: 0.72}
  - {shape: cylinder, x: 21.53, y: 26.17, radius: 0.03, height: 0.72}
  - {shape: cylinder, x: 20.47, y: 26.83, radius: 0.03, height: 0.72}
  - {shape: cylinder, x: 21.53, y: 26.83, radius: 0.03, height: 0.72}
  # outside the area: trees along the fences, a shed, a parked van
  - {shape: cylinder, x: 3.0, y: 10.0, radius: 0.3, height: 6.0}
  - {shape: cylinder, x: 3.0, y: 45.0, radius: 0.3, height: 6.0}
  - {shape: cylinder, x: 31.0, y: 45.0, radius: 0.3, height: 6.0}
  - {shape: box, x: 30.0, y: 8.0, yaw: 0.3, size: [3.0, 2.5, 2.4]}
  - {shape: box, x: 8.0, y: 44.0, yaw: 1.2, size: [5.0, 2.0, 2.0]}
