"""Low-variance (systematic) resampling: Thrun, Burgard, Fox, Probabilistic Robotics, Table 4.4.

One random offset r ∈ [0, 1/n) and n equally spaced pointers r + i/n over the cumulative weights:
O(n), and a particle of weight w is copied ⌊n·w⌋ or ⌈n·w⌉ times.
"""

from __future__ import annotations

import numpy as np


def low_variance_indices(weights: np.ndarray, n: int, *, rng: np.random.Generator) -> np.ndarray:
    """(n,) indices into ``weights`` (non-negative, not all zero), in increasing order."""
    cumulative = np.cumsum(weights, dtype=np.float64)
    cumulative /= cumulative[-1]
    pointers = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cumulative, pointers, side="right"), weights.size - 1)
