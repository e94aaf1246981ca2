"""Layered 2D costmap: the a-priori map, an obstacle layer with ray-traced clearing, inflation.

After ROS costmap_2d / Nav2 nav2_costmap_2d (Marder-Eppstein et al., "The Office Marathon", ICRA
2010; Lu, Hershberger & Smart, "Layered Costmaps for Context-Sensitive Navigation", IROS 2014):

- **static layer**: the occupancy map's occupied cells are obstacles for good (the sensors never
  clear a mapped wall, as in Nav2); its unknown cells are obstacles too while no ray has crossed
  them (``unknown_is_lethal``), so the footprint never overhangs space nobody has seen;
- **obstacle layer**: each ``update`` first clears, then marks. Clearing traces a ray from the
  sensor origin to every hit, and to every no-return endpoint, up to ``raytrace_max_range_m``
  (OpenCV's 8-connected Bresenham ``cv2.polylines``, all rays in one call); the cells a ray
  crosses lose their mark, except the cells hit in this update. Marking sets every hit within
  ``obstacle_max_range_m``. A mark is kept until a ray clears it, and remembers the stamp it was
  first set at, so ``persistent_obstacles(min_age_s)`` gives the cells marked for ≥ ``min_age_s``;
- **inflation** for the 0.80 × 0.84 m rectangle, Nav2's cost function on the exact Euclidean
  distance d from a cell centre to the nearest obstacle cell centre (``cv2.distanceTransform``,
  DIST_MASK_PRECISE: Felzenszwalb & Huttenlocher's exact EDT):
  d = 0 → LETHAL; d ≤ r_in (inscribed radius 0.40 m: the rectangle hits at *every* heading) →
  INSCRIBED; beyond, 252·exp(−k·(d − r_in)) down to 1 at ``inflation_radius_m``, FREE after it.
  Cells with cost ≥ ``circumscribed_cost`` (d ≤ r_circ = 0.58 m) hit at *some* heading: a
  planner avoids them where it can and checks the oriented rectangle where it cannot (doors:
  the building's 0.9 m doors admit the 0.84 m wide robot driving straight through, but no disk
  of the circumscribed radius, so that radius cannot be the lethal one).

Whole map at the map's resolution, not a rolling window: the global planner needs the whole map
anyway (as move_base's global costmap does), and each update only touches a window: the rays'
bounding box for clearing and marking, and, for inflation, the bounding box of the cells whose
obstacle state changed, grown by the inflation radius (distances read from a window grown once
more), so a steady scene costs no inflation at all.

Cost values (uint8, Nav2's): FREE 0, 1..252 inflated, INSCRIBED 253, LETHAL 254, UNKNOWN 255.
Arrays are (H, W) in the map image layout of ``common.grid`` (row 0 at the top); points are
(N, 2) float map-frame metres; stamps are sim seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from common.config import option
from common.grid import GridSpec, OccupancyMap, encode_png
from common.robot import PANTHER, RobotGeometry

FREE = 0
MAX_INFLATED = 252
INSCRIBED = 253
LETHAL = 254
UNKNOWN = 255


@dataclass(frozen=True)
class CostmapConfig:
    obstacle_max_range_m: float = option(4.5, "hits further than this from the sensor do not "
                                         "mark [m] (the cloud2d reaches 5 m)")
    raytrace_max_range_m: float = option(5.0, "rays clear up to this far from the sensor [m]")
    inflation_radius_m: float = option(1.0, "cost decays to 1 at this distance from an obstacle "
                                       "cell and is FREE beyond [m]")
    cost_scaling_factor: float = option(3.0, "k of the decay 252·exp(−k·(d − r_in)) [1/m]")
    footprint_padding_m: float = option(0.0, "added to the inscribed and circumscribed radii [m]")
    unknown_is_lethal: bool = option(True, "the map's unknown cells are obstacles until a ray "
                                     "crosses them")

    def __post_init__(self) -> None:
        if not 0 < self.obstacle_max_range_m <= self.raytrace_max_range_m:
            raise ValueError("CostmapConfig: need 0 < obstacle_max_range_m <= raytrace_max_range_m")
        if not (self.inflation_radius_m > 0 and self.cost_scaling_factor > 0
                and self.footprint_padding_m >= 0):
            raise ValueError("CostmapConfig: inflation_radius_m, cost_scaling_factor must be > 0, "
                             "footprint_padding_m >= 0")


Window = tuple[int, int, int, int]  # r0, r1, c0, c1: rows r0..r1-1, cols c0..c1-1


class Costmap:
    """The layered costmap of one map; ``costs`` is current after every ``update``."""

    def __init__(self, occupancy: OccupancyMap, cfg: CostmapConfig = CostmapConfig(), *,
                 robot: RobotGeometry = PANTHER) -> None:
        self.spec: GridSpec = occupancy.spec
        self.cfg = cfg
        self.robot = robot
        self.inscribed_radius_m = robot.coverage_radius_m + cfg.footprint_padding_m
        self.circumscribed_radius_m = robot.robot_radius_m + cfg.footprint_padding_m
        shape = (self.spec.height, self.spec.width)
        self.static_lethal = occupancy.occupied.copy()
        self.static_unknown = ~(occupancy.free | occupancy.occupied)
        self.seen = np.zeros(shape, bool)  # crossed by a ray at least once
        self.marked_since_s = np.full(shape, np.nan)  # first stamp of the current mark; NaN: none
        self.stamp_s = -math.inf
        self.costs = np.zeros(shape, np.uint8)
        self._lut = _cost_lut(self.spec.resolution_m, self.inscribed_radius_m,
                              cfg.inflation_radius_m, cfg.cost_scaling_factor)
        self.circumscribed_cost = self.cost_at(self.circumscribed_radius_m)
        self._inflate((0, shape[0], 0, shape[1]))

    def update(self, points_in_map: np.ndarray, sensor_origin_xy_m: tuple[float, float],
               stamp_s: float, *, clear_endpoints_in_map: np.ndarray | None = None) -> None:
        """Clear along every ray, mark every hit, re-inflate where obstacles changed.

        ``points_in_map``: (N, 2) hits; ``clear_endpoints_in_map``: (M, 2) ends of no-return
        beams (e.g. a LaserScan's +inf bins at the raytrace range), which clear but never mark.
        """
        if not math.isfinite(stamp_s):
            raise ValueError(f"costmap update: stamp {stamp_s} is not finite")
        points = _xy(points_in_map, "points_in_map")
        ends = points if clear_endpoints_in_map is None else np.concatenate(
            [points, _xy(clear_endpoints_in_map, "clear_endpoints_in_map")])
        self.stamp_s = max(self.stamp_s, stamp_s)
        win = self._ray_window(sensor_origin_xy_m)
        if win is None:
            return
        before = self._sources(win)
        crossed = self._trace(win, sensor_origin_xy_m, ends)
        r0, r1, c0, c1 = win
        self.seen[r0:r1, c0:c1] |= crossed
        hit_rows, hit_cols = self._hit_cells(points, sensor_origin_xy_m)
        inside = (hit_rows >= r0) & (hit_rows < r1) & (hit_cols >= c0) & (hit_cols < c1)
        crossed[hit_rows[inside] - r0, hit_cols[inside] - c0] = False  # a hit keeps its mark's age
        since = self.marked_since_s[r0:r1, c0:c1]
        since[crossed] = np.nan
        fresh = np.isnan(self.marked_since_s[hit_rows, hit_cols])
        self.marked_since_s[hit_rows[fresh], hit_cols[fresh]] = stamp_s
        changed = np.argwhere(before != self._sources(win))
        if changed.size:
            lo, hi = changed.min(axis=0), changed.max(axis=0)
            self._inflate((r0 + int(lo[0]), r0 + int(hi[0]) + 1, c0 + int(lo[1]), c0 + int(hi[1]) + 1))

    def cost_at(self, distance_m: float) -> int:
        """The inflation cost of a cell whose centre is ``distance_m`` from an obstacle cell's."""
        d2 = round((distance_m / self.spec.resolution_m) ** 2)
        return int(self._lut[min(len(self._lut) - 1, d2)])

    def obstacles(self) -> np.ndarray:
        """bool (H, W): cells the obstacle layer holds marked now."""
        return ~np.isnan(self.marked_since_s)

    def persistent_obstacles(self, min_age_s: float) -> np.ndarray:
        """bool (H, W): marked cells outside the map's walls, marked for ≥ ``min_age_s``."""
        with np.errstate(invalid="ignore"):
            old = self.stamp_s - self.marked_since_s >= min_age_s
        return old & ~self.static_lethal

    def clear_obstacles(self) -> None:
        """Forget every mark (a recovery behaviour, or sim time restarting)."""
        self.marked_since_s[:] = np.nan
        self.stamp_s = -math.inf
        self._inflate((0, self.spec.height, 0, self.spec.width))

    def costs_png(self) -> bytes:
        """The cost layer as lossless 8-bit PNG bytes (values as in the module doc)."""
        return encode_png(self.costs)

    # --- internals -------------------------------------------------------------------------

    def _sources(self, win: Window) -> np.ndarray:
        """bool window: cells inflation grows from (static walls, marks, unseen unknown)."""
        r0, r1, c0, c1 = win
        src = self.static_lethal[r0:r1, c0:c1] | ~np.isnan(self.marked_since_s[r0:r1, c0:c1])
        if self.cfg.unknown_is_lethal:
            src |= self.static_unknown[r0:r1, c0:c1] & ~self.seen[r0:r1, c0:c1]
        return src

    def _ray_window(self, origin_xy_m: tuple[float, float]) -> Window | None:
        reach = self.cfg.raytrace_max_range_m
        ra, ca = self.spec.world_to_cell(origin_xy_m[0] - reach, origin_xy_m[1] + reach)
        rb, cb = self.spec.world_to_cell(origin_xy_m[0] + reach, origin_xy_m[1] - reach)
        return self._clip((math.floor(ra), math.ceil(rb) + 1, math.floor(ca), math.ceil(cb) + 1))

    def _clip(self, win: Window) -> Window | None:
        r0, r1 = max(0, win[0]), min(self.spec.height, win[1])
        c0, c1 = max(0, win[2]), min(self.spec.width, win[3])
        return (r0, r1, c0, c1) if r0 < r1 and c0 < c1 else None

    def _trace(self, win: Window, origin_xy_m: tuple[float, float], ends: np.ndarray) -> np.ndarray:
        """bool window: cells the rays from the origin to ``ends`` (cut at the raytrace range) cross."""
        ox, oy = origin_xy_m
        d = ends - (ox, oy)
        rng = np.hypot(d[:, 0], d[:, 1])
        scale = np.minimum(1.0, self.cfg.raytrace_max_range_m / np.maximum(rng, 1e-9))
        tips = (ox, oy) + d * scale[:, None]
        rows, cols = self.spec.world_to_cell(np.append(tips[:, 0], ox), np.append(tips[:, 1], oy))
        px = np.stack([_index(cols) - win[2], _index(rows) - win[0]], axis=1).astype(np.int32)
        key = np.unique(px[:-1, 1].astype(np.int64) << 32 | (px[:-1, 0].astype(np.int64) & 0xFFFFFFFF))
        tips_px = np.stack([(key & 0xFFFFFFFF).astype(np.int32), (key >> 32).astype(np.int32)],
                           axis=1)  # beams that end in one cell draw one line
        segments = np.empty((len(tips_px), 2, 2), np.int32)
        segments[:, 0] = px[-1]
        segments[:, 1] = tips_px
        canvas = np.zeros((win[1] - win[0], win[3] - win[2]), np.uint8)
        cv2.polylines(canvas, list(segments), False, 1, lineType=cv2.LINE_8)
        return canvas > 0

    def _hit_cells(self, points: np.ndarray, origin_xy_m: tuple[float, float]):
        near = np.hypot(points[:, 0] - origin_xy_m[0], points[:, 1] - origin_xy_m[1])
        p = points[near <= self.cfg.obstacle_max_range_m]
        rows, cols = self.spec.world_to_cell(p[:, 0], p[:, 1])
        rows, cols = _index(rows), _index(cols)
        inside = (rows >= 0) & (rows < self.spec.height) & (cols >= 0) & (cols < self.spec.width)
        return rows[inside], cols[inside]

    def _inflate(self, changed: Window) -> None:
        """Recompute ``costs`` on ``changed`` grown by the inflation radius."""
        grow = math.ceil(self.cfg.inflation_radius_m / self.spec.resolution_m) + 1
        out = self._clip((changed[0] - grow, changed[1] + grow, changed[2] - grow, changed[3] + grow))
        src = self._clip((changed[0] - 2 * grow, changed[1] + 2 * grow,
                          changed[2] - 2 * grow, changed[3] + 2 * grow))
        assert out is not None and src is not None
        obstacle = self._sources(src)
        dist_px = cv2.distanceTransform((~obstacle).astype(np.uint8), cv2.DIST_L2,
                                        cv2.DIST_MASK_PRECISE)
        d2 = np.minimum(np.rint(dist_px * dist_px), len(self._lut) - 1).astype(np.intp)
        cost = self._lut[d2]
        r0, r1, c0, c1 = out[0] - src[0], out[1] - src[0], out[2] - src[2], out[3] - src[2]
        cost = cost[r0:r1, c0:c1]
        win = (slice(out[0], out[1]), slice(out[2], out[3]))
        cost[self.static_unknown[win] & ~self.seen[win]] = UNKNOWN
        self.costs[out[0]:out[1], out[2]:out[3]] = cost


def _cost_lut(resolution_m: float, inscribed_m: float, inflation_m: float, k: float) -> np.ndarray:
    """uint8 cost indexed by the squared distance in cells (exact EDT distances are √integer)."""
    n = math.ceil(inflation_m / resolution_m) ** 2 + 2
    d_m = np.sqrt(np.arange(n, dtype=float)) * resolution_m
    decay = np.rint(MAX_INFLATED * np.exp(-k * (d_m - inscribed_m)))
    lut = np.where(d_m <= inflation_m, np.clip(decay, 1, MAX_INFLATED), FREE)
    lut[d_m <= inscribed_m] = INSCRIBED
    lut[0] = LETHAL
    lut[-1] = FREE
    return lut.astype(np.uint8)


def _index(fractional: np.ndarray) -> np.ndarray:
    """Fractional cells → the integer cells containing them, as ``GridSpec.world_to_index``."""
    return np.floor(fractional + 0.5).astype(np.intp)


def _xy(points: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"costmap update: {name} must be (N, 2), got shape {arr.shape}")
    return arr[np.isfinite(arr).all(axis=1)]


def base_to_map(points_base: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """(N, 2) base-frame points (a Cloud2D) → map frame, given the robot's pose in the map."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    p = np.asarray(points_base, dtype=float)
    return p @ np.array([[c, s], [-s, c]]) + (x_m, y_m)
