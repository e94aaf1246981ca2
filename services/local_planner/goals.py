"""Goal handling of the local planner: one goal at a time, idempotent under duplicates.

A goal with waypoints ahead (``Goal.ahead``, continuous execution) is tracked as a route
(``route.Route``): the planner drives toward a carrot on it at the regulated speed; the goal
succeeds when the robot passes it, and the next waypoint of the window becomes the active goal
at once (its status goes under its own id), so the robot drives on without waiting for the
executive; the executive's goal for that waypoint, when it comes, brings a longer window. A
cancel of any waypoint of the route stops it. Wall lanes and reverse goals are never routes.

``GoalRunner.step`` is called every control cycle with sim-time stamps; it runs the chosen planner
core behind the progress guard (recovery: rotate, back up, wait) and the collision monitor, and
returns the command plus any status to publish. A goal re-sent with an id already finished gets its
final status again (the executive re-sends until it hears back); a goal with a new id preempts.
A goal whose position is reached but whose final in-place turn is blocked by the rectangle
succeeds with the reason ``Reason.YAW_BLOCKED`` (the executive's goals are position-only except
reverse excursions). A forward-only planner recovers with rotate and wait only (never v < 0),
and aims at the goal (and the previous waypoint; on a route, every point up to the next stop)
moved out of the no-turn band along walls (``turn_room``): it has no other way out of a corner.
Between goals the command is zero (the executive sends the next goal a tick later); a route
never has a gap between its waypoints.

A path from the navigation service (``take_path``: a ``NavPath`` for the active goal, sent when
the straight line is blocked by something the map lacks) turns the goal into a route whose
first vertices are the path's points (``Vertex.via``: passed without a status, the goal's
timeout running on), followed by the goal and, in continuous execution, the waypoints after it;
a later revision replaces the path. A BLOCKED answer ends the goal at once as ``IN_OBSTACLE``,
an UNREACHABLE one as ``UNREACHABLE``.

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
    validate_inputs,
)
from services.local_planner.progress import GuardAction, ProgressConfig, ProgressGuard
from services.local_planner.pure_pursuit import (
    PurePursuitConfig,
    pure_pursuit_control,
    pure_pursuit_route_control,
)
from services.local_planner.route import (
    Route,
    RouteConfig,
    Target,
    Vertex,
    target_speed_mps,
)
from services.local_planner.safety import SafetyConfig, limit_command
from services.local_planner.turn_room import TurnRoomConfig, with_turn_room

PlannerFn = Callable[[RobotState, GoalPose, np.ndarray, "tuple[float, float] | None"], Command]
RouteFn = Callable[[RobotState, Target, np.ndarray], Command]
FINISHED_MEMORY = 64
# a forward-only base moves the route's points out of the no-turn band up to this many past the
# next vertex (the carrot's reach, 0.9 m at most, holds fewer but for a dense navigation path)
MAX_AIMED_AHEAD = 16
VIA_TOLERANCE_M = 0.30  # a path point counts as passed this close (or across its normal line)


def make_planner(name: str, *, collision_margin_m: float | None = None,
                 max_speed_mps: float | None = None) -> PlannerFn:
    """The control function of planner ``name`` (dwa | pure_pursuit); None = its default margin
    and top speed.

    The margin is the DWA's and its escapes'; pure pursuit's escapes and in-place turns keep
    their own tighter 1 cm (a forward-only base has no other way out). ``max_speed_mps`` is the
    place's speed limit: the DWA's top speed, and pure pursuit's desired speed scaled with it."""
    if name == "dwa":
        dwa_cfg = _dwa_config(collision_margin_m, max_speed_mps)
        return lambda s, g, o, prev: dwa_control(s, g, o, prev_waypoint=prev, cfg=dwa_cfg)
    if name == "pure_pursuit":
        pp_cfg = _pure_pursuit_config(collision_margin_m, max_speed_mps)
        return lambda s, g, o, prev: pure_pursuit_control(s, g, o, prev_waypoint=prev, cfg=pp_cfg)
    raise ValueError(f"unknown local planner {name!r} (dwa | pure_pursuit)")


