"""KLD-sampling: how many particles the posterior needs (Fox, "Adapting the sample size in
particle filters through KLD-sampling", IJRR 2003).

With k occupied histogram bins, n ≥ (k−1)/(2ε) · (1 − 2/(9(k−1)) + √(2/(9(k−1))) · z)³ samples
keep the K-L divergence between sample-based and true posterior below ε with probability
given by the normal quantile z. Samples are judged in their draw order: the count is the first
prefix that satisfies the bound for the bins it has reached (never below ``n_min``).
As Nav2 AMCL, ``z`` is taken as given (its pf_z = 0.99 is used as the quantile value).
A single occupied bin gives ``n_min``.
"""

from __future__ import annotations

import numpy as np

from services.localizer.amcl.pose2d import wrap_rad


def kld_sample_count(
    particles: np.ndarray,
    *,
    bin_xy_m: float,
    bin_yaw_rad: float,
    err: float,
    z: float,
    n_min: int,
) -> int:
    """Length of the shortest prefix of (N, 3) ``particles`` that KLD-sampling would draw."""
    n = particles.shape[0]
    ix = np.floor(particles[:, 0] / bin_xy_m).astype(np.int64)
    iy = np.floor(particles[:, 1] / bin_xy_m).astype(np.int64)
    iyaw = np.floor((wrap_rad(particles[:, 2]) + np.pi) / bin_yaw_rad).astype(np.int64)
    keys = (ix << 42) + (iy << 21) + iyaw  # |bin index| < 2**20: a 500 km map at 0.5 m
    _, first = np.unique(keys, return_index=True)
    is_new_bin = np.zeros(n, dtype=bool)
    is_new_bin[first] = True
    bins_so_far = np.cumsum(is_new_bin)
    needed = kld_bound(bins_so_far, err=err, z=z, n_min=n_min)
    enough = np.flatnonzero(np.arange(1, n + 1) >= needed)
    return int(enough[0] + 1) if enough.size else n


def kld_bound(k: np.ndarray, *, err: float, z: float, n_min: int) -> np.ndarray:
    """Fox's sample bound for k occupied bins, element-wise, at least ``n_min``."""
    km1 = np.maximum(np.asarray(k, dtype=np.float64) - 1.0, 1.0)
    b = 2.0 / (9.0 * km1)
    bound = np.ceil(km1 / (2.0 * err) * (1.0 - b + np.sqrt(b) * z) ** 3)
    return np.where(np.asarray(k) <= 1, n_min, np.maximum(bound, n_min))
