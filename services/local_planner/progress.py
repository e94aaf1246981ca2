"""Progress checking and the recovery sequence that follows a lack of progress, in sim seconds.

Progress checker: Nav2 ``nav2_controller::SimpleProgressChecker`` semantics (required movement
0.5 m within 10 s): a baseline pose and stamp are kept; moving more than the radius from the
baseline resets both; staying within it for longer than the allowance means "stuck". Because
"no movement" is only a proxy for "no progress", getting closer to the goal counts too: a
decrease of the distance to the goal by ``goal_progress_fraction`` of the baseline distance (at
most the required movement) also resets the baseline, so a 0.1 m goal approached slowly, or a
careful last half metre along a wall, is not aborted.

Recovery: a round robin over Nav2's behaviours (``nav2_behaviors`` Spin 1.57 rad, BackUp 0.30 m
at 0.15 m/s, Wait) — each time the checker reports "stuck" the next behaviour runs, then the
planner gets another progress window; when the checker fires with no behaviour left, the goal is
given up with a reason. In-place spins and back-ups are only run where the rectangle is free.

Everything is stepped with the stamps and poses the caller hands in; no wall clock is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from services.local_planner.footprint import (
    Footprint,
    motion_is_free,
    pose_clearances_m,
    rotation_is_free,
)
from services.local_planner.motion import (
    Command,
    Kinematics,
    Reason,
    RobotState,
    limited_command,
    rotation_rate_radps,
    wrap_angle_rad,
)


@dataclass(frozen=True)
class ProgressConfig:
    """Progress-checker and recovery parameters; the defaults are the only defaults."""

    kinematics: Kinematics = Kinematics()
    footprint: Footprint = Footprint()
    required_movement_m: float = 0.5
    movement_time_allowance_s: float = 10.0
    goal_progress_fraction: float = 0.5  # of the baseline distance to the goal
    spin_rad: float = 1.57
    spin_w_radps: float = 1.0
    backup_distance_m: float = 0.30
    backup_speed_mps: float = 0.15
    wait_s: float = 2.0
    behaviour_timeout_s: float = 8.0
    behaviours: tuple[str, ...] = ("rotate", "backup", "wait")
    collision_margin_m: float = 0.015  # as the DWA's


class GuardAction(str, Enum):
    """What the caller does this cycle."""

    PLAN = "plan"  # run the local planner as usual
    RECOVER = "recover"  # send the recovery command instead
    GIVE_UP = "give_up"  # abort the goal with ``reason``


@dataclass(frozen=True)
class GuardDecision:
    action: GuardAction
    command: Command | None = None
    reason: str = ""


class ProgressChecker:
    """Nav2's simple progress checker on (x, y) poses and sim-time stamps, plus goal distance."""

    def __init__(self, cfg: ProgressConfig) -> None:
        self._cfg = cfg
        self._baseline: tuple[float, float, float, float] | None = None  # stamp, x, y, to-goal

    def reset(
        self, *, stamp_s: float, x_m: float, y_m: float, goal_distance_m: float = math.inf
    ) -> None:
        self._baseline = (stamp_s, x_m, y_m, goal_distance_m)

    def is_stuck(
        self, *, stamp_s: float, x_m: float, y_m: float, goal_distance_m: float = math.inf
    ) -> bool:
        """True when the robot neither moved the radius nor got closer to the goal in time."""
        if self._baseline is None or stamp_s < self._baseline[0]:
            self.reset(stamp_s=stamp_s, x_m=x_m, y_m=y_m, goal_distance_m=goal_distance_m)
            return False
        base_stamp_s, base_x_m, base_y_m, base_distance_m = self._baseline
        cfg = self._cfg
        moved = math.hypot(x_m - base_x_m, y_m - base_y_m) > cfg.required_movement_m
        needed_m = min(cfg.required_movement_m, cfg.goal_progress_fraction * base_distance_m)
        closer = math.isfinite(base_distance_m) and base_distance_m - goal_distance_m >= needed_m
        if moved or closer:
            self.reset(stamp_s=stamp_s, x_m=x_m, y_m=y_m, goal_distance_m=goal_distance_m)
            return False
        return stamp_s - base_stamp_s > cfg.movement_time_allowance_s


