"""Localisation accuracy against ground truth, for the demo and the localizer benchmark.

Each localizer pose is compared with the ground-truth sample nearest in stamp (poses with no
ground truth within ``max_dt_s`` are not scored). Odometry is scored the same way after aligning
the odom frame to ground truth at the first odometry sample: that is the odometry-only drift a
localizer has to remove. Time comes only from message stamps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common import messages as m

LOST_M = 0.5  # a pose further than this from the truth counts as lost


@dataclass
class LocalizationErrors:
    """Feed ``add_truth`` / ``add_pose`` / ``add_odom`` in any order; read ``summary()``."""

    max_dt_s: float = 0.05
    _truth: list[tuple[float, float, float, float]] = field(default_factory=list)
    _poses: list[tuple[float, float, float, float]] = field(default_factory=list)
    _odom: list[tuple[float, float, float, float]] = field(default_factory=list)
    invalid_poses: int = 0

    def add_truth(self, gt: m.GroundTruth) -> None:
        self._truth.append((gt.stamp, gt.x_m, gt.y_m, gt.yaw_rad))

    def add_pose(self, pose: m.PoseEstimate) -> None:
        if not pose.valid:
            self.invalid_poses += 1
            return
        self._poses.append((pose.stamp, pose.x_m, pose.y_m, pose.yaw_rad))

    def add_odom(self, odom: m.Odometry) -> None:
        self._odom.append((odom.stamp, odom.x_m, odom.y_m, odom.yaw_rad))

    def pose_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """(position error [m], |yaw error| [rad]) of every scored localizer pose."""
        return _errors(np.array(self._poses).reshape(-1, 4), self._truth_array(), self.max_dt_s)

    def odom_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """The same for odometry aligned to ground truth at its first scored sample."""
        odom, truth = np.array(self._odom).reshape(-1, 4), self._truth_array()
        if odom.shape[0] == 0 or truth.shape[0] == 0:
            return np.zeros(0), np.zeros(0)
        matched = _nearest(truth, odom[:, 0], self.max_dt_s)
        ok = np.flatnonzero(matched >= 0)
        if ok.size == 0:
            return np.zeros(0), np.zeros(0)
        first = ok[0]
        aligned = _align(odom[:, 1:], origin_odom=odom[first, 1:],
                         origin_map=truth[matched[first], 1:])
        return _errors(np.column_stack([odom[:, 0], aligned]), truth, self.max_dt_s)

    def summary(self) -> dict[str, float | int | None]:
        """mean / p95 / max position error, mean yaw error, lost share; and odometry drift."""
        pos, yaw = self.pose_errors()
        odom_pos, odom_yaw = self.odom_errors()
        return {
            "loc_err_mean_m": _round(pos.mean() if pos.size else math.nan),
            "loc_err_p95_m": _round(np.percentile(pos, 95) if pos.size else math.nan),
            "loc_err_max_m": _round(pos.max() if pos.size else math.nan),
            "loc_yaw_err_mean_deg": _round(math.degrees(yaw.mean()) if yaw.size else math.nan, 3),
            "loc_lost_fraction": _round((pos > LOST_M).mean() if pos.size else math.nan),
            "loc_poses_scored": int(pos.size),
            "loc_poses_invalid": self.invalid_poses,
            "odom_err_mean_m": _round(odom_pos.mean() if odom_pos.size else math.nan),
            "odom_err_max_m": _round(odom_pos.max() if odom_pos.size else math.nan),
            "odom_yaw_err_mean_deg": _round(
                math.degrees(odom_yaw.mean()) if odom_yaw.size else math.nan, 3),
        }

    def _truth_array(self) -> np.ndarray:
        truth = np.array(self._truth).reshape(-1, 4)
        return truth[np.argsort(truth[:, 0], kind="stable")]


def _errors(est: np.ndarray, truth: np.ndarray, max_dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """est, truth: (N, 4) rows of (stamp, x, y, yaw), truth sorted by stamp."""
    if est.shape[0] == 0 or truth.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    idx = _nearest(truth, est[:, 0], max_dt_s)
    ok = idx >= 0
    ref, est = truth[idx[ok]], est[ok]
    pos = np.hypot(est[:, 1] - ref[:, 1], est[:, 2] - ref[:, 2])
    yaw = np.abs((est[:, 3] - ref[:, 3] + math.pi) % (2 * math.pi) - math.pi)
    return pos, yaw


def _nearest(truth: np.ndarray, stamps: np.ndarray, max_dt_s: float) -> np.ndarray:
    """Index of the truth row nearest in stamp to each stamp, −1 when none is within max_dt_s."""
    t = truth[:, 0]
    hi = np.clip(np.searchsorted(t, stamps), 1, max(1, t.size - 1))
    lo = hi - 1
    if t.size == 1:
        lo = hi = np.zeros_like(hi)
    pick = np.where(np.abs(t[hi] - stamps) < np.abs(t[lo] - stamps), hi, lo)
    return np.where(np.abs(t[pick] - stamps) <= max_dt_s, pick, -1)


def _align(odom_xyyaw: np.ndarray, *, origin_odom: np.ndarray,
           origin_map: np.ndarray) -> np.ndarray:
    """Odometry poses moved into the map frame so that origin_odom lands on origin_map."""
    dyaw = origin_map[2] - origin_odom[2]
    c, s = math.cos(dyaw), math.sin(dyaw)
    dx, dy = odom_xyyaw[:, 0] - origin_odom[0], odom_xyyaw[:, 1] - origin_odom[1]
    return np.column_stack([origin_map[0] + c * dx - s * dy, origin_map[1] + s * dx + c * dy,
                            odom_xyyaw[:, 2] + dyaw])


def _round(value: float, digits: int = 4) -> float | None:
    return None if not math.isfinite(value) else round(float(value), digits)
