"""Planner I/O types and the unicycle motion model shared by the local-planner cores.

A skid-steer base is modelled as a unicycle (v, ω): it can turn on the spot. Every core works in
the ROBOT BASE frame at the current pose (x forward, y left, yaw 0 = forward), where the obstacle
cloud already lives; the goal and the previous waypoint are transformed into it once per cycle
with ``to_base_frame``.

Array layouts: a pose array has a last axis of 3 = (x_m, y_m, yaw_rad); obstacle clouds are
float32 (M, 2) = (x_m, y_m) in the base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np


class InvalidInputError(ValueError):
    """A pose, goal or obstacle cloud handed to a planner core cannot be used (NaN, bad shape)."""


class Reason(str, Enum):
    """Why a core produced the command it did (goes into logs and the goal status)."""

    TRACKING = "tracking"
    GOAL_REACHED = "goal_reached"
    YAW_BLOCKED = "goal_reached_in_position_rotation_blocked"
    ROTATE_TO_GOAL_YAW = "rotate_to_goal_yaw"
    ROTATE_TO_HEADING = "rotate_to_heading"
    REVERSE_TO_GOAL = "reverse_to_goal"
    FOLLOW_LINE = "follow_line"
    BACK_OFF_TO_TURN = "back_off_to_turn"
    BLOCKED = "blocked_no_collision_free_motion"
    RECOVERY_ROTATE = "recovery_rotate"
    RECOVERY_BACKUP = "recovery_backup"
    RECOVERY_WAIT = "recovery_wait"


ON_ARC_MIN_V_MPS = 0.1  # on a route's arc: moving on at least this, not starting from a stop


@dataclass(frozen=True)
class Kinematics:
    """Velocity and acceleration limits of the base and the control period (Panther class)."""

    max_v_mps: float = 1.0
    max_reverse_v_mps: float = 0.3
    max_w_radps: float = 1.5
    accel_mps2: float = 1.0
    accel_w_radps2: float = 2.0
    control_period_s: float = 0.05


@dataclass(frozen=True)
class RobotState:
    """Robot pose in the map frame and its current (measured) velocity."""

    x_m: float
    y_m: float
    yaw_rad: float
    v_mps: float = 0.0
    w_radps: float = 0.0


@dataclass(frozen=True)
class GoalPose:
    """A goal pose in the map frame; ``yaw_rad=None`` means position only.

    ``reverse`` asks to drive there backwards keeping the heading (a lane-end excursion toward a
    wall); the forward-only planner ignores it. ``pass_through``: the path runs straight on, so
    the goal is crossed at the planners' pass-through speed instead of the arrival speed.
    ``straight``: the segment from the previous waypoint runs beside a wall with no room to
    steer around (a wall lane); the DWA tracks that line instead of sampling arcs.
    ``speed_mps``: the speed to drive at, set by continuous execution (a carrot on the route,
    at the route's regulated speed); None: the planner's own approach speed to this goal.
    ``stop_within_m``: the robot stops within this distance (a route's stop, approached at a
    speed it can stop from): collision checks ignore what lies beyond it; None: check it all.
    """

    x_m: float
    y_m: float
    xy_tolerance_m: float
    yaw_rad: float | None = None
    yaw_tolerance_rad: float = 0.25
    reverse: bool = False
    pass_through: bool = False
    straight: bool = False  # track the line from the previous waypoint (wall lanes)
    speed_mps: float | None = None
    stop_within_m: float | None = None


@dataclass(frozen=True)
class Command:
    """A velocity command for ``cmd_vel`` and why it was chosen."""

    v_mps: float
    w_radps: float
    reason: Reason


def wrap_angle_rad(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (or array of angles) into [-π, π)."""
    return (np.asarray(angle_rad) + math.pi) % (2.0 * math.pi) - math.pi


def to_base_frame(state: RobotState, x_m: float, y_m: float) -> tuple[float, float]:
    """Map-frame point → the robot base frame at ``state``."""
    dx, dy = x_m - state.x_m, y_m - state.y_m
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    return c * dx + s * dy, -s * dx + c * dy


def goal_reached(state: RobotState, goal: GoalPose) -> bool:
    """Position within tolerance and, when a yaw is requested, yaw within tolerance."""
    if math.hypot(goal.x_m - state.x_m, goal.y_m - state.y_m) > goal.xy_tolerance_m:
        return False
    if goal.yaw_rad is None:
        return True
    return abs(float(wrap_angle_rad(goal.yaw_rad - state.yaw_rad))) <= goal.yaw_tolerance_rad


def arc_poses(v_mps: np.ndarray, w_radps: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Poses (..., S, 3) reached from the origin at constant (v, ω) after each of ``times_s``.

    Closed form of the unicycle: x = v·sin(ωt)/ω, y = v·(1 − cos ωt)/ω, written with ``np.sinc``
    so that ω → 0 (straight lines) needs no special case.
    """
    v = np.asarray(v_mps, dtype=np.float64)[..., None]
    w = np.asarray(w_radps, dtype=np.float64)[..., None]
    t = np.asarray(times_s, dtype=np.float64)
    angle = w * t
    x = v * t * np.sinc(angle / math.pi)
    y = v * w * t * t * 0.5 * np.sinc(angle / (2.0 * math.pi)) ** 2
    return np.stack(np.broadcast_arrays(x, y, angle), axis=-1)


def ramped_poses(
    v_mps: float,
    w_radps: float,
    v_target_mps: np.ndarray,
    w_target_radps: np.ndarray,
    *,
    dt_s: float,
    steps: int,
    kin: Kinematics,
) -> np.ndarray:
    """Poses (S, steps, 3) after each of ``steps`` periods of ``dt_s``, ramping from the current
    (v, ω) toward each target at the acceleration limits and holding it once reached.

    The velocity is piecewise linear; each period is integrated with its mid-period velocity and
    heading (second order, exact for straight lines and in-place turns).
    """
    t = dt_s * np.arange(0, steps + 1, dtype=np.float64)
    v_target = np.asarray(v_target_mps, dtype=np.float64)[:, None]
    w_target = np.asarray(w_target_radps, dtype=np.float64)[:, None]
    v = v_mps + np.clip(v_target - v_mps, -kin.accel_mps2 * t, kin.accel_mps2 * t)
    w = w_radps + np.clip(w_target - w_radps, -kin.accel_w_radps2 * t, kin.accel_w_radps2 * t)
    v_mid, w_mid = 0.5 * (v[:, 1:] + v[:, :-1]), 0.5 * (w[:, 1:] + w[:, :-1])
    yaw = np.concatenate([np.zeros((len(v), 1)), np.cumsum(w_mid * dt_s, axis=1)], axis=1)
    yaw_mid = 0.5 * (yaw[:, 1:] + yaw[:, :-1])
    x = np.cumsum(v_mid * dt_s * np.cos(yaw_mid), axis=1)
    y = np.cumsum(v_mid * dt_s * np.sin(yaw_mid), axis=1)
    return np.stack([x, y, yaw[:, 1:]], axis=-1)


def step_toward(current: float, target: float, max_step: float) -> float:
    """Move ``current`` toward ``target`` by at most ``max_step`` (an acceleration limit)."""
    return current + max(-max_step, min(max_step, target - current))


def limited_command(
    state: RobotState, v_mps: float, w_radps: float, *, reason: Reason, kin: Kinematics
) -> Command:
    """A command toward (v, ω) that respects the velocity and acceleration limits."""
    v_target = max(-kin.max_reverse_v_mps, min(kin.max_v_mps, v_mps))
    w_target = max(-kin.max_w_radps, min(kin.max_w_radps, w_radps))
    v = step_toward(state.v_mps, v_target, kin.accel_mps2 * kin.control_period_s)
    w = step_toward(state.w_radps, w_target, kin.accel_w_radps2 * kin.control_period_s)
    return Command(v, w, reason)


def rotation_rate_radps(
    error_rad: float, *, kin: Kinematics, max_w_radps: float, decel_radps2: float | None = None
) -> float:
    """In-place turn rate that can still stop at the target: ω = sign·min(ω_max, √(2·α·|e|)).

    α is ``decel_radps2`` when given (below the limit, to absorb the command-to-motion lag),
    else the angular acceleration limit.
    """
    alpha = kin.accel_w_radps2 if decel_radps2 is None else decel_radps2
    magnitude = min(max_w_radps, kin.max_w_radps, math.sqrt(2.0 * alpha * abs(error_rad)))
    return math.copysign(magnitude, error_rad)


def validate_inputs(state: RobotState, goal: GoalPose, obstacles_base: np.ndarray) -> np.ndarray:
    """The finite float32 (M, 2) cloud; ``InvalidInputError`` on NaN poses/goals or a bad shape."""
    values = (
        state.x_m,
        state.y_m,
        state.yaw_rad,
        state.v_mps,
        state.w_radps,
        goal.x_m,
        goal.y_m,
        goal.xy_tolerance_m,
    )
    if not all(math.isfinite(v) for v in values):
        raise InvalidInputError(f"non-finite state or goal: {state}, {goal}")
    if goal.yaw_rad is not None and not math.isfinite(goal.yaw_rad):
        raise InvalidInputError(f"non-finite goal yaw: {goal}")
    points = np.asarray(obstacles_base, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InvalidInputError(f"obstacles must be (M, 2), got shape {points.shape}")
    return points[np.isfinite(points).all(axis=1)]
