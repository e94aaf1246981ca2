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

    def sample(self, n: int, *, rng: np.random.Generator) -> np.ndarray:
        pick = rng.integers(0, self._rows.size, n)
        jitter = rng.uniform(-0.5, 0.5, (2, n))
        x, y = self._spec.cell_to_world(self._rows[pick] + jitter[0], self._cols[pick] + jitter[1])
        yaw = rng.uniform(-np.pi, np.pi, n)
        return np.stack([x, y, yaw], axis=1)
