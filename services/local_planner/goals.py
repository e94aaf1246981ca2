"""Goal handling of the local planner: one goal at a time, idempotent under duplicates.

``GoalRunner.step`` is called every control cycle with sim-time stamps; it runs the chosen planner
core behind the progress guard (recovery: rotate, back up, wait) and the collision monitor, and
returns the command plus any status to publish. A goal re-sent with an id already finished gets its
final status again (the executive re-sends until it hears back); a goal with a new id preempts.
A goal whose position is reached but whose final in-place turn is blocked by the rectangle
succeeds with the reason ``Reason.YAW_BLOCKED`` (the executive's goals are position-only except
reverse excursions). A forward-only planner recovers with rotate and wait only (never v < 0),
and aims at the goal (and the previous waypoint) moved out of the no-turn band along walls
(``turn_room``): it has no other way out of a corner.
Between goals the command is zero (the executive sends the next goal a tick later).

Pure: no bus. Times are sim seconds from the input stamps.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from common import messages as m
from services.local_planner.dwa import DwaConfig, dwa_control
from services.local_planner.motion import (
    Command,
    GoalPose,
    InvalidInputError,
    Reason,
    RobotState,
    goal_reached,
    to_base_frame,
)
from services.local_planner.progress import GuardAction, ProgressConfig, ProgressGuard
from services.local_planner.pure_pursuit import PurePursuitConfig, pure_pursuit_control
from services.local_planner.safety import SafetyConfig, limit_command
from services.local_planner.turn_room import TurnRoomConfig, with_turn_room

PlannerFn = Callable[[RobotState, GoalPose, np.ndarray, "tuple[float, float] | None"], Command]
FINISHED_MEMORY = 64


def make_planner(name: str, *, collision_margin_m: float | None = None) -> PlannerFn:
    """The control function of planner ``name`` (dwa | pure_pursuit); None = its default margin.

    The margin is the DWA's and its escapes'; pure pursuit's escapes and in-place turns keep
    their own tighter 1 cm (a forward-only base has no other way out)."""
    if name == "dwa":
        dwa_cfg = DwaConfig()
        if collision_margin_m is not None:
            escape = replace(dwa_cfg.escape, collision_margin_m=collision_margin_m)
            dwa_cfg = replace(dwa_cfg, collision_margin_m=collision_margin_m, escape=escape)
        return lambda s, g, o, prev: dwa_control(s, g, o, prev_waypoint=prev, cfg=dwa_cfg)
    if name == "pure_pursuit":
        pp_cfg = PurePursuitConfig()
        if collision_margin_m is not None:
            pp_cfg = replace(pp_cfg, collision_margin_m=collision_margin_m)
        return lambda s, g, o, prev: pure_pursuit_control(s, g, o, prev_waypoint=prev, cfg=pp_cfg)
    raise ValueError(f"unknown local planner {name!r} (dwa | pure_pursuit)")


@dataclass
class ActiveGoal:
    goal_id: str
    pose: GoalPose
    prev: tuple[float, float] | None
    accepted_s: float
    timeout_s: float


class GoalRunner:
    def __init__(
        self, planner_name: str, *, forward_only: bool, collision_margin_m: float | None = None
    ) -> None:
        self.planner_name = planner_name
        self.plan = make_planner(planner_name, collision_margin_m=collision_margin_m)
        self.forward_only = forward_only
        behaviours = ("rotate", "wait") if forward_only else ProgressConfig.behaviours
        progress = ProgressConfig(behaviours=behaviours)
        if collision_margin_m is not None:  # the backup recovery keeps the planners' margin
            progress = replace(progress, collision_margin_m=collision_margin_m)
        self.guard = ProgressGuard(progress)
        self.turn_room = TurnRoomConfig()
        self.safety = SafetyConfig()
        self.active: ActiveGoal | None = None
        self.finished: OrderedDict[str, m.GoalStatus] = OrderedDict()

    def offer(self, goal: m.Goal, stamp_s: float, state: RobotState | None) -> m.GoalStatus | None:
        """Take a goal message; returns the status to publish now (if any)."""
        if goal.cancel:
            if self.active and self.active.goal_id == goal.goal_id:
                return self._finish(stamp_s, m.GoalState.CANCELED, "canceled by request",
                                    failure=m.GoalFailure.CANCELED)
            return None
        if goal.goal_id in self.finished:
            return self.finished[goal.goal_id]
        if self.active and self.active.goal_id == goal.goal_id:
            return self._status(stamp_s, m.GoalState.ACTIVE, "")
        preempted = self.active
        yaw = goal.yaw_rad if goal.yaw_tolerance_rad >= 0 else None
        prev = (
            (goal.prev_x_m, goal.prev_y_m) if math.isfinite(goal.prev_x_m + goal.prev_y_m) else None
        )
        pose = GoalPose(
            goal.x_m,
            goal.y_m,
            goal.tolerance_m,
            yaw,
            max(goal.yaw_tolerance_rad, 0.0) or 0.25,
            reverse=goal.reverse and not self.forward_only,
            pass_through=goal.pass_through,
            straight=goal.straight,
        )
        self.active = ActiveGoal(goal.goal_id, pose, prev, stamp_s, goal.timeout_s)
        if state is not None:
            self.guard.reset(stamp_s=stamp_s, state=state, goal_distance_m=_distance_m(state, pose))
        if preempted is not None:
            self._remember(
                self._status(stamp_s, m.GoalState.CANCELED, "preempted", goal_id=preempted.goal_id,
                             failure=m.GoalFailure.PREEMPTED)
            )
        return self._status(stamp_s, m.GoalState.ACTIVE, "accepted")

    def reject(self, goal: m.Goal, stamp_s: float, reason: str, *,
               failure: m.GoalFailure) -> m.GoalStatus:
        """Refuse a goal without touching the active one: ABORTED with ``reason`` and
        ``failure``, remembered so that a re-sent copy gets the same answer."""
        if goal.goal_id in self.finished:
            return self.finished[goal.goal_id]
        status = self._status(stamp_s, m.GoalState.ABORTED, reason, goal_id=goal.goal_id,
                              failure=failure)
        self._remember(status)
        return status

    def step(
        self, stamp_s: float, state: RobotState, obstacles: np.ndarray
    ) -> tuple[Command, m.GoalStatus | None]:
        """Command for this cycle and a terminal status when the goal ends."""
        stop = self._brake(state, obstacles)
        goal = self.active
        if goal is None:
            return stop, None
        if goal_reached(state, goal.pose):
            return stop, self._finish(stamp_s, m.GoalState.SUCCEEDED, "reached")
        if stamp_s < goal.accepted_s:  # time went back (the sim restarted): its timeout restarts
            goal.accepted_s = stamp_s
        if stamp_s - goal.accepted_s > goal.timeout_s:
            return stop, self._finish(
                stamp_s, m.GoalState.TIMED_OUT, f"not reached within {goal.timeout_s:.0f} s",
                failure=m.GoalFailure.TIMED_OUT,
            )
        decision = self.guard.step(
            stamp_s=stamp_s,
            state=state,
            obstacles_base=obstacles,
            goal_distance_m=_distance_m(state, goal.pose),
        )
        if decision.action is GuardAction.GIVE_UP:
            return stop, self._finish(
                stamp_s, m.GoalState.ABORTED, decision.reason, failure=m.GoalFailure.NO_PROGRESS
            )
        target, prev = self._aim(state, goal, obstacles)
        if target is not goal.pose and goal_reached(state, target):
            return stop, self._finish(stamp_s, m.GoalState.SUCCEEDED, "reached (turn room)")
        try:
            command = (
                decision.command if decision.command else self.plan(state, target, obstacles, prev)
            )
        except InvalidInputError as exc:
            return stop, self._finish(
                stamp_s, m.GoalState.ABORTED, f"invalid input: {exc}",
                failure=m.GoalFailure.INVALID_INPUT,
            )
        if command.reason is Reason.GOAL_REACHED:
            return stop, self._finish(stamp_s, m.GoalState.SUCCEEDED, "reached")
        if command.reason is Reason.YAW_BLOCKED:
            return stop, self._finish(stamp_s, m.GoalState.SUCCEEDED, Reason.YAW_BLOCKED.value)
        if self.forward_only:
            command = Command(max(command.v_mps, 0.0), command.w_radps, command.reason)
        return limit_command(command, obstacles, cfg=self.safety).command, None

    def _aim(
        self, state: RobotState, goal: ActiveGoal, obstacles: np.ndarray
    ) -> tuple[GoalPose, tuple[float, float] | None]:
        """The goal and previous waypoint the planner drives to: as sent, or for a forward-only
        planner moved to where the rectangle can still turn (obstacles are base-frame points)."""
        if not self.forward_only or obstacles.ndim != 2 or obstacles.shape[-1] != 2:
            return goal.pose, goal.prev
        points = obstacles[np.isfinite(obstacles).all(axis=1)]
        x_m, y_m = self._shifted(state, goal.pose.x_m, goal.pose.y_m, points)
        prev = goal.prev and self._shifted(state, goal.prev[0], goal.prev[1], points)
        return replace(goal.pose, x_m=x_m, y_m=y_m), prev

    def _shifted(
        self, state: RobotState, x_m: float, y_m: float, points: np.ndarray
    ) -> tuple[float, float]:
        base_x, base_y = to_base_frame(state, x_m, y_m)
        new_x, new_y = with_turn_room(base_x, base_y, points, cfg=self.turn_room)
        c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
        return state.x_m + c * new_x - s * new_y, state.y_m + s * new_x + c * new_y

    def _brake(self, state: RobotState, obstacles: np.ndarray) -> Command:
        """No goal (or it just ended): stop; the base brakes at its own limit, harder than the
        planner's, so that a run of waypoints reached back to back does not coast on."""
        del state, obstacles
        return Command(0.0, 0.0, Reason.GOAL_REACHED)

    def heartbeat(self, stamp_s: float) -> m.GoalStatus | None:
        return self._status(stamp_s, m.GoalState.ACTIVE, "") if self.active else None

    def _finish(
        self, stamp_s: float, state: m.GoalState, reason: str, *,
        failure: m.GoalFailure = m.GoalFailure.NONE,
    ) -> m.GoalStatus:
        status = self._status(stamp_s, state, reason, failure=failure)
        self._remember(status)
        self.active = None
        return status

    def _remember(self, status: m.GoalStatus) -> None:
        self.finished[status.goal_id] = status
        while len(self.finished) > FINISHED_MEMORY:
            self.finished.popitem(last=False)

    def _status(
        self, stamp_s: float, state: m.GoalState, reason: str, goal_id: str | None = None, *,
        failure: m.GoalFailure = m.GoalFailure.NONE,
    ) -> m.GoalStatus:
        gid = goal_id if goal_id is not None else (self.active.goal_id if self.active else "")
        return m.GoalStatus(
            stamp=stamp_s, goal_id=gid, state=state.value, reason=reason, failure=failure,
            planner=self.planner_name, reverses=not self.forward_only,
        )


def _distance_m(state: RobotState, pose: GoalPose) -> float:
    return math.hypot(pose.x_m - state.x_m, pose.y_m - state.y_m)
