"""Uniform poses over a map's free cells, for global localisation and recovery injection."""

from __future__ import annotations

import numpy as np

from common.grid import OccupancyMap


class FreeSpaceSampler:
    """Draws (x_m, y_m, yaw_rad) uniformly over free cells (uniform within each cell)."""

    def __init__(self, occ_map: OccupancyMap) -> None:
        rows, cols = np.nonzero(occ_map.free)
        if rows.size == 0:
            raise ValueError(f"map {occ_map.name!r} has no free cell")
        self._rows, self._cols, self._spec = rows, cols, occ_map.spec
        self._free = occ_map.free

    def sample(self, n: int, *, rng: np.random.Generator) -> np.ndarray:
        pick = rng.integers(0, self._rows.size, n)
        jitter = rng.uniform(-0.5, 0.5, (2, n))
        x, y = self._spec.cell_to_world(self._rows[pick] + jitter[0], self._cols[pick] + jitter[1])
        yaw = rng.uniform(-np.pi, np.pi, n)
        return np.stack([x, y, yaw], axis=1)

    def around(self, pose: np.ndarray, n: int, *, std_xy_m: float, std_yaw_rad: float,
               rng: np.random.Generator) -> np.ndarray:
        """Up to ``n`` poses ~ N(pose, diag(std²)), those outside the free cells dropped."""
        draws = pose + rng.normal(0.0, 1.0, (n, 3)) * np.array([std_xy_m, std_xy_m, std_yaw_rad])
        row, col = self._spec.world_to_cell(draws[:, 0], draws[:, 1])
        r, c = np.floor(row + 0.5).astype(np.intp), np.floor(col + 0.5).astype(np.intp)
        inside = (r >= 0) & (r < self._spec.height) & (c >= 0) & (c < self._spec.width)
        keep = np.zeros(n, dtype=bool)
        keep[inside] = self._free[r[inside], c[inside]]
        draws[:, 2] = np.arctan2(np.sin(draws[:, 2]), np.cos(draws[:, 2]))
        return draws[keep]
