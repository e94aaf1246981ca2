"""Pose estimate of a weighted particle set: weighted mean and 3×3 covariance of one cluster.

The cluster is every particle within ``cluster_radius_m`` of the heaviest one, so a multimodal
set (global localisation, a kidnapping) reports its strongest mode, not the meaningless average
of all modes (Nav2 AMCL reports its heaviest cluster for the same reason). Yaw is averaged on the
circle; the covariance uses yaw differences wrapped to (−π, π].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.localizer.amcl.pose2d import wrap_rad


@dataclass(frozen=True)
class Estimate:
    stamp: float
    x_m: float
    y_m: float
    yaw_rad: float
    covariance: np.ndarray  # float64 (3, 3) over (x, y, yaw)
    n_particles: int
    cluster_weight: float  # share of the total weight inside the reported cluster

    @property
    def pose(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.yaw_rad])


def weighted_estimate(
    particles: np.ndarray, weights: np.ndarray, *, cluster_radius_m: float, stamp: float
) -> Estimate:
    """Estimate of (P, 3) ``particles`` with normalised (P,) ``weights``."""
    best = particles[int(np.argmax(weights))]
    near = np.hypot(particles[:, 0] - best[0], particles[:, 1] - best[1]) <= cluster_radius_m
    p, w = particles[near], weights[near]
    share = float(w.sum())
    w = w / share
    yaw = float(np.arctan2(w @ np.sin(p[:, 2]), w @ np.cos(p[:, 2])))
    mean = np.array([w @ p[:, 0], w @ p[:, 1], yaw])
    diff = p - mean
    diff[:, 2] = wrap_rad(diff[:, 2])
    cov = (diff * w[:, None]).T @ diff
    return Estimate(stamp, float(mean[0]), float(mean[1]), yaw, cov, particles.shape[0], share)
