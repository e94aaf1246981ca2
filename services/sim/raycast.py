"""Analytic lidar caster for worlds made of vertical prisms (yaw-rotated boxes, upright cylinders)
on a flat ground, for a sensor that stays level (the simulated robot never pitches or rolls).

Method (standard ray–slab and ray–circle intersection, e.g. Kay & Kajiya 1986 "Ray tracing complex
scenes"; Shirley, "Fundamentals of Computer Graphics" §4.4): a level sensor's ray at elevation
``el`` and world azimuth ``phi`` travels a horizontal distance ``s`` while rising ``s·tan(el)``.
A prism is hit where the column's horizontal interval through the footprint, [s_in, s_out], meets
the channel's interval through the prism's height band, [s_lo(el), s_hi(el)]; the range is
``s / cos(el)``. The horizontal part is computed once per (prism, column), the vertical part once
per (prism, channel), and the hit is their broadcast — so a 32 × 512 revolution costs two
(32 × 512) array operations per prism instead of 16,384 ray–shape tests.

Prisms whose height band contains the sensor are grouped by band: inside a group the nearest
footprint along a column is the only candidate (a ray that clears the nearest one's top or bottom
clears every farther one of the same band), which makes hundreds of extruded walls cheap.

Array layout: range images are (channels, columns) float64 metres, ``inf`` = no return; column j
is at sensor azimuth ``-pi + 2·pi·j / columns``, channel i at elevation ``elevations_rad[i]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.sim.world import Obstacle


def cast_prisms(scene: PrismScene, sensor_xyz_m: np.ndarray, sensor_yaw_rad: float, *,
                elevations_rad: np.ndarray, azimuths_rad: np.ndarray, min_range_m: float,
                max_range_m: float) -> np.ndarray:
    """(C, W) ranges from a level sensor at ``sensor_xyz_m`` (map frame), heading
    ``sensor_yaw_rad``."""
    tan_el = np.tan(elevations_rad)[:, None]
    cos_el = np.cos(elevations_rad)[:, None]
    phi = azimuths_rad + sensor_yaw_rad
    ux, uy = np.cos(phi)[None, :], np.sin(phi)[None, :]
    sx, sy, sz = (float(v) for v in sensor_xyz_m)
    s_best = _ground(tan_el, sz) * np.ones((1, azimuths_rad.size))
    for group in scene.groups(sz):
        s_in, s_out = group.horizontal(sx, sy, ux, uy)  # (P, W) each
        if group.spans_sensor:
            hits = [_nearest_in_band(group, s_in, s_out, tan_el, sz)]
        else:
            hits = [_hit_one(s_in[k], s_out[k], group.z0[k], group.z1[k], tan_el, sz)
                    for k in range(group.size)]
        for cols, s_hit in hits:  # only the columns whose rays cross the footprint
            s_best[:, cols] = np.minimum(s_best[:, cols], s_hit)
    ranges = s_best / cos_el
    ranges[(ranges < min_range_m) | (ranges > max_range_m)] = np.inf
    return ranges


def _ground(tan_el: np.ndarray, sz: float) -> np.ndarray:
    """(C, 1) horizontal distance at which each channel meets the ground plane z = 0."""
    with np.errstate(divide="ignore"):
        s = np.where(tan_el < 0, -sz / tan_el, np.inf)
    return s


def _band(tan_el: np.ndarray, z0: np.ndarray, z1: np.ndarray, sz: float):
    """Horizontal interval [lo, hi] over which each ray's height is inside [z0, z1]; broadcasts."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (z0 - sz) / tan_el, (z1 - sz) / tan_el
        lo, hi = np.minimum(a, b), np.maximum(a, b)
    inside = (z0 <= sz) & (sz <= z1)
    flat = tan_el == 0
    lo = np.where(flat, np.where(inside, -np.inf, np.inf), lo)
    hi = np.where(flat, np.where(inside, np.inf, -np.inf), hi)
    return lo, hi


def _hit_one(s_in: np.ndarray, s_out: np.ndarray, z0: float, z1: float, tan_el: np.ndarray,
             sz: float) -> tuple[np.ndarray, np.ndarray]:
    """Columns crossing one prism's footprint, and their (C, K) hit distances (inf = miss)."""
    cols = np.flatnonzero((s_out >= 0) & (s_out >= s_in))
    lo, hi = _band(tan_el, np.array([z0]), np.array([z1]), sz)
    enter = np.maximum(np.maximum(s_in[None, cols], lo), 0.0)
    return cols, np.where(enter <= np.minimum(s_out[None, cols], hi), enter, np.inf)