class ProgressGuard:
    """Progress checker + recovery round robin for one goal at a time; call ``step`` each cycle."""

    def __init__(self, cfg: ProgressConfig) -> None:
        self._cfg = cfg
        self._checker = ProgressChecker(cfg)
        self._next_behaviour = 0
        self._active: _Behaviour | None = None
        self._tried: list[str] = []

    def reset(
        self, *, stamp_s: float, state: RobotState, goal_distance_m: float = math.inf
    ) -> None:
        """Start afresh for a new goal (``goal_distance_m``: from the robot, inf if unknown)."""
        self._checker.reset(
            stamp_s=stamp_s, x_m=state.x_m, y_m=state.y_m, goal_distance_m=goal_distance_m
        )
        self._next_behaviour = 0
        self._active = None
        self._tried = []

    def step(
        self,
        *,
        stamp_s: float,
        state: RobotState,
        obstacles_base: np.ndarray,
        goal_distance_m: float = math.inf,
    ) -> GuardDecision:
        """PLAN, RECOVER (with the command to send) or GIVE_UP (with the reason)."""
        if self._active is not None:
            command = self._active.step(stamp_s, state, obstacles_base)
            if command is not None:
                return GuardDecision(GuardAction.RECOVER, command, self._active.name)
            self._active = None
            self._checker.reset(
                stamp_s=stamp_s, x_m=state.x_m, y_m=state.y_m, goal_distance_m=goal_distance_m
            )
            return GuardDecision(GuardAction.PLAN)
        if not self._checker.is_stuck(
            stamp_s=stamp_s, x_m=state.x_m, y_m=state.y_m, goal_distance_m=goal_distance_m
        ):
            return GuardDecision(GuardAction.PLAN)
        if self._next_behaviour >= len(self._cfg.behaviours):
            return GuardDecision(GuardAction.GIVE_UP, None, self._give_up_reason())
        name = self._cfg.behaviours[self._next_behaviour]
        self._next_behaviour += 1
        self._tried.append(name)
        self._active = _Behaviour(name, stamp_s=stamp_s, state=state, cfg=self._cfg)
        return self.step(
            stamp_s=stamp_s,
            state=state,
            obstacles_base=obstacles_base,
            goal_distance_m=goal_distance_m,
        )

    def _give_up_reason(self) -> str:
        cfg = self._cfg
        return (
            f"no progress: moved less than {cfg.required_movement_m} m in "
            f"{cfg.movement_time_allowance_s} s after recoveries {', '.join(self._tried) or 'none'}"
        )


class _Behaviour:
    """One recovery behaviour: rotate in place, back up straight, or wait."""

    def __init__(
        self, name: str, *, stamp_s: float, state: RobotState, cfg: ProgressConfig
    ) -> None:
        if name not in ("rotate", "backup", "wait"):
            raise ValueError(f"unknown recovery behaviour {name!r}")
        self.name = name
        self._cfg = cfg
        self._start_stamp_s = stamp_s
        self._start = state
        self._last_yaw_rad = state.yaw_rad
        self._turned_rad = 0.0
        self._direction = 1.0

    def step(self, stamp_s: float, state: RobotState, points: np.ndarray) -> Command | None:
        """The command for this cycle, or None when the behaviour is over."""
        self._start_stamp_s = min(self._start_stamp_s, stamp_s)  # time went back: start again
        if stamp_s - self._start_stamp_s > self._cfg.behaviour_timeout_s:
            return None
        if self.name == "rotate":
            return self._rotate(state, points)
        if self.name == "backup":
            return self._backup(state, points)
        if stamp_s - self._start_stamp_s >= self._cfg.wait_s:
            return None
        return limited_command(
            state, 0.0, 0.0, reason=Reason.RECOVERY_WAIT, kin=self._cfg.kinematics
        )

    def _rotate(self, state: RobotState, points: np.ndarray) -> Command | None:
        cfg = self._cfg
        self._turned_rad += abs(float(wrap_angle_rad(state.yaw_rad - self._last_yaw_rad)))
        self._last_yaw_rad = state.yaw_rad
        remaining_rad = cfg.spin_rad - self._turned_rad
        if remaining_rad <= 0.02:
            return None
        if not self._sweep_is_free(points, remaining_rad):
            self._direction = -self._direction
            if not self._sweep_is_free(points, remaining_rad):
                return None
        w = rotation_rate_radps(
            self._direction * remaining_rad, kin=cfg.kinematics, max_w_radps=cfg.spin_w_radps
        )
        return limited_command(state, 0.0, w, reason=Reason.RECOVERY_ROTATE, kin=cfg.kinematics)

    def _sweep_is_free(self, points: np.ndarray, remaining_rad: float) -> bool:
        return rotation_is_free(
            points,
            0.0,
            self._direction * remaining_rad,
            footprint=self._cfg.footprint,
            margin_m=self._cfg.collision_margin_m,
        )

    def _backup(self, state: RobotState, points: np.ndarray) -> Command | None:
        cfg = self._cfg
        moved_m = math.hypot(state.x_m - self._start.x_m, state.y_m - self._start.y_m)
        remaining_m = cfg.backup_distance_m - moved_m
        if remaining_m <= 0.01:
            return None
        fractions = np.linspace(0.0, 1.0, max(2, math.ceil(remaining_m / 0.05) + 1))
        poses = np.stack([-remaining_m * fractions, 0 * fractions, 0 * fractions], axis=1)
        clearances = pose_clearances_m(points, poses, footprint=cfg.footprint, cap_m=1.0)
        if not motion_is_free(
            clearances[1:],
            current_clearance_m=float(clearances[0]),
            margin_m=cfg.collision_margin_m,
            tolerance_m=0.005,
        ):
            return None
        speed = min(
            cfg.backup_speed_mps, math.sqrt(2.0 * 0.5 * cfg.kinematics.accel_mps2 * remaining_m)
        )
        return limited_command(
            state, -speed, 0.0, reason=Reason.RECOVERY_BACKUP, kin=cfg.kinematics
        )
