"""Voxel-grid downsampling of planar points, as PCL's VoxelGrid: one centroid per occupied cell.

Cells are squares of side ``leaf_m`` aligned to the base frame's origin.
"""

from __future__ import annotations

import numpy as np


def voxel_downsample(points_xy_m: np.ndarray, *, leaf_m: float) -> np.ndarray:
    """float32 (M, 2) → float32 (V, 2) centroids, ordered by cell key (deterministic)."""
    if points_xy_m.shape[0] == 0:
        return points_xy_m.astype(np.float32).reshape(0, 2)
    cells = np.floor(points_xy_m / leaf_m).astype(np.int64)
    keys = (cells[:, 0] << 32) + cells[:, 1]  # exact for |cell index| < 2**31
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    sums_x = np.bincount(inverse, weights=points_xy_m[:, 0], minlength=counts.size)
    sums_y = np.bincount(inverse, weights=points_xy_m[:, 1], minlength=counts.size)
    return np.stack([sums_x / counts, sums_y / counts], axis=1).astype(np.float32)
