# from_map: an ipa_coverage_planning scan map (lab_c_scan: 254 free, 205 unknown, 0 occupied; 0.05 m/px) extruded
# into 1.2 m walls. Any map_server YAML (+ image) works the same: give its path as the world, or
# write a file like this one. Format: see indoor_square.yaml.
name: from_map
from_map:
  map: ../../../../shared/data/ipa_maps/lab_c_scan.png
  resolution: 0.05
  origin: [0.0, 0.0]
  wall_height: 1.2
