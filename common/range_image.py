"""Lidar revolutions as range images: uint16 millimetres on the (ring, column) grid plus the beam
table, as an Ouster sensor sends them, and back to a ``LidarPoints`` within 1 mm.

``encode_revolution(msg)`` is the entry point; ``decode_revolution(data)`` its inverse.

A ``LidarPoints`` carries points and rings only, so the beam table is estimated from the
revolution itself and then verified:

- elevation of ring ``i`` = median of asin(z / r) over the ring's points [rad];
- columns: the azimuth step is the median gap between neighbouring azimuths of the fullest ring,
  ``columns = round(2π / step)``; ``azimuth0_rad`` is the first column's azimuth (columns run
  counter-clockwise from it, as ``services/sim/lidar.py`` lays them out);
- range = round(|p| · 1000) mm, 0 = no return.

The decoded point is ``direction(ring, column) · range_mm / 1000``. The encoder rebuilds every
point so and keeps on the grid only those within ``MAX_ERROR_M`` (1 mm), in (ring, column) order,
one per cell, with a range in 1 … 65535 mm. The others travel verbatim (float32, with their index
and ring): the simulator's range noise can push a return within centimetres of the sensor past
zero, which flips it through the origin. So a decoded revolution holds the same points in the
same order, each within 1 mm; ``encode_revolution`` returns None (the caller keeps the raw
message) when no beam table fits or more than ``MAX_OUTLIER_SHARE`` of the points are off it.

Image layout: (channels, columns) uint16, row = ring, column = azimuth index. On the wire each
row is delta-coded along its columns (wrapping uint16) and the bytes split into a high-byte and a
low-byte plane, so that a general compressor (zstd) finds the smooth high bytes; the payload is
a msgpack map (``RANGE_IMAGE_TYPE``), compressed by whatever container holds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import msgpack
import numpy as np

from common import messages as m

RANGE_IMAGE_TYPE = "LidarRangeImage"
RANGE_IMAGE_VERSION = 1
MAX_ERROR_M = 1e-3
MAX_OUTLIER_SHARE = 0.1
REUSE_OUTLIER_SHARE = 0.01  # more off the grid with the last table: estimate it again
MM_PER_M = 1000.0


def encode_revolution(msg: m.LidarPoints) -> bytes | None:
    """The revolution as a range-image payload, or None when it does not fit one (no beam table
    found, or more than ``MAX_OUTLIER_SHARE`` of its points off the grid)."""
    return RangeImageEncoder().encode(msg)


class RangeImageEncoder:
    """Encodes a stream of revolutions, reusing the last beam table while it fits (the sensor
    does not change between revolutions; estimating the table is half the cost)."""

    def __init__(self) -> None:
        self.table: BeamTable | None = None

    def encode(self, msg: m.LidarPoints) -> bytes | None:
        if len(msg.points) < 2:
            return None
        points = msg.points  # float32, as LidarPoints validates
        ranges_m = np.sqrt(np.einsum("ij,ij->i", points, points))
        if self.table is not None:
            data = _encode(msg, points, ranges_m, self.table, REUSE_OUTLIER_SHARE)
            if data is not None:
                return data
        self.table = _beam_table(points, msg.ring.astype(np.int64), ranges_m)
        if self.table is None:
            return None
        return _encode(msg, points, ranges_m, self.table, MAX_OUTLIER_SHARE)


@dataclass(frozen=True)
class BeamTable:
    """Elevation per ring [rad]; ``columns`` azimuths, counter-clockwise from ``azimuth0_rad``."""

    elevations_rad: np.ndarray
    columns: int
    azimuth0_rad: float
    rays: np.ndarray = field(init=False, repr=False)  # (C·W, 3) unit rays, sensor frame, row-major

    def __post_init__(self) -> None:
        el = self.elevations_rad[:, None]
        az = self.azimuth0_rad + np.arange(self.columns)[None, :] * (2 * math.pi / self.columns)
        rays = np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                            np.sin(el)), axis=-1)
        object.__setattr__(self, "rays", rays.reshape(-1, 3).astype(np.float32))

    def directions(self, cell: np.ndarray) -> np.ndarray:
        """(N, 3) unit rays of the beams at cells ``ring · columns + column``, sensor frame."""
        return np.take(self.rays, cell, axis=0)


def _encode(msg: m.LidarPoints, points: np.ndarray, ranges_m: np.ndarray, table: BeamTable,
            max_outlier_share: float) -> bytes | None:
    ring = msg.ring.astype(np.int64)
    if ring.max() >= len(table.elevations_rad):
        return None
    cell = ring * table.columns + _columns(msg.points, table)
    range_mm = np.rint(ranges_m * MM_PER_M)
    on_grid = (range_mm >= 1) & (range_mm <= 65535)
    rebuilt = table.directions(cell) * (range_mm / np.float32(MM_PER_M))[:, None]  # as decoded
    close = np.abs(rebuilt - msg.points) <= MAX_ERROR_M  # per axis (a reduction along the short
    on_grid &= close[:, 0] & close[:, 1] & close[:, 2]  # axis costs ten times these columns)
    on_grid &= _increasing(cell, on_grid)
    if (~on_grid).sum() > max_outlier_share * len(points):
        return None
    image = np.zeros((len(table.elevations_rad), table.columns), np.uint16)
    image.reshape(-1)[cell[on_grid]] = range_mm[on_grid].astype(np.uint16)
    off = np.flatnonzero(~on_grid)
    return msgpack.packb({
        "_type": RANGE_IMAGE_TYPE, "_v": RANGE_IMAGE_VERSION, "stamp": msg.stamp, "frame": msg.frame,
        "sensor_in_base": list(msg.sensor_in_base), "elevations_rad": table.elevations_rad.tobytes(),
        "azimuth0_rad": table.azimuth0_rad, "columns": table.columns, "ranges": _pack_image(image),
        "off_index": off.astype("<u4").tobytes(), "off_points": msg.points[off].astype("<f4").tobytes(),
        "off_ring": msg.ring[off].astype("<u2").tobytes(),
    }, use_bin_type=True)


def decode_revolution(data: bytes) -> m.LidarPoints:
    """The ``LidarPoints`` a range-image payload holds, its points in their original order."""
    body = msgpack.unpackb(data, raw=False)
    if body.get("_type") != RANGE_IMAGE_TYPE or body.get("_v") != RANGE_IMAGE_VERSION:
        raise m.MessageError(f"not a range image v{RANGE_IMAGE_VERSION}: {body.get('_type')!r}")
    table = BeamTable(np.frombuffer(body["elevations_rad"], np.float64), int(body["columns"]),
                      float(body["azimuth0_rad"]))
    image = _unpack_image(body["ranges"], len(table.elevations_rad), table.columns)
    grid_points, grid_ring = _points(image, table)
    off = np.frombuffer(body["off_index"], "<u4").astype(np.int64)
    total = len(grid_points) + len(off)
    points = np.empty((total, 3), np.float32)
    ring = np.empty(total, np.uint16)
    on_grid = np.ones(total, bool)
    on_grid[off] = False
    points[on_grid], ring[on_grid] = grid_points, grid_ring
    points[off] = np.frombuffer(body["off_points"], "<f4").reshape(-1, 3)
    ring[off] = np.frombuffer(body["off_ring"], "<u2")
    x, y, z, yaw = (float(v) for v in body["sensor_in_base"])
    return m.LidarPoints(stamp=float(body["stamp"]), points=points, ring=ring,
                         sensor_in_base=(x, y, z, yaw), frame=str(body["frame"]))


def _increasing(cell: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Mask of the kept points whose cell lies after every earlier kept point's cell (so the kept
    points are in row-major order and no two share a cell)."""
    kept = np.where(keep, cell, -1)
    before = np.concatenate([[-1], np.maximum.accumulate(kept)[:-1]])
    return keep & (cell > before)


