"""A short, time-ordered history of odometry poses, to read the odometry at a scan's stamp.

``pose_at(stamp)`` interpolates linearly between the two samples around the stamp (yaw along the
shorter arc); outside the history it takes the nearest sample if it is within ``max_gap_s``.
Stamps are sim seconds; a sample that does not move forward in time is rejected, unless it is the
``REWIND_AFTER``-th of a run of such samples that move forward among themselves: then the history
restarts from that run. So one sample stamped in the future (inside the time-sanity margin) holds
the history for half a second of odometry, not until sim time passes its stamp.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from services.localizer.amcl import OdometryInputError, StampError
from services.localizer.amcl.pose2d import wrap_rad

REWIND_AFTER = 25  # consecutive refused samples, in order among themselves: 0.5 s at 50 Hz


class OdomHistory:
    """Odometry poses (x, y, yaw in the odom frame) of the last ``span_s`` sim seconds."""

    def __init__(self, *, span_s: float, max_gap_s: float) -> None:
        self._span_s, self._max_gap_s = span_s, max_gap_s
        self._stamps: list[float] = []
        self._poses: list[np.ndarray] = []
        self._refused: list[tuple[float, np.ndarray]] = []  # the current run of refused samples

    @property
    def latest_stamp(self) -> float:
        return self._stamps[-1] if self._stamps else -math.inf

    @property
    def latest(self) -> tuple[float, np.ndarray] | None:
        """(stamp, pose) of the newest sample."""
        return (self._stamps[-1], self._poses[-1].copy()) if self._stamps else None

    def add(self, stamp: float, pose: tuple[float, float, float]) -> None:
        """Append one sample; StampError if it does not follow the latest one in time."""
        arr = np.asarray(pose, dtype=np.float64)
        if arr.shape != (3,) or not np.isfinite(arr).all():
            raise OdometryInputError(f"odometry pose must be 3 finite numbers, got {pose!r}")
        if not math.isfinite(stamp):
            raise StampError(f"odometry stamp {stamp} is not finite")
        if stamp <= self.latest_stamp and not self._rewinds(stamp, arr):
            raise StampError(f"odometry stamp {stamp:.3f} does not follow {self.latest_stamp:.3f}")
        self._refused.clear()
        self._stamps.append(stamp)
        self._poses.append(arr)
        keep_from = bisect.bisect_left(self._stamps, stamp - self._span_s)
        if keep_from:
            del self._stamps[:keep_from], self._poses[:keep_from]

    def _rewinds(self, stamp: float, pose: np.ndarray) -> bool:
        """Count a refused sample; True (history restarted from the run) once ``REWIND_AFTER``
        of them follow one another."""
        if self._refused and stamp <= self._refused[-1][0]:
            self._refused.clear()
        self._refused.append((stamp, pose))
        if len(self._refused) < REWIND_AFTER:
            return False
        run = self._refused[:-1]
        self._stamps, self._poses = [t for t, _ in run], [p for _, p in run]
        return True

    def pose_at(self, stamp: float) -> np.ndarray:
        """Odometry pose at ``stamp``; StampError when no sample is within ``max_gap_s``."""
        i = bisect.bisect_left(self._stamps, stamp)
        if 0 < i < len(self._stamps):
            t0, t1 = self._stamps[i - 1], self._stamps[i]
            if t1 - t0 <= 2 * self._max_gap_s:
                return _interpolate(self._poses[i - 1], self._poses[i], (stamp - t0) / (t1 - t0))
        near = [j for j in (i - 1, i) if 0 <= j < len(self._stamps)]
        if near:
            j = min(near, key=lambda k: abs(self._stamps[k] - stamp))
            if abs(self._stamps[j] - stamp) <= self._max_gap_s:
                return self._poses[j].copy()
        raise StampError(f"no odometry within {self._max_gap_s:.2f} s of stamp {stamp:.3f}")


def _interpolate(a: np.ndarray, b: np.ndarray, frac: float) -> np.ndarray:
    yaw = a[2] + frac * float(wrap_rad(b[2] - a[2]))
    return np.array([a[0] + frac * (b[0] - a[0]), a[1] + frac * (b[1] - a[1]),
                     float(wrap_rad(yaw))])
