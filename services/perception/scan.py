"""3D cloud → 2D laser scan: the closest point of each angle bin (thesis §5.2.1, Fig. 5.5a).

Because every remaining height contributes, a table top seen only by the upper beams still
shortens the scan in its direction, unlike a planar 2D lidar.

Layout: bin i covers azimuths [−π + i·inc, −π + (i+1)·inc); its range is reported at the bin
centre, ``angle_min = −π + inc/2``. Empty bins are +inf (REP-117 "no return").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Scan:
    """Planar scan plus, per bin, the exact base-frame (x, y) of the point that won it."""

    ranges_m: np.ndarray  # float32 (B,), +inf where empty
    winners_xy_m: np.ndarray  # float32 (B, 2), NaN where empty
    angle_min_rad: float
    angle_increment_rad: float


def points_to_scan(points_xy_m: np.ndarray, *, n_bins: int) -> Scan:
    """Closest point per azimuth bin of float32 (N, 2) base-frame points."""
    inc = 2.0 * np.pi / n_bins
    x, y = points_xy_m[:, 0], points_xy_m[:, 1]
    ranges = np.hypot(x, y)
    bins = ((np.arctan2(y, x) + np.float32(np.pi)) * np.float32(1.0 / inc)).astype(np.intp)
    np.clip(bins, 0, n_bins - 1, out=bins)
    scan_ranges = np.full(n_bins, np.inf, dtype=np.float32)
    np.minimum.at(scan_ranges, bins, ranges)
    winners = np.full((n_bins, 2), np.nan, dtype=np.float32)
    is_winner = ranges == scan_ranges[bins]
    winners[bins[is_winner]] = points_xy_m[is_winner]
    return Scan(scan_ranges, winners, float(-np.pi + inc / 2.0), float(inc))