def _nearest_in_band(group: PrismGroup, s_in: np.ndarray, s_out: np.ndarray, tan_el: np.ndarray,
                     sz: float) -> tuple[np.ndarray, np.ndarray]:
    """Hits on a group whose shared height band holds the sensor (nearest footprint only): the
    columns that cross any footprint and their (C, K) hit distances."""
    valid = (s_out >= 0) & (s_out >= s_in)
    enter = np.where(valid, np.maximum(s_in, 0.0), np.inf)
    s_near = enter.min(axis=0)  # (W,)
    cols = np.flatnonzero(np.isfinite(s_near))
    _, hi = _band(tan_el, group.z0[:1], group.z1[:1], sz)
    near = s_near[None, cols]
    return cols, np.where(near <= hi, near, np.inf)


@dataclass
class PrismGroup:
    """Boxes and cylinders of one kind sharing a role; arrays of shape (P,)."""

    shape: str
    cx: np.ndarray
    cy: np.ndarray
    cos_yaw: np.ndarray
    sin_yaw: np.ndarray
    half_x: np.ndarray  # box half size along its x, or cylinder radius
    half_y: np.ndarray
    z0: np.ndarray
    z1: np.ndarray
    spans_sensor: bool

    @property
    def size(self) -> int:
        return self.cx.size

    def horizontal(self, sx: float, sy: float, ux: np.ndarray, uy: np.ndarray):
        """(P, W) horizontal entry / exit distance of each column's ray through each footprint
        (entry > exit where it misses)."""
        dx, dy = (sx - self.cx)[:, None], (sy - self.cy)[:, None]
        if self.shape == "cylinder":
            b = dx * ux + dy * uy
            disc = b * b - (dx * dx + dy * dy - (self.half_x ** 2)[:, None])
            root = np.sqrt(np.maximum(disc, 0.0))
            miss = disc < 0
            return np.where(miss, np.inf, -b - root), np.where(miss, -np.inf, -b + root)
        c, s = self.cos_yaw[:, None], self.sin_yaw[:, None]
        ox, oy = c * dx + s * dy, -s * dx + c * dy
        lx, ly = c * ux + s * uy, -s * ux + c * uy
        with np.errstate(divide="ignore", invalid="ignore"):
            ax, bx = _slab(ox, lx, self.half_x[:, None])
            ay, by = _slab(oy, ly, self.half_y[:, None])
        return np.maximum(ax, ay), np.minimum(bx, by)


def _slab(origin: np.ndarray, direction: np.ndarray, half: np.ndarray):
    """Entry / exit parameter of a 1D ray on the slab [-half, half] (rays parallel to it: ±inf)."""
    safe = np.where(direction == 0, 1e-300, direction)
    t1, t2 = (-half - origin) / safe, (half - origin) / safe
    return np.minimum(t1, t2), np.maximum(t1, t2)


class PrismScene:
    """The obstacle set in the caster's layout, regrouped only when the set changes."""

    def __init__(self, obstacles: tuple[Obstacle, ...] = ()) -> None:
        self._obstacles = tuple(obstacles)
        self._cache: tuple[float, list[PrismGroup]] | None = None

    def set_obstacles(self, obstacles: tuple[Obstacle, ...]) -> None:
        self._obstacles = tuple(obstacles)
        self._cache = None

    def __len__(self) -> int:
        return len(self._obstacles)

    def groups(self, sensor_z_m: float) -> list[PrismGroup]:
        if self._cache is None or self._cache[0] != sensor_z_m:
            self._cache = (sensor_z_m, _make_groups(self._obstacles, sensor_z_m))
        return self._cache[1]


def _make_groups(obstacles: tuple[Obstacle, ...], sensor_z_m: float) -> list[PrismGroup]:
    """Spanning prisms grouped by (shape, height band); every other prism in a per-shape group."""
    buckets: dict[tuple[str, bool, float, float], list[Obstacle]] = {}
    for o in obstacles:
        spans = o.z_m <= sensor_z_m <= o.z_top_m
        band = (round(o.z_m, 6), round(o.z_top_m, 6)) if spans else (0.0, 0.0)
        buckets.setdefault((o.shape, spans, *band), []).append(o)
    return [_group(shape, spans, members) for (shape, spans, _, _), members in sorted(
        buckets.items(), key=lambda kv: kv[0])]


def _group(shape: str, spans: bool, members: list[Obstacle]) -> PrismGroup:
    def arr(values) -> np.ndarray:
        return np.array(list(values), dtype=np.float64)

    yaw = arr(o.yaw_rad for o in members)
    return PrismGroup(
        shape, arr(o.x_m for o in members), arr(o.y_m for o in members), np.cos(yaw), np.sin(yaw),
        arr(o.size_m[0] if shape == "cylinder" else o.size_m[0] / 2 for o in members),
        arr(o.size_m[0] if shape == "cylinder" else o.size_m[1] / 2 for o in members),
        arr(o.z_m for o in members), arr(o.z_top_m for o in members), spans)
