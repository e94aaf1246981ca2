"""Voxel-grid downsampling of planar points: one point per occupied cell, the one nearest the base
origin (PCL's VoxelGrid keeps the centroid instead).

Cells are squares of side ``leaf_m`` aligned to the base frame's origin. A centroid lies inside an
obstacle's outline wherever the outline bends within the cell: at a box's corner, averaging the
points of both faces moved the corner up to ~2 cm into the box, more than the local planner's
1-1.5 cm margins. The nearest point of a cell is a measured surface point and the one that bounds
the free space around the robot.
"""

from __future__ import annotations

import numpy as np


def voxel_downsample(points_xy_m: np.ndarray, *, leaf_m: float) -> np.ndarray:
    """float32 (M, 2) → float32 (V, 2): each occupied cell's point nearest the origin, ordered by
    cell key (deterministic; of equally near points, the first given)."""
    if points_xy_m.shape[0] == 0:
        return points_xy_m.astype(np.float32).reshape(0, 2)
    cells = np.floor(points_xy_m / leaf_m).astype(np.int64)
    keys = (cells[:, 0] << 32) + cells[:, 1]  # exact for |cell index| < 2**31
    distance2 = np.einsum("ij,ij->i", points_xy_m, points_xy_m)
    order = np.lexsort((distance2, keys))  # by cell, nearest first
    sorted_keys = keys[order]
    first = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    return points_xy_m[order[first]].astype(np.float32)