def _beam_table(points: np.ndarray, ring: np.ndarray, ranges_m: np.ndarray) -> BeamTable | None:
    """The beam table estimated from one revolution's points."""
    channels = int(ring.max()) + 1
    sin_el = np.clip(points[:, 2] / ranges_m, -1.0, 1.0)
    elevation = np.arcsin(sin_el)
    counts = np.bincount(ring, minlength=channels)
    elevations = np.zeros(channels)
    for r in np.flatnonzero(counts):
        elevations[r] = np.median(elevation[ring == r])
    fullest = ring == int(np.argmax(counts))
    azimuth = np.sort(np.arctan2(points[fullest, 1], points[fullest, 0]))
    gaps = np.diff(azimuth)
    gaps = gaps[gaps > 1e-6]
    if gaps.size == 0:
        return None
    columns = int(round(2 * math.pi / float(np.median(gaps))))
    if not 1 <= columns <= 65535:
        return None
    step = 2 * math.pi / columns
    offset = (azimuth + math.pi) / step
    azimuth0 = -math.pi + float(np.median(offset - np.rint(offset))) * step
    return BeamTable(elevations, columns, azimuth0)


def _columns(points: np.ndarray, table: BeamTable) -> np.ndarray:
    """Column index of each point (float32 azimuths: a column is 12 mrad at 512, and a point
    placed in the wrong one fails the 1 mm check)."""
    azimuth = np.arctan2(points[:, 1], points[:, 0])
    step = 2 * math.pi / table.columns
    return np.rint((azimuth - table.azimuth0_rad) / step).astype(np.int64) % table.columns


def _points(image: np.ndarray, table: BeamTable) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) float32 points and (N,) uint16 rings of the image's returns, row-major."""
    cell = np.flatnonzero(image)
    r = image.reshape(-1)[cell].astype(np.float32) / np.float32(MM_PER_M)
    rows = cell // table.columns
    return table.directions(cell) * r[:, None], rows.astype(np.uint16)


def _pack_image(image: np.ndarray) -> bytes:
    delta = np.diff(image, axis=1, prepend=np.zeros((image.shape[0], 1), np.uint16))
    planes = delta.astype("<u2").view(np.uint8).reshape(*image.shape, 2)
    return planes[..., 1].tobytes() + planes[..., 0].tobytes()


def _unpack_image(data: bytes, channels: int, columns: int) -> np.ndarray:
    planes = np.frombuffer(data, np.uint8).reshape(2, channels, columns)
    delta = (planes[0].astype(np.uint16) << 8) | planes[1]
    return np.cumsum(delta, axis=1, dtype=np.uint16)
