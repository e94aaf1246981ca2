"""Synthetic 2D lidar returns on an occupancy grid, for the costmap's tests and bench.

Each of ``n_beams`` evenly spaced beams marches from the sensor in steps of a quarter cell and
returns the first occupied cell's centre-line point; a beam that meets nothing within
``max_range_m`` is a no-return. Map-frame metres throughout.
"""

from __future__ import annotations

import numpy as np

from common.grid import GridSpec


def lidar_returns(occupied: np.ndarray, spec: GridSpec, origin_xy_m: tuple[float, float], *,
                  n_beams: int = 720, max_range_m: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """(hits (N, 2), no-return endpoints at max range (M, 2)) of a 360° scan from the origin."""
    angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
    steps = np.arange(1, int(4 * max_range_m / spec.resolution_m) + 1) * (spec.resolution_m / 4)
    x = origin_xy_m[0] + np.cos(angles)[:, None] * steps[None, :]
    y = origin_xy_m[1] + np.sin(angles)[:, None] * steps[None, :]
    rows, cols = spec.world_to_cell(x, y)
    rows, cols = np.rint(rows).astype(np.intp), np.rint(cols).astype(np.intp)
    inside = (rows >= 0) & (rows < spec.height) & (cols >= 0) & (cols < spec.width)
    hit = np.zeros(x.shape, bool)
    hit[inside] = occupied[rows[inside], cols[inside]]
    any_hit = hit.any(axis=1)
    first = hit.argmax(axis=1)
    beams = np.arange(n_beams)
    hits = np.stack([x[beams, first], y[beams, first]], axis=1)[any_hit]
    far = np.stack([origin_xy_m[0] + max_range_m * np.cos(angles),
                    origin_xy_m[1] + max_range_m * np.sin(angles)], axis=1)[~any_hit]
    return hits, far
