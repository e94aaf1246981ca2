"""Collision monitor for the last step before ``cmd_vel``: slow a command down so it cannot collide.

Behaviour of Nav2's collision monitor in "approach" mode (``nav2_collision_monitor``, action type
``approach``): the command is simulated ahead for ``time_before_collision_s``; when the rectangle
would reach an obstacle at time t_c, both v and ω are scaled by t_c / time_before_collision_s so
that the robot, following the same arc more slowly, would only reach it after that time. When the
contact is closer than ``stop_below_s`` the command becomes zero (no endless creeping).

Obstacles are float32 (M, 2) points in the robot base frame. A robot that already is closer than
the margin may still move as long as it does not get closer (``footprint.clearance_threshold_m``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.local_planner.footprint import (
    Footprint,
    beyond_reach_ignored,
    clearance_threshold_m,
    pose_clearances_m,
)
from services.local_planner.motion import Command, InvalidInputError, arc_poses


@dataclass(frozen=True)
class SafetyConfig:
    """Collision-monitor parameters; the defaults are the only defaults."""

    footprint: Footprint = Footprint()
    time_before_collision_s: float = 1.0
    sim_dt_s: float = 0.02
    margin_m: float = 0.01
    tolerance_m: float = 0.005
    stop_below_s: float = 0.1  # contact sooner than this: stop instead of creeping closer


@dataclass(frozen=True)
class SafetyResult:
    """The command to send, the factor applied and the predicted time to contact (None: free)."""

    command: Command
    scale: float
    time_to_collision_s: float | None


def limit_command(
    command: Command, obstacles_base: np.ndarray, *, cfg: SafetyConfig,
    stop_within_m: float | None = None,
) -> SafetyResult:
    """Scale ``command`` so that it does not collide within ``cfg.time_before_collision_s``;
    ``stop_within_m``: the robot stops within this distance along its motion (a route's stop,
    driven at a speed it can stop from there), so contacts beyond it do not count."""
    points = np.asarray(obstacles_base, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InvalidInputError(f"obstacles must be (M, 2), got shape {points.shape}")
    points = points[np.isfinite(points).all(axis=1)]
    if command.v_mps == 0.0 and command.w_radps == 0.0:
        return SafetyResult(command, 1.0, None)
    contact_s = time_to_collision_s(command, points, cfg=cfg, stop_within_m=stop_within_m)
    if contact_s is None:
        return SafetyResult(command, 1.0, None)
    scale = contact_s / cfg.time_before_collision_s if contact_s > cfg.stop_below_s else 0.0
    scaled = Command(command.v_mps * scale, command.w_radps * scale, command.reason)
    return SafetyResult(scaled, scale, contact_s)


def time_to_collision_s(command: Command, points: np.ndarray, *, cfg: SafetyConfig,
                        stop_within_m: float | None = None) -> float | None:
    """First simulated time at which the rectangle comes closer than allowed; None if never
    (poses beyond ``stop_within_m`` along the motion are not checked)."""
    steps = max(1, round(cfg.time_before_collision_s / cfg.sim_dt_s))
    times_s = cfg.sim_dt_s * np.arange(0, steps + 1)
    poses = arc_poses(np.asarray(command.v_mps), np.asarray(command.w_radps), times_s)
    cap_m = cfg.margin_m + 1.0
    clearances = pose_clearances_m(points, poses, footprint=cfg.footprint, cap_m=cap_m)
    if stop_within_m is not None:
        clearances = beyond_reach_ignored(clearances, poses, reach_m=stop_within_m, cap_m=cap_m)
    threshold_m = clearance_threshold_m(
        float(clearances[0]), margin_m=cfg.margin_m, tolerance_m=cfg.tolerance_m
    )
    colliding = np.flatnonzero(clearances[1:] < threshold_m)
    if len(colliding) == 0:
        return None
    return float(times_s[1 + colliding[0]])