def make_route_planner(name: str, *, collision_margin_m: float | None = None,
                       route_cfg: RouteConfig, max_speed_mps: float | None = None) -> RouteFn:
    """The control function of planner ``name`` on a route's carrot (continuous execution).

    The DWA gets the carrot as a goal with the route's regulated speed as the speed its critic
    aims for, and the line from the robot's point on the route to the carrot to align with."""
    if name == "dwa":
        dwa_cfg = _dwa_config(collision_margin_m, max_speed_mps)

        def dwa_route(state: RobotState, target: Target, obstacles: np.ndarray) -> Command:
            carrot = GoalPose(target.x_m, target.y_m, target.tolerance_m,
                              pass_through=not target.at_stop)
            points = validate_inputs(state, carrot, obstacles)
            speed_mps, _ = target_speed_mps(state, target, points, cfg=route_cfg)
            carrot = replace(carrot, speed_mps=speed_mps,
                             stop_within_m=target.stop_reach_m)
            command = dwa_control(state, carrot, points,
                                  prev_waypoint=(target.from_x_m, target.from_y_m), cfg=dwa_cfg)
            if command.v_mps <= speed_mps:
                return command
            # the regulated speed is a limit, not only the critic's aim: slow down along the arc
            scale = speed_mps / command.v_mps
            return Command(speed_mps, command.w_radps * scale, command.reason)

        return dwa_route
    if name == "pure_pursuit":
        pp_cfg = _pure_pursuit_config(collision_margin_m, max_speed_mps)
        return lambda s, t, o: pure_pursuit_route_control(s, t, o, cfg=pp_cfg, route_cfg=route_cfg)
    raise ValueError(f"unknown local planner {name!r} (dwa | pure_pursuit)")


def _dwa_config(collision_margin_m: float | None, max_speed_mps: float | None = None) -> DwaConfig:
    cfg = DwaConfig()
    if max_speed_mps is not None:
        cfg = replace(cfg, kinematics=replace(cfg.kinematics, max_v_mps=max_speed_mps))
    if collision_margin_m is None:
        return cfg
    escape = replace(cfg.escape, collision_margin_m=collision_margin_m)
    return replace(cfg, collision_margin_m=collision_margin_m, escape=escape)


def _pure_pursuit_config(collision_margin_m: float | None,
                         max_speed_mps: float | None = None) -> PurePursuitConfig:
    cfg = PurePursuitConfig()
    if max_speed_mps is not None:
        scale = max_speed_mps / cfg.kinematics.max_v_mps
        cfg = replace(cfg, kinematics=replace(cfg.kinematics, max_v_mps=max_speed_mps),
                      desired_v_mps=cfg.desired_v_mps * scale)
    return cfg if collision_margin_m is None else replace(cfg, collision_margin_m=collision_margin_m)


@dataclass
class ActiveGoal:
    goal_id: str
    pose: GoalPose
    prev: tuple[float, float] | None
    accepted_s: float
    timeout_s: float
    route: Route | None = None  # continuous execution: the goal and the waypoints ahead of it
    after_stop: bool = False  # promoted at a stop: come to a standstill before driving on
    path_revision: int = 0  # of the navigation path the route follows (0: none)


