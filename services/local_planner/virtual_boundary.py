"""Virtual boundary: the area of interest's edge, ray-cast into a scan the planner treats as walls.

The thesis (future work) proposed a virtual laser at the area's boundary so the robot cannot
leave the area while it avoids obstacles. Here the area is a mask on the map grid; from the robot's
pose, ``beams`` rays are marched outwards by sphere tracing on the mask's distance transform
(each step advances by the distance to the nearest outside cell, so a ray crosses open area in a
few steps), and a ray's range is where it reaches the first cell outside the area. Cells off the
grid count as outside.

The virtual scan is merged with the real obstacle cloud bin by bin: a virtual return is kept only
where the real cloud has nothing nearer in the same angular bin, so the planner sees the nearer of
the two, as if one lidar saw both (a real return up to ``merge_tolerance_m`` beyond the virtual
one also hides it, so a wall on the area's edge is not seen twice). Virtual returns inside the
footprint (grown by ``drop_margin_m``) are dropped: a robot that already overlaps the edge must
be able to drive back in, not freeze. With the robot's centre outside the area the boundary is
off (there is no inside to keep to) and ``outside`` says so.

Pure: no bus, no clock. Poses in the map frame, points in the base frame (x forward, y left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from common import messages as m
from common.grid import GridSpec, decode_png
from common.robot import PANTHER


@dataclass(frozen=True)
class VirtualBoundaryConfig:
    beams: int = 360  # rays over the full turn
    max_range_m: float = 5.0  # as the perception's range crop
    max_steps: int = 64  # sphere-tracing iterations per ray
    drop_margin_m: float = 0.02  # virtual returns this close to the footprint are dropped
    merge_tolerance_m: float = 0.05  # a real return at most this far beyond hides the virtual one


@dataclass(frozen=True)
class VirtualScan:
    angles_rad: np.ndarray  # (B,) base-frame beam angles
    ranges_m: np.ndarray  # (B,) float32, inf = no boundary within range
    outside: bool  # the robot's centre is outside the area: no boundary applied

    def points(self) -> np.ndarray:
        ok = np.isfinite(self.ranges_m)
        r, a = self.ranges_m[ok], self.angles_rad[ok]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1).astype(np.float32)


class VirtualBoundary:
    """Ray caster over one area mask (bool (H, W), True = inside) on ``spec``'s grid."""

    def __init__(self, inside: np.ndarray, spec: GridSpec, cfg: VirtualBoundaryConfig | None = None):
        if inside.shape != (spec.height, spec.width):
            raise ValueError(f"area mask {inside.shape} does not match the grid "
                             f"{(spec.height, spec.width)}")
        if not inside.any():
            raise ValueError("area mask has no inside cell")
        self.spec = spec
        self.cfg = cfg or VirtualBoundaryConfig()
        padded = np.pad(inside.astype(np.uint8), 1)  # off-grid = outside
        dist_px = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        self._dist_m = dist_px[1:-1, 1:-1].astype(np.float32) * spec.resolution_m
        self.angles_rad = (np.arange(self.cfg.beams) * (2 * math.pi / self.cfg.beams) - math.pi)

    def distance_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest cell outside the area (0 outside / off grid)."""
        rows, cols = self.spec.world_to_cell(x_m, y_m)
        r = np.rint(rows).astype(np.int64)
        c = np.rint(cols).astype(np.int64)
        on = (r >= 0) & (r < self.spec.height) & (c >= 0) & (c < self.spec.width)
        out = np.zeros(r.shape, np.float32)
        out[on] = self._dist_m[r[on], c[on]]
        return out

    def scan(self, x_m: float, y_m: float, yaw_rad: float) -> VirtualScan:
        cfg = self.cfg
        if float(self.distance_m(np.array(x_m), np.array(y_m))) <= 0.0:
            return VirtualScan(self.angles_rad, np.full(cfg.beams, np.inf, np.float32), True)
        world = self.angles_rad + yaw_rad
        dx, dy = np.cos(world), np.sin(world)
        # distance_m is measured from the sample's cell centre to the nearest outside cell centre,
        # so the edge of that outside cell is at least d − (½ + ½√2) cells from the sample: a safe
        # step; the smallest step is half a cell (the range's resolution). d = 0: an outside cell.
        res = self.spec.resolution_m
        edge_m, slack_m = 0.5 * res, (0.5 + 0.5 * math.sqrt(2.0)) * res
        t = np.zeros(cfg.beams)
        hit = np.zeros(cfg.beams, bool)
        live = np.ones(cfg.beams, bool)
        for _ in range(cfg.max_steps):
            idx = np.flatnonzero(live)
            if idx.size == 0:
                break
            d = self.distance_m(x_m + t[idx] * dx[idx], y_m + t[idx] * dy[idx])
            on_edge = d <= edge_m
            hit[idx[on_edge]] = True
            live[idx[on_edge]] = False
            go = idx[~on_edge]
            t[go] += np.maximum(d[~on_edge] - slack_m, edge_m)
            beyond = go[t[go] > cfg.max_range_m]
            live[beyond] = False
        ranges = np.where(hit & (t <= cfg.max_range_m), t, np.inf).astype(np.float32)
        return VirtualScan(self.angles_rad, ranges, False)


def merge_with_cloud(scan: VirtualScan, cloud_base: np.ndarray, *,
                     half_length_m: float = PANTHER.length_m / 2,
                     half_width_m: float = PANTHER.width_m / 2,
                     drop_margin_m: float = VirtualBoundaryConfig.drop_margin_m,
                     merge_tolerance_m: float = VirtualBoundaryConfig.merge_tolerance_m) -> np.ndarray:
    """The real cloud plus the virtual returns that are nearer than the real ones in their bin
    (by more than ``merge_tolerance_m``: a wall on the edge is not doubled)."""
    virtual = scan.points()
    if virtual.size == 0:
        return cloud_base
    beams = scan.angles_rad.size
    keep = np.isfinite(scan.ranges_m)
    bins_v = np.flatnonzero(keep)
    if cloud_base.size:
        real = cloud_base[np.isfinite(cloud_base).all(axis=1)]
        angle = np.arctan2(real[:, 1], real[:, 0])
        bins_r = np.floor((angle + math.pi) / (2 * math.pi) * beams + 0.5).astype(np.int64) % beams
        nearest = np.full(beams, np.inf)
        np.minimum.at(nearest, bins_r, np.hypot(real[:, 0], real[:, 1]))
        hidden = nearest[bins_v] <= scan.ranges_m[bins_v] + merge_tolerance_m
        virtual = virtual[~hidden]
    inside = (np.abs(virtual[:, 0]) <= half_length_m + drop_margin_m) & (
        np.abs(virtual[:, 1]) <= half_width_m + drop_margin_m)
    virtual = virtual[~inside]
    if virtual.size == 0:
        return cloud_base
    return np.concatenate([cloud_base.astype(np.float32, copy=False), virtual]) if cloud_base.size \
        else virtual


class AreaBoundary:
    """The virtual boundary of the running mission, rebuilt when its area message changes.

    ``update`` returns an error string for an area it cannot use (the previous one stays in
    force); ``enabled`` is False (boundary off) until a usable area arrives, when the area says
    ``virtual_boundary=False``, or when the service switched it off.
    """

    def __init__(self, cfg: VirtualBoundaryConfig | None = None, *, enabled: bool = True) -> None:
        self.cfg = cfg or VirtualBoundaryConfig()
        self.switched_on = enabled
        self.boundary: VirtualBoundary | None = None
        self.mission_id = ""
        self._key: tuple[str, bytes, float, float, float, bool] | None = None
        self._requested = True

    @property
    def enabled(self) -> bool:
        return self.switched_on and self._requested and self.boundary is not None

    def update(self, area: m.AreaOfInterest) -> str | None:
        key = (area.mission_id, area.region_png, area.resolution_m, area.origin_x_m,
               area.origin_y_m, area.virtual_boundary)
        if key == self._key:
            return None
        try:
            inside = decode_png(area.region_png) > 127
            spec = GridSpec(area.resolution_m, area.origin_x_m, area.origin_y_m,
                            inside.shape[1], inside.shape[0])
            boundary = VirtualBoundary(inside, spec, self.cfg)
        except ValueError as exc:
            return f"area of mission {area.mission_id!r} unusable: {exc}"
        self._key, self.boundary, self.mission_id = key, boundary, area.mission_id
        self._requested = area.virtual_boundary
        return None

    def admits(self, x_m: float, y_m: float) -> bool:
        """Whether a goal at (x, y) is inside the area (always, with the boundary off)."""
        if not self.enabled:
            return True
        assert self.boundary is not None
        return float(self.boundary.distance_m(np.array(x_m), np.array(y_m))) > 0.0

    def apply(self, x_m: float, y_m: float, yaw_rad: float,
              cloud_base: np.ndarray) -> tuple[np.ndarray, VirtualScan | None]:
        """The cloud the planner should avoid (real merged with virtual) and the virtual scan."""
        if not self.enabled:
            return cloud_base, None
        assert self.boundary is not None
        scan = self.boundary.scan(x_m, y_m, yaw_rad)
        merged = merge_with_cloud(scan, cloud_base, drop_margin_m=self.cfg.drop_margin_m,
                                  merge_tolerance_m=self.cfg.merge_tolerance_m)
        return merged, scan
