"""Likelihood-field range-finder model (Thrun, Burgard, Fox, Probabilistic Robotics, Table 6.3).

Each beam end point, moved into the map by a particle's pose, scores
    p(z) = z_hit · exp(−d² / 2σ_hit²) + z_rand / z_max
where d is the distance from the end point to the nearest obstacle surface, capped at
``laser_likelihood_max_dist`` (as Nav2 AMCL). End points outside the map use the capped distance.

The distances come once from the map's Euclidean distance transforms (OpenCV, Felzenszwalb &
Huttenlocher's exact algorithm via DIST_MASK_PRECISE), and are *signed*, measured to the cell
edges: + (distance to the nearest occupied cell − half a cell) in free cells, − (distance to the
nearest free cell − half a cell) inside obstacles, so the field crosses zero on the obstacle's
surface, and is looked up at the end point's cell. Nav2 uses the unsigned distance to the nearest
occupied cell *centre*: 0 inside a wall but one cell just outside it, which rewards pulling the
end points into the walls — a bias of 2–5 cm at 5 cm cells (measured in the simulator), a whole
error budget here. The signed field is ±half a cell on either side of a surface: no bias.

Combination over beams: ``product`` sums log p (the textbook likelihood); ``cube_sum`` is Nav2
AMCL's ad-hoc 1 + Σ p³, flatter and more forgiving of unmodelled obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.grid import GridSpec, OccupancyMap


@dataclass(frozen=True)
class LikelihoodField:
    spec: GridSpec
    distance_padded_m: np.ndarray  # float32 (H + 2, W + 2) signed; border holds the capped value
    log_pz_padded: np.ndarray  # float32, same grid: log p(z) of an end point in that cell
    pz_padded: np.ndarray

    @classmethod
    def from_map(
        cls,
        occ_map: OccupancyMap,
        *,
        z_hit: float,
        z_rand: float,
        sigma_hit_m: float,
        max_dist_m: float,
        range_max_m: float,
    ) -> LikelihoodField:
        distance_m = obstacle_distance_m(occ_map, max_dist_m=max_dist_m)
        padded = np.pad(distance_m, 1, constant_values=max_dist_m)
        pz = z_hit * np.exp(-(padded**2) / (2.0 * sigma_hit_m**2)) + z_rand / range_max_m
        return cls(occ_map.spec, padded, np.log(pz).astype(np.float32), pz.astype(np.float32))

    def log_weights(self, particles: np.ndarray, points_base_m: np.ndarray, *, combination: str):
        """float64 (P,) log-likelihood of (K, 2) base-frame end points for (P, 3) particles."""
        flat = self._flat_indices(particles, points_base_m)
        if combination == "product":
            return self.log_pz_padded.ravel()[flat].sum(axis=1, dtype=np.float64)
        pz = self.pz_padded.ravel()[flat].astype(np.float64)
        return np.log1p((pz**3).sum(axis=1))

    def distance_at(self, particles: np.ndarray, points_base_m: np.ndarray) -> np.ndarray:
        """float32 (P, K) signed obstacle distance of each end point's cell."""
        return self.distance_padded_m.ravel()[self._flat_indices(particles, points_base_m)]

    def _flat_indices(self, particles: np.ndarray, points_base_m: np.ndarray) -> np.ndarray:
        """(P, K) indices into the padded tables of each end point's cell."""
        c = np.cos(particles[:, 2])[:, None]
        s = np.sin(particles[:, 2])[:, None]
        bx, by = points_base_m[None, :, 0], points_base_m[None, :, 1]
        x = particles[:, 0:1] + c * bx - s * by
        y = particles[:, 1:2] + s * bx + c * by
        row, col = self.spec.world_to_cell(x, y)
        r = np.clip(np.floor(row + 1.5), 0, self.spec.height + 1).astype(np.intp)
        q = np.clip(np.floor(col + 1.5), 0, self.spec.width + 1).astype(np.intp)
        return r * (self.spec.width + 2) + q


def obstacle_distance_m(occ_map: OccupancyMap, *, max_dist_m: float) -> np.ndarray:
    """float32 (H, W) signed distance of each cell centre to the nearest obstacle surface
    (cell edge), positive in free space, negative inside obstacles, capped at ±max_dist_m."""
    occupied = occ_map.occupied
    half_cell_m = occ_map.spec.resolution_m / 2.0
    if not occupied.any():
        return np.full(occupied.shape, max_dist_m, np.float32)
    outside = _edt_m(~occupied, occ_map.spec.resolution_m) - half_cell_m
    inside = _edt_m(occupied, occ_map.spec.resolution_m) - half_cell_m if not occupied.all() \
        else np.full(occupied.shape, max_dist_m, np.float32)
    signed = np.where(occupied, -inside, outside)
    return np.clip(signed, -max_dist_m, max_dist_m).astype(np.float32)


def _edt_m(mask: np.ndarray, resolution_m: float) -> np.ndarray:
    """Distance [m] from each cell of ``mask`` to the nearest cell outside it (0 outside)."""
    dist_px = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist_px * resolution_m