class GoalRunner:
    def __init__(
        self, planner_name: str, *, forward_only: bool, collision_margin_m: float | None = None,
        route_cfg: RouteConfig | None = None,
    ) -> None:
        self.planner_name = planner_name
        self.collision_margin_m = collision_margin_m
        self.route_cfg = route_cfg or RouteConfig()
        self._build_planners()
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
        self.paths: OrderedDict[str, m.NavPath] = OrderedDict()  # newest per goal id

    def set_speed_limit(self, max_speed_mps: float) -> None:
        """Drive no faster than ``max_speed_mps`` from now on (the mission's area sets it); the
        planners are rebuilt for it, the goal under way goes on."""
        if max_speed_mps == self.max_speed_mps:
            return
        self.route_cfg = replace(self.route_cfg, max_v_mps=max_speed_mps)
        self._build_planners()
        if self.active is not None and self.active.route is not None:
            self.active.route.cfg = self.route_cfg

    @property
    def max_speed_mps(self) -> float:
        """The speed limit the planners drive under (the route's top speed)."""
        return self.route_cfg.max_v_mps

    def _build_planners(self) -> None:
        """The goal and route control functions for the route's top speed."""
        self.plan = make_planner(self.planner_name, collision_margin_m=self.collision_margin_m,
                                 max_speed_mps=self.max_speed_mps)
        self.plan_route = make_route_planner(
            self.planner_name, collision_margin_m=self.collision_margin_m,
            route_cfg=self.route_cfg, max_speed_mps=self.max_speed_mps)

    def take_path(self, path: m.NavPath) -> None:
        """Keep the navigation service's newest path of a goal; it is applied in ``step`` once
        that goal is the active one (it may arrive before the goal does)."""
        held = self.paths.get(path.goal_id)
        if held is None or path.revision > held.revision:
            self.paths[path.goal_id] = path
            self.paths.move_to_end(path.goal_id)
        while len(self.paths) > FINISHED_MEMORY:
            self.paths.popitem(last=False)

    def _apply_path(self, stamp_s: float, state: RobotState) -> m.GoalStatus | None:
        """Follow the active goal's newest path, if one came that is not followed yet; the
        goal's end when the path says it cannot be driven to."""
        goal = self.active
        path = self.paths.get(goal.goal_id) if goal is not None else None
        if goal is None or path is None or path.revision <= goal.path_revision \
                or goal.pose.reverse or goal.pose.straight:
            return None
        goal.path_revision = path.revision
        if path.status is m.PlanStatus.BLOCKED:
            return self._finish(stamp_s, m.GoalState.ABORTED, f"goal in an obstacle: {path.detail}",
                                failure=m.GoalFailure.IN_OBSTACLE)
        if path.status is m.PlanStatus.UNREACHABLE:
            return self._finish(stamp_s, m.GoalState.ABORTED, f"unreachable: {path.detail}",
                                failure=m.GoalFailure.UNREACHABLE)
        if path.status is not m.PlanStatus.OK or len(path.path_xy_m) < 2:
            return None
        vias = [Vertex(goal.goal_id, float(x), float(y), VIA_TOLERANCE_M, stop=False, via=True)
                for x, y in path.path_xy_m[1:-1]]
        if goal.route is not None:
            rest = goal.route.waypoints_left()
        else:
            rest = [Vertex(goal.goal_id, goal.pose.x_m, goal.pose.y_m, goal.pose.xy_tolerance_m,
                           stop=not goal.pose.pass_through)]
        goal.route = Route(state.x_m, state.y_m, vias + rest, self.route_cfg)
        goal.prev = None
        return None

    def offer(self, goal: m.Goal, stamp_s: float, state: RobotState | None) -> m.GoalStatus | None:
        """Take a goal message; returns the status to publish now (if any)."""
        if goal.cancel:
            if self.active and (self.active.goal_id == goal.goal_id or (
                    self.active.route is not None and goal.goal_id in self.active.route.ids)):
                return self._finish(stamp_s, m.GoalState.CANCELED, "canceled by request",
                                    failure=m.GoalFailure.CANCELED)
            return None
        if goal.goal_id in self.finished:
            return self.finished[goal.goal_id]
        if self.active and self.active.goal_id == goal.goal_id:
            if self.active.route is not None and goal.ahead:
                self.active.route.extend(goal)  # the executive's goal for it: a longer window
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
        route = None
        if goal.ahead and not pose.reverse and not pose.straight:
            here = state or RobotState(goal.x_m, goal.y_m, 0.0)
            route = Route.from_goal(goal, here, self.route_cfg)
        self.active = ActiveGoal(goal.goal_id, pose, prev, stamp_s, goal.timeout_s, route)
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
        if (ended := self._apply_path(stamp_s, state)) is not None:
            return stop, ended
        goal = self.active
        if goal is None:
            return stop, None
        if goal.route is not None:
            return self._step_route(stamp_s, state, obstacles, goal, goal.route)
        if goal_reached(state, goal.pose):
            return stop, self._finish(stamp_s, m.GoalState.SUCCEEDED, "reached")
        if (timed_out := self._timeout(stamp_s, goal)) is not None:
            return stop, timed_out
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

    def _step_route(
        self, stamp_s: float, state: RobotState, obstacles: np.ndarray, goal: ActiveGoal,
        route: Route,
    ) -> tuple[Command, m.GoalStatus | None]:
        """A cycle of continuous execution: pass the next vertex (and make the one after it the
        active goal, this very cycle), or drive toward the route's carrot."""
        stop = self._brake(state, obstacles)
        moved = self._route_aim(state, route, obstacles)
        aim = moved.get(route.next)
        if route.passed(state, at=aim):
            vertex = route.current
            assert vertex is not None
            if vertex.via:  # a point of the navigation path: on to the next, no status
                route.advance()
                goal.prev = (vertex.x_m, vertex.y_m)
                return self._drive_route(stamp_s, state, obstacles, goal, route,
                                         self._route_aim(state, route, obstacles))
            vx, vy = aim or (vertex.x_m, vertex.y_m)
            within = math.hypot(state.x_m - vx, state.y_m - vy) <= vertex.tolerance_m
            status = self._finish(stamp_s, m.GoalState.SUCCEEDED,
                                  "reached" if within else "passed (crossed its normal line)")
            route.advance()
            after = route.current
            if after is None:
                return stop, status
            self.active = ActiveGoal(
                after.goal_id, GoalPose(after.x_m, after.y_m, after.tolerance_m,
                                        pass_through=not after.stop),
                (vertex.x_m, vertex.y_m), stamp_s, goal.timeout_s, route, after_stop=vertex.stop)
            self.guard.reset(stamp_s=stamp_s, state=state,
                             goal_distance_m=_distance_m(state, self.active.pose))
            if vertex.stop:
                return stop, status  # brake: it turns on the spot from a standstill
            # drive on this very cycle (a vertex passed at once is passed on the next)
            command, _ = self._drive_route(stamp_s, state, obstacles, self.active, route,
                                           self._route_aim(state, route, obstacles))
            return command, status
        if goal.after_stop:
            if abs(state.v_mps) > self.route_cfg.standstill_mps:
                return stop, None
            goal.after_stop = False
        return self._drive_route(stamp_s, state, obstacles, goal, route, moved)

    def _timeout(self, stamp_s: float, goal: ActiveGoal) -> m.GoalStatus | None:
        """The goal's TIMED_OUT end once its timeout has run out, else None; a stamp that went
        back (the sim restarted) restarts the timeout."""
        if stamp_s < goal.accepted_s:
            goal.accepted_s = stamp_s
        if stamp_s - goal.accepted_s <= goal.timeout_s:
            return None
        return self._finish(stamp_s, m.GoalState.TIMED_OUT,
                            f"not reached within {goal.timeout_s:.0f} s",
                            failure=m.GoalFailure.TIMED_OUT)

    def _drive_route(
        self, stamp_s: float, state: RobotState, obstacles: np.ndarray, goal: ActiveGoal,
        route: Route, moved: dict[int, tuple[float, float]],
    ) -> tuple[Command, m.GoalStatus | None]:
        """Toward the route's carrot behind the timeout, the progress guard and the safety
        (``moved``: route points a forward-only base aims at elsewhere, from ``_route_aim``)."""
        stop = self._brake(state, obstacles)
        if (timed_out := self._timeout(stamp_s, goal)) is not None:
            return stop, timed_out
        decision = self.guard.step(stamp_s=stamp_s, state=state, obstacles_base=obstacles,
                                   goal_distance_m=_distance_m(state, goal.pose))
        if decision.action is GuardAction.GIVE_UP:
            return stop, self._finish(
                stamp_s, m.GoalState.ABORTED, decision.reason, failure=m.GoalFailure.NO_PROGRESS
            )
        target = route.target(state, moved=moved)
        try:
            command = decision.command or self.plan_route(state, target, obstacles)
        except InvalidInputError as exc:
            return stop, self._finish(
                stamp_s, m.GoalState.ABORTED, f"invalid input: {exc}",
                failure=m.GoalFailure.INVALID_INPUT,
            )
        if command.reason in (Reason.GOAL_REACHED, Reason.YAW_BLOCKED):
            return stop, None  # on a stop's circle but not past the next vertex: hold
        if self.forward_only:
            command = Command(max(command.v_mps, 0.0), command.w_radps, command.reason)
        # collision checks end at the next stop, except for recoveries and a forward-only base
        # (which cannot back out of an overshoot beside a wall)
        within_m = None if decision.command or self.forward_only else target.stop_reach_m
        return limit_command(command, obstacles, cfg=self.safety,
                             stop_within_m=within_m).command, None

    def _route_aim(
        self, state: RobotState, route: Route, obstacles: np.ndarray
    ) -> dict[int, tuple[float, float]]:
        """Where a forward-only planner aims at the route's points that its carrot can reach
        (the start of the segment it is on, through the next stop), by index into
        ``route.points``: moved out of the no-turn band along walls, as ``_aim`` moves a goal
        and its previous waypoint; a point that stays where it is is left out. All of them,
        not only the segment's ends: the carrot runs on past a pass-through vertex, and toward
        the stop's point as it was sent it pulls the robot back into the band, where it cannot
        turn when it gets there (seen: a lane along a wall driven 3 cm off its shifted line,
        the base stranded at the lane's end, every later waypoint failing with no progress)."""
        if not self.forward_only or route.current is None \
                or obstacles.ndim != 2 or obstacles.shape[-1] != 2:
            return {}
        points = obstacles[np.isfinite(obstacles).all(axis=1)]
        last = min(route.next_stop(), route.next + MAX_AIMED_AHEAD)
        moved: dict[int, tuple[float, float]] = {}
        for index in range(route.next - 1, last + 1):
            x_m, y_m = (float(v) for v in route.points[index])
            shifted = self._shifted(state, x_m, y_m, points)
            if shifted != (x_m, y_m):
                moved[index] = shifted
        return moved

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
            stamp=stamp_s, goal_id=gid, state=state, reason=reason, failure=failure,
            planner=self.planner_name, reverses=not self.forward_only,
        )


def _distance_m(state: RobotState, pose: GoalPose) -> float:
    return math.hypot(pose.x_m - state.x_m, pose.y_m - state.y_m)
