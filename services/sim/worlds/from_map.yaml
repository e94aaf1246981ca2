# from_map: a map_server map extruded into 1.2 m walls. The map ships beside this file: a synthetic
# 30 m x 21 m building (rooms off two corridors, doors, tables with chairs, shelves, pillars; 254 free,
# 205 unknown outside, 0 occupied; 0.05 m/px), written by
#   python -m bench.fixtures.building_map --out services/sim/worlds/maps --sizes 30x21 --scan-rays 0
# Any map_server YAML (+ image) works the same: give its path as the world, or write a file like this
# one (a relative map path is read from this file's folder). Format: see indoor_square.yaml.
name: from_map
from_map:
  map: maps/building_30x21_seed0.yaml
  wall_height: 1.2
