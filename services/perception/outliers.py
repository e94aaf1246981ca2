"""Statistical outlier removal on planar points, as PCL's StatisticalOutlierRemoval.

Rusu et al., "Towards 3D point cloud based object maps for household environments" (RAS 2008):
for each point the mean distance to its k nearest neighbours is computed; points whose mean
distance exceeds (global mean + std_mul · global std-dev) of those means are outliers.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def statistical_inlier_mask(points_xy_m: np.ndarray, *, k: int, std_mul: float) -> np.ndarray:
    """True for inliers among float (M, 2) points. With ≤ k points nothing is judged: all True."""
    n_points = points_xy_m.shape[0]
    if n_points <= k:
        return np.ones(n_points, dtype=bool)
    dist_m, _ = cKDTree(points_xy_m).query(points_xy_m, k=k + 1)
    mean_dist_m = dist_m[:, 1:].mean(axis=1)  # column 0 is the point itself
    threshold_m = mean_dist_m.mean() + std_mul * mean_dist_m.std()
    return mean_dist_m <= threshold_m
