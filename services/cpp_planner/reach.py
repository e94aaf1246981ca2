"""Wall-reach excursions: let a rectangular robot cover the band a turning circle cannot.

Planners keep every pose where the robot can turn in place (free space eroded by the robot
radius, the circumscribed circle). A rectangle driving straight needs only its half-length ahead,
so at each turn of a plan the robot can first drive straight on until its footprint (grown by a
clearance) would touch an obstacle, then reverse back, and only then turn. Likewise after a turn
it can back up along its new heading before driving off. On a 6 m × 6 m room and a Panther-size
robot this moves the lane ends about 0.09 m closer to the walls; ideal-execution coverage of
indoor_square rises only from 0.957 to 0.959 (boustrophedon) and 0.974 to 0.978 (grid_tsp),
because turning in place already sweeps much of the band, while every excursion costs a short,
slow move next to a wall. So the executive asks for it only when ``wall_reach`` is set.

Pure; pixels in image convention; yaw is the map-frame heading (see ``common.grid``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReachConfig:
    half_length_px: float
    half_width_px: float
    clearance_px: float
    max_reach_px: float  # longest excursion considered
    min_gain_px: float  # shorter excursions are not worth the stop and reverse
    turn_threshold_rad: float = math.radians(45)


def add_wall_reach(poses: np.ndarray, free: np.ndarray, cfg: ReachConfig) -> np.ndarray:
    """Insert out-and-back excursions at the turns of ``poses`` ((N, 3) [row, col, yaw])."""
    if len(poses) < 2:
        return poses
    obstacles = np.argwhere(~free).astype(float)
    out: list[np.ndarray] = []
    out = [poses[0]]  # the start: the robot arrives from wherever it is
    for i in range(1, len(poses)):
        pose = poses[i]
        heading_in = _heading(poses[i - 1], pose)
        heading_out = _heading(pose, poses[i + 1]) if i + 1 < len(poses) else None
        if heading_in is None:
            continue  # a repeated point
        turns = heading_out is None or _angle(heading_in, heading_out) > cfg.turn_threshold_rad
        if not turns:
            out.append(_with_yaw(pose, heading_in))
            continue
        out.extend(_excursion(pose, heading_in, +1, obstacles, cfg))
        if heading_out is not None:
            out.extend(_excursion(pose, heading_out, -1, obstacles, cfg)[1:])
    return np.array(out)


def _excursion(pose: np.ndarray, yaw: float, sign: int, obstacles: np.ndarray,
               cfg: ReachConfig) -> list[np.ndarray]:
    """[pose, far, pose] with heading ``yaw``: go ``sign`` (±1 = ahead / behind) and return."""
    here = _with_yaw(pose, yaw)
    reach = _free_run(pose[:2], yaw, sign, obstacles, cfg)
    if reach is None or reach < cfg.min_gain_px:
        return [here]
    d_row, d_col = -math.sin(yaw) * sign, math.cos(yaw) * sign
    far = np.array([pose[0] + d_row * reach, pose[1] + d_col * reach, yaw])
    return [here, far, here.copy()]


def _free_run(rc: np.ndarray, yaw: float, sign: int, obstacles: np.ndarray,
              cfg: ReachConfig) -> float | None:
    """How far (px) the grown rectangle can slide from ``rc`` along ``sign``·heading before it
    meets an obstacle; None when no obstacle lies within ``max_reach_px`` (open space: the
    neighbouring lanes cover it, an excursion would gain nothing)."""
    c, s = math.cos(yaw), math.sin(yaw)
    # obstacle cells in the robot frame at rc: x forward, y left (rows grow downward: y = −d_row)
    d = obstacles - rc
    x = d[:, 1] * c - d[:, 0] * s
    y = -(d[:, 1] * s + d[:, 0] * c)
    half_w = cfg.half_width_px + cfg.clearance_px
    half_l = cfg.half_length_px + cfg.clearance_px
    in_lane = np.abs(y) <= half_w + 0.5
    ahead = sign * x[in_lane]
    ahead = ahead[ahead > -half_l]
    if ahead.size == 0:
        return None
    limit = ahead.min() - 0.5 - half_l
    if limit > cfg.max_reach_px:
        return None
    return float(max(0.0, math.floor(limit)))


def _heading(a: np.ndarray, b: np.ndarray) -> float | None:
    d_row, d_col = b[0] - a[0], b[1] - a[1]
    if abs(d_row) + abs(d_col) < 1e-9:
        return None
    return math.atan2(-d_row, d_col)


def _angle(a: float, b: float) -> float:
    return abs(math.atan2(math.sin(b - a), math.cos(b - a)))


def _with_yaw(pose: np.ndarray, yaw: float) -> np.ndarray:
    return np.array([pose[0], pose[1], yaw])
