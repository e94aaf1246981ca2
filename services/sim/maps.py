"""The a-priori map of a world as gmapping would give it, and the area-of-interest mask.

gmapping builds its map from a single-plane 2D lidar at ``map_scan_height_m``: an obstacle is in
the map only if its prism crosses that plane (a table top above it, a curb below it are not);
cells the robot can reach from its start are free, everything it could never see is unknown.
Occupied cells are those whose centre lies inside a mapped obstacle's footprint (the cell holding
the obstacle's centre always counts, so thin poles never vanish). Values: map_saver trinary
(254 free, 0 occupied, 205 unknown), 0.05 m/px by default.

``from_map`` worlds keep the free / unknown split of the map they came from; only the occupied
cells are re-derived from the extruded walls, which makes the round trip a real check.
"""

from __future__ import annotations

import cv2
import numpy as np

from common.grid import FREE_PX, OCCUPIED_PX, UNKNOWN_PX, GridSpec, OccupancyMap, polygon_mask
from services.sim.world import Obstacle, World


def build_map(world: World) -> OccupancyMap:
    """Trinary occupancy map of the world's mapped obstacles, on the world's grid."""
    spec = world.spec
    occupied = rasterize(world.obstacles, spec, scan_height_m=world.map_scan_height_m)
    image = np.full(occupied.shape, UNKNOWN_PX, np.uint8)
    if world.source_map is not None and world.source_map.spec == spec:
        image[world.source_map.free] = FREE_PX
    else:
        image[_reachable(occupied, spec, world.start)] = FREE_PX
    image[occupied] = OCCUPIED_PX
    return OccupancyMap(image, spec, world.name)


def rasterize(obstacles: tuple[Obstacle, ...], spec: GridSpec, *,
              scan_height_m: float | None = None) -> np.ndarray:
    """bool (H, W): cells whose centre is inside a mapped obstacle that crosses the scan plane
    (every mapped obstacle when ``scan_height_m`` is None)."""
    occupied = np.zeros((spec.height, spec.width), bool)
    for o in obstacles:
        if not o.mapped or (scan_height_m is not None and not o.shown_in_map(scan_height_m)):
            continue
        rows, cols = _window(spec, o)
        if rows.size == 0 or cols.size == 0:
            continue
        x, y = spec.cell_to_world(rows[:, None], cols[None, :])
        occupied[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1] |= o.contains_xy(x, y)
        centre = spec.world_to_index(o.x_m, o.y_m)
        if 0 <= centre[0] < spec.height and 0 <= centre[1] < spec.width:
            occupied[centre] = True
    return occupied


def _window(spec: GridSpec, o: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the grid cells under the obstacle's bounding circle."""
    r = o.bound_radius_m + spec.resolution_m
    row_a, col_a = spec.world_to_cell(o.x_m - r, o.y_m + r)
    row_b, col_b = spec.world_to_cell(o.x_m + r, o.y_m - r)
    rows = np.arange(max(0, int(np.floor(row_a))), min(spec.height, int(np.ceil(row_b)) + 1))
    cols = np.arange(max(0, int(np.floor(col_a))), min(spec.width, int(np.ceil(col_b)) + 1))
    return rows, cols


def _reachable(occupied: np.ndarray, spec: GridSpec,
               start: tuple[float, float, float]) -> np.ndarray:
    """Free cells 4-connected to the start cell (what a mapping run from the start could see)."""
    n, labels = cv2.connectedComponents((~occupied).astype(np.uint8), connectivity=4)
    start_rc = spec.world_to_index(start[0], start[1])
    if n <= 1 or not spec.contains(start[0], start[1]) or occupied[start_rc]:
        return ~occupied
    return labels == labels[start_rc]


def build_region(world: World, occ: OccupancyMap) -> np.ndarray:
    """bool (H, W) area of interest (the polygon, or all free space when the world has none)."""
    if not world.region:
        return occ.free.copy()
    return polygon_mask(occ.spec, world.region)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two bool masks (1.0 when both are empty)."""
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union
