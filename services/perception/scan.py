"""3D cloud → 2D laser scan: the closest surface of each angle bin (thesis §5.2.1, Fig. 5.5a).

Because every remaining height contributes, a table top seen only by the upper beams still
shortens the scan in its direction, unlike a planar 2D lidar.

The thesis (and pointcloud_to_laserscan) keeps the raw closest point of each bin. With range
noise σ that minimum is biased toward the robot: a bin holds tens of returns of the same wall
(one per ring), and the least of n noisy samples sits about 2σ short — 3 cm for the simulated
OS0's σ = 1.5 cm, enough to keep the footprint off the last row of cells along a wall. So, with
``surface_window_m > 0`` (our default), a bin reports the mean of its returns that lie within
that window behind its closest one: the closest surface, de-noised. A window of about 4σ takes
in nearly all of that surface's returns and none of whatever is further behind it (the wall
behind a table top is metres away, not centimetres); ``surface_window_m = 0`` is the thesis'
raw minimum.

Layout: bin i covers azimuths [−π + i·inc, −π + (i+1)·inc); its range is reported at the bin
centre, ``angle_min = −π + inc/2``. Empty bins are +inf (REP-117 "no return").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Scan:
    """Planar scan plus, per bin, the base-frame (x, y) of its surface point (NaN where empty)."""

    ranges_m: np.ndarray  # float32 (B,), +inf where empty
    winners_xy_m: np.ndarray  # float32 (B, 2), NaN where empty
    angle_min_rad: float
    angle_increment_rad: float


def points_to_scan(
    points_xy_m: np.ndarray, *, n_bins: int, surface_window_m: float = 0.0,
    inner_range_m: float = np.inf,
) -> Scan:
    """Closest surface per azimuth bin of float32 (N, 2) base-frame points (see the module doc).

    A bin whose closest return lies within ``inner_range_m`` averages only returns within it, so
    the bins inside an inner crop come out exactly as if the points beyond it had been cropped.
    """
    inc = 2.0 * np.pi / n_bins
    x, y = points_xy_m[:, 0], points_xy_m[:, 1]
    ranges = np.hypot(x, y)
    bins = ((np.arctan2(y, x) + np.float32(np.pi)) * np.float32(1.0 / inc)).astype(np.intp)
    np.clip(bins, 0, n_bins - 1, out=bins)
    scan_ranges = np.full(n_bins, np.inf, dtype=np.float32)
    np.minimum.at(scan_ranges, bins, ranges)
    winners = np.full((n_bins, 2), np.nan, dtype=np.float32)
    if surface_window_m > 0.0:
        closest = scan_ranges[bins]
        on_surface = ranges <= closest + np.float32(surface_window_m)
        if np.isfinite(inner_range_m):
            on_surface &= (ranges <= inner_range_m) | (closest > inner_range_m)
        b = bins[on_surface]
        n = np.bincount(b, minlength=n_bins)
        hit = n > 0
        count = n[hit]
        for values, out in ((ranges, scan_ranges), (x, winners[:, 0]), (y, winners[:, 1])):
            out[hit] = np.bincount(b, weights=values[on_surface], minlength=n_bins)[hit] / count
    else:
        is_winner = ranges == scan_ranges[bins]
        winners[bins[is_winner]] = points_xy_m[is_winner]
    return Scan(scan_ranges, winners, float(-np.pi + inc / 2.0), float(inc))
