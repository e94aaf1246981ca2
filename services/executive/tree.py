"""The mission behaviour tree (thesis Fig. 4.5 / Pseudocode 1), built by a pure ``create_root``.

    Mission (sequence, memory)
    ├── LoadMap                     the a-priori map and the area of interest
    ├── SplitSections               N sections of equal free area
    └── UntilAllSectionsCovered     decorator: SUCCESS only once every section is marked done
        └── CoverSection (sequence, memory)
            ├── ComputePlan         plan on what the tracker still shows uncovered in the section
            │                       (none while a plan is underway: resumed after a pause or a
            │                       restart, it goes on where it was);
            │                       "no coverable area" marks the section done; one still
            │                       uncovered after max_plans_per_section plans, or whose planner
            │                       failed more than planner_retries times, is given up
            │                       (``outcome``: the mission ends incomplete)
            └── ExecutePlan         waypoints: send each waypoint, wait for its result, next;
                                    continuous: each goal carries the next waypoints
                                    (``Goal.ahead``), which the local planner drives through
                                    and reports as it passes them

Behaviours talk to the world only through ``Ports`` (``ports.TreePorts`` in the service, fakes in
tests), send in ``initialise``, poll in ``update``, cancel in ``terminate`` and never block.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
import py_trees
from py_trees.common import Status

from common import fillet as fillets
from common import messages as m
from common.mapclient import KnownMap
from services.executive.config import ExecutiveConfig
from services.executive.sections import split_sections
from services.executive.turns import ArcRoom

log = logging.getLogger("covnav.executive")

WALL_LANES = "wall_lanes"  # the planner's finishing pass along the walls


class Ports(Protocol):
    def now(self) -> float: ...
    def known_map(self) -> KnownMap | None: ...
    def robot_pose(self) -> m.PoseEstimate | None: ...
    def request_plan(self, section: np.ndarray, start: m.PoseEstimate,
                     robot_radius_m: float | None = None, algorithm: str | None = None) -> Future:
        """Plan for what the tracker shows still uncovered in ``section`` (future reply);
        ``robot_radius_m`` overrides the robot's circumscribed radius for this plan,
        ``algorithm`` the mission's (a finishing pass such as ``wall_lanes``)."""
        ...
    def planner_reverses(self) -> bool:
        """Whether the local planner that answered last drives backwards."""
        ...
    def send_goal(self, goal: m.Goal) -> None: ...
    def goal_status(self, goal_id: str) -> m.GoalStatus | None: ...
    def publish_plan(self, poses: np.ndarray, label: str) -> None: ...


@dataclass
class Mission:
    """Everything the behaviours share about one mission (the tree's blackboard)."""

    mission_id: str
    algorithm: str
    n_sections: int
    region: np.ndarray | None = None  # None: the map's area of interest
    execution: str = ""  # waypoints | continuous; "" = the executive's configured one
    turning: ArcRoom | None = None  # room for corners as arcs (continuous execution)
    sections: list[np.ndarray] = field(default_factory=list)
    section: int = 0
    plans_in_section: int = 0
    failures_in_section: int = 0
    preempted_plans: int = 0  # plan requests the planner dropped for a newer one (asked again)
    plan: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_kind: str = ""  # "" (the mission's algorithm) or WALL_LANES
    plan_offset: int = 0  # waypoints of the mission's earlier plans (goal ids count on from it)
    wall_lanes_done: bool = False  # this section's wall-lane pass was asked for
    waypoint: int = 0
    plans: int = 0
    waypoints_total: int = 0
    waypoints_reached: int = 0
    waypoints_failed: int = 0
    waypoints_failed_by_reason: dict[m.GoalFailure, int] = field(default_factory=dict)
    failed_waypoints: list[FailedWaypoint] = field(default_factory=list)
    sections_given_up: list[m.GivenUpSection] = field(default_factory=list)
    resumes: int = 0  # times the plan was taken up again after a pause (goal ids change with it)
    message: str = ""

    @property
    def all_sections_done(self) -> bool:
        return bool(self.sections) and self.section >= len(self.sections)

    @property
    def plan_underway(self) -> bool:
        """A plan is taken and not executed to its end (after a pause, or a restart from a
        checkpoint): execution goes on with it instead of asking for a new one."""
        return 0 < len(self.plan) and self.waypoint < len(self.plan)

    def give_up_section(self, reason: m.SectionGiveUp, detail: str) -> None:
        """Record the current section as given up (``detail`` for people) and move on."""
        self.sections_given_up.append(m.GivenUpSection(
            section=self.section, reason=reason, plans=self.plans_in_section, detail=detail))
        self.next_section(f"section {self.section} given up: {detail}")

    def take_plan(self, poses: np.ndarray, kind: str = "") -> None:
        """Make ``poses`` the plan to execute (``kind``: "" or WALL_LANES)."""
        self.plan = poses
        self.plan_kind = kind
        self.waypoint = 0
        self.plan_offset = self.waypoints_total
        self.plans += 1
        self.waypoints_total += len(poses)

    def goal_id(self, waypoint: int) -> str:
        """The goal id of the plan's waypoint ``waypoint``: unique in the mission, and known
        before the goal is sent (continuous execution names the waypoints ahead by it). After a
        resume the ids carry the resume count: the local planner answers a canceled id with its
        cancel again."""
        suffix = f"r{self.resumes}" if self.resumes else ""
        return f"{self.mission_id}-{self.plan_offset + waypoint + 1}{suffix}"

    def count_failed_waypoint(self, goal: m.Goal, reason: m.GoalFailure) -> None:
        self.waypoints_failed += 1
        self.waypoints_failed_by_reason[reason] = self.waypoints_failed_by_reason.get(reason, 0) + 1
        self.failed_waypoints.append(FailedWaypoint(goal.goal_id, goal.x_m, goal.y_m, reason))

    def next_section(self, why: str) -> None:
        self.plan = np.zeros((0, 3))
        self.plan_kind = ""
        self.waypoint = 0
        self.section += 1
        self.wall_lanes_done = False
        self.plans_in_section = 0
        self.failures_in_section = 0
        self.message = why


@dataclass(frozen=True)
class FailedWaypoint:
    """A waypoint whose goal ended without being reached (the section's replans cover it)."""

    goal_id: str
    x_m: float
    y_m: float
    reason: m.GoalFailure


def outcome(mission: Mission) -> m.MissionState:
    """The state of a mission whose tree finished: FAILED when not one section got a plan (the
    planner failed every time), INCOMPLETE when a section was given up (``sections_given_up``
    says which and why), else SUCCEEDED (every section ended with nothing coverable left)."""
    given_up = len(mission.sections_given_up)
    if mission.sections and mission.plans == 0 and given_up == len(mission.sections):
        return m.MissionState.FAILED
    if given_up:
        return m.MissionState.INCOMPLETE
    return m.MissionState.SUCCEEDED


def create_root(cfg: ExecutiveConfig, mission: Mission, ports: Ports) -> py_trees.behaviour.Behaviour:
    cover = py_trees.composites.Sequence("CoverSection", memory=True, children=[
        ComputePlan(cfg, mission, ports), ExecutePlan(cfg, mission, ports)])
    return py_trees.composites.Sequence("Mission", memory=True, children=[
        LoadMap(mission, ports), SplitSections(mission, ports),
        UntilAllSectionsCovered(cover, mission)])


class LoadMap(py_trees.behaviour.Behaviour):
    def __init__(self, mission: Mission, ports: Ports) -> None:
        super().__init__("LoadMap")
        self.mission, self.ports = mission, ports

    def update(self) -> Status:
        return Status.SUCCESS if self.ports.known_map() is not None else Status.RUNNING


class SplitSections(py_trees.behaviour.Behaviour):
    def __init__(self, mission: Mission, ports: Ports) -> None:
        super().__init__("SplitSections")
        self.mission, self.ports = mission, ports

    def update(self) -> Status:
        if self.mission.sections:
            return Status.SUCCESS  # split already (a resumed mission): the same sections
        known = self.ports.known_map()
        assert known is not None
        region = self.mission.region if self.mission.region is not None else known.region
        region = region & known.occupancy.free
        self.mission.sections = split_sections(region, self.mission.n_sections)
        if not self.mission.sections:
            self.mission.message = "the area of interest has no free cell"
            return Status.FAILURE
        return Status.SUCCESS


class UntilAllSectionsCovered(py_trees.decorators.Decorator):
    """Re-runs its child until every section is marked done; SUCCESS then, RUNNING before."""

    def __init__(self, child: py_trees.behaviour.Behaviour, mission: Mission) -> None:
        super().__init__(name="UntilAllSectionsCovered", child=child)
        self.mission = mission

    def update(self) -> Status:
        # a finished child sequence restarts by itself on its next tick
        return Status.SUCCESS if self.mission.all_sections_done else Status.RUNNING


class ComputePlan(py_trees.behaviour.Behaviour):
    """Ask the planner for the current section's uncovered cells."""

    def __init__(self, cfg: ExecutiveConfig, mission: Mission, ports: Ports) -> None:
        super().__init__("ComputePlan")
        self.cfg, self.mission, self.ports = cfg, mission, ports
        self.pending: Future | None = None
        self.kind = ""  # of the pending request

    def initialise(self) -> None:
        self.pending = None
        mission = self.mission
        if mission.all_sections_done or mission.plan_underway:
            return
        if mission.plans_in_section >= self.cfg.max_plans_per_section:
            mission.give_up_section(m.SectionGiveUp.PLAN_CAP, f"still uncovered after "
                                    f"{self.cfg.max_plans_per_section} plans")
            log.warning(mission.message)
            return
        pose = self.ports.robot_pose()
        if pose is None:
            return
        section = mission.sections[mission.section]
        self.kind = ""
        if self.cfg.wall_lanes and mission.plans_in_section > 0 and not mission.wall_lanes_done \
                and self.ports.planner_reverses():
            # after the first plan, before the replans: the band along the walls
            mission.wall_lanes_done = True
            self.kind = WALL_LANES
            self.pending = self.ports.request_plan(section, pose, algorithm=WALL_LANES)
            return
        replan = mission.plans_in_section > 0 and self.cfg.replan_robot_radius_m > 0
        self.pending = self.ports.request_plan(
            section, pose, robot_radius_m=self.cfg.replan_robot_radius_m if replan else None)

    def update(self) -> Status:
        mission = self.mission
        if mission.all_sections_done or mission.plan_underway:
            return Status.SUCCESS
        if self.pending is None:
            self.initialise()  # no pose yet, or the section just changed: try again
            return Status.SUCCESS if mission.all_sections_done else Status.RUNNING
        if not self.pending.done():
            return Status.RUNNING
        return self._take(self.pending)

    def _take(self, future: Future) -> Status:
        mission = self.mission
        self.pending = None
        try:
            reply = future.result()
        except Exception as exc:  # RequestError or a transport failure: counted as a planner failure
            reply = m.CoveragePlanReply(stamp=0.0, code=m.PlanCode.UNREACHABLE, message=str(exc),
                                        poses=np.zeros((0, 3)))
        mission.plan = np.zeros((0, 3))
        mission.plan_kind = ""
        mission.waypoint = 0
        if self.kind == WALL_LANES:
            return self._take_wall_lanes(reply)
        if reply.code == m.PlanCode.NO_COVERABLE_AREA:
            mission.next_section(f"section {mission.section} covered")
            return Status.SUCCESS
        if reply.code == m.PlanCode.PREEMPTED:  # someone else's newer request: ask again
            mission.message = f"planner: {reply.code} {reply.message}"
            mission.preempted_plans += 1
            return Status.SUCCESS
        if not reply.ok or len(reply.poses) == 0:
            mission.failures_in_section += 1
            mission.message = f"planner: {reply.code} {reply.message}"
            if mission.failures_in_section > self.cfg.planner_retries:
                mission.give_up_section(m.SectionGiveUp.PLANNER_FAILED,
                                        f"planner failed {mission.failures_in_section} times, "
                                        f"last: {reply.code} {reply.message}".rstrip())
                log.warning(mission.message)
            return Status.SUCCESS
        mission.take_plan(reply.poses)
        mission.plans_in_section += 1
        mission.message = f"section {mission.section}: plan {mission.plans_in_section} with " \
                          f"{len(reply.poses)} waypoints"
        self.ports.publish_plan(reply.poses, f"{mission.mission_id}/s{mission.section}")
        return Status.SUCCESS

    def _take_wall_lanes(self, reply: m.CoveragePlanReply) -> Status:
        """A wall-lane pass is an extra: without one (none needed, or it failed) the section
        goes on to its replans; it does not count toward ``max_plans_per_section``."""
        mission = self.mission
        if not reply.ok or len(reply.poses) == 0:
            mission.message = f"section {mission.section}: no wall lanes ({reply.code} " \
                              f"{reply.message})"
            log.info(mission.message)
            return Status.SUCCESS
        mission.take_plan(reply.poses, WALL_LANES)
        mission.message = f"section {mission.section}: wall lanes, {len(reply.poses)} waypoints"
        self.ports.publish_plan(reply.poses, f"{mission.mission_id}/s{mission.section}/walls")
        return Status.SUCCESS


class ExecutePlan(py_trees.behaviour.Behaviour):
    """Send the plan's waypoints one at a time and take each result before the next.

    Waypoints (thesis Pseudocode 1): each goal alone; the next is sent on the tick after the
    result. Continuous: each goal carries the waypoints after it (``with_ahead``), the local
    planner reports every waypoint it passes under its id, the next goal goes out in the same
    tick, and a waypoint already reported (passed, or failed, while it was ahead) is taken
    without being sent. A goal without waypoints ahead (wall lanes, reverse goals, a plan's
    end) is followed goal by goal in either mode."""

    def __init__(self, cfg: ExecutiveConfig, mission: Mission, ports: Ports) -> None:
        super().__init__("ExecutePlan")
        self.cfg, self.mission, self.ports = cfg, mission, ports
        self.goal: m.Goal | None = None
        self.sent_at = -math.inf
        self.execution = mission.execution or cfg.execution

    @property
    def continuous(self) -> bool:
        """Whether goals carry the waypoints ahead: the mission's execution, ``auto`` deciding by
        the local planner answering now (it may be swapped mid-mission)."""
        if self.execution == "auto":
            return self.ports.planner_reverses()
        return self.execution == "continuous"

    def initialise(self) -> None:
        self.goal = None

    def update(self) -> Status:
        mission = self.mission
        if mission.waypoint >= len(mission.plan):
            return Status.SUCCESS
        now = self.ports.now()
        if self.goal is None and mission.plan_kind == WALL_LANES and not self.ports.planner_reverses():
            # a forward-only planner was swapped in: it cannot drive the lanes' reverse legs, and
            # beside a wall it cannot turn either; the section's replans cover what is left
            mission.message = f"section {mission.section}: wall lanes dropped at waypoint " \
                              f"{mission.waypoint}: the local planner now answering does not reverse"
            log.warning(mission.message)
            mission.waypoint = len(mission.plan)
            return Status.SUCCESS
        while mission.waypoint < len(mission.plan):
            if self.goal is None:
                self.goal = self._make_goal(now)
                if not (self.continuous and self._take_result()):
                    self._send(now)
                    return Status.RUNNING
            else:
                taken = self.goal
                if not self._take_result():
                    self._resend_if_unanswered(now)
                    return Status.RUNNING
                if not taken.ahead:
                    break  # goal by goal: the next goal goes out on the next tick
        return Status.SUCCESS if mission.waypoint >= len(mission.plan) else Status.RUNNING

    def _take_result(self) -> bool:
        """Count the current goal's final status and move to the next waypoint; False while it
        has none (unheard of, or active)."""
        mission, goal = self.mission, self.goal
        assert goal is not None
        status = self.ports.goal_status(goal.goal_id)
        state = status.state if status else ""
        if state == m.GoalState.SUCCEEDED.value:
            mission.waypoints_reached += 1
        elif state in (m.GoalState.ABORTED.value, m.GoalState.TIMED_OUT.value,
                       m.GoalState.CANCELED.value):
            assert status is not None
            mission.count_failed_waypoint(goal, status.failure_reason)
            mission.message = (f"waypoint {mission.waypoint} ({goal.x_m:.2f}, {goal.y_m:.2f}"
                               f"{', reverse' if goal.reverse else ''}): {state} ({status.reason})")
            log.warning(mission.message)
        else:
            return False
        self._advance()
        return True

    def _resend_if_unanswered(self, now: float) -> None:
        """Re-send the goal when no one answered it or the planner went quiet: whoever answers
        now gets it."""
        assert self.goal is not None
        status = self.ports.goal_status(self.goal.goal_id)
        active = status is not None and status.state == m.GoalState.ACTIVE.value
        heard_at = status.stamp if status else -math.inf
        if (not active or heard_at < now - 2 * self.cfg.goal_resend_s) \
                and not 0.0 <= now - self.sent_at < self.cfg.goal_resend_s:  # (< 0: sim restarted)
            self._send(now)

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.goal is not None:
            self.ports.send_goal(_cancel(self.goal, self.ports.now()))
        self.goal = None

    def _advance(self) -> None:
        self.mission.waypoint += 1
        self.goal = None

    def _send(self, now: float) -> None:
        assert self.goal is not None
        self.ports.send_goal(self.goal)
        self.sent_at = now

    def _make_goal(self, now: float) -> m.Goal:
        mission = self.mission
        wall_lanes = mission.plan_kind == WALL_LANES
        goal = goal_for(mission.plan, mission.waypoint, self.cfg, stamp=now,
                        goal_id=mission.goal_id(mission.waypoint), wall_lanes=wall_lanes)
        if not self.continuous or wall_lanes:
            return goal  # wall lanes are driven goal by goal in either mode
        return with_ahead(goal, mission.plan, mission.waypoint, self.cfg, mission.goal_id,
                          turning=self._turning())

    def _turning(self) -> ArcRoom | None:
        """The mission's room for arcs, made once (None without a map, with arcs off, or for a
        forward-only local planner: in the replans' lanes by the walls its own whole-arc checks
        found an arc the map has room for blocked, and it has no other way on; seen in indoor
        missions, 36 waypoints in a row failed with no progress)."""
        mission, known = self.mission, self.ports.known_map()
        if not self.ports.planner_reverses():
            return None
        if mission.turning is None and known is not None and self.cfg.arc_turn_rad > 0:
            region = None
            if self.cfg.virtual_boundary:
                region = known.region if mission.region is None else mission.region
            mission.turning = ArcRoom.of(known, region)
        return mission.turning


def goal_for(plan: np.ndarray, i: int, cfg: ExecutiveConfig, *, stamp: float, goal_id: str,
             wall_lanes: bool = False) -> m.Goal:
    """The goal for waypoint ``i`` of ``plan``: tolerance, pass-through, reverse and straight
    from the geometry of the waypoints around it.

    In a wall-lane plan a step along the pose's heading (either way) runs on a lane, and one
    within 0.3 rad of it right after such a step leaves the lane: both ``straight``, with the
    tight wall-lane tolerance. So is the lane's first pose, whose line is the lane itself (the
    robot converges onto it from turning space), with the looser join tolerance. No waypoint of
    such a plan is passed through (lane ends stop at walls).
    """
    x, y, yaw = (float(v) for v in plan[i])
    prev = plan[i - 1] if i > 0 else None
    reverse = prev is not None and _is_reverse(prev, plan[i])
    # along a lane, and off it where the step before ran along one (the exit: the line to
    # track is the step itself, so the robot is off the wall by the time it gets there)
    straight = wall_lanes and prev is not None and (_on_lane(prev, plan[i], 0.05) or (
        i >= 2 and _on_lane(plan[i - 2], prev, 0.05) and _on_lane(prev, plan[i], 0.3)))
    excursion = reverse or (i + 1 < len(plan) and _is_reverse(plan[i], plan[i + 1]))
    passing = not excursion and not wall_lanes and _passes_through(plan, i, cfg.pass_through_turn_rad)
    line_from = prev  # the line a straight goal tracks starts here
    joins = wall_lanes and not straight and i + 1 < len(plan) and _on_lane(plan[i], plan[i + 1], 0.05)
    if joins:
        # the lane's first pose: converge onto the lane itself (a point of it 1 m back), which
        # arrives parallel to the wall (the step from turning space would arrive slanted); the
        # next goal tracks the same line, so it is reached as soon as the robot is near the lane
        straight = True
        line_from = plan[i][:2] - (math.cos(yaw), math.sin(yaw))
    if joins:
        tolerance = cfg.wall_lane_join_tolerance_m
    elif straight:
        tolerance = cfg.wall_lane_tolerance_m
    elif excursion:
        tolerance = cfg.excursion_tolerance_m
    elif passing:
        tolerance = cfg.pass_through_tolerance_m
    else:
        tolerance = cfg.goal_tolerance_m
    return m.Goal(stamp=stamp, goal_id=goal_id, x_m=x, y_m=y, yaw_rad=yaw, tolerance_m=tolerance,
                  yaw_tolerance_rad=0.15 if reverse else -1.0, timeout_s=cfg.goal_timeout_s,
                  prev_x_m=float(line_from[0]) if line_from is not None else math.nan,
                  prev_y_m=float(line_from[1]) if line_from is not None else math.nan,
                  reverse=reverse, pass_through=passing, straight=straight)


def with_ahead(goal: m.Goal, plan: np.ndarray, i: int, cfg: ExecutiveConfig,
               goal_id: Callable[[int], str], *, turning: ArcRoom | None = None) -> m.Goal:
    """Continuous execution: ``goal`` (waypoint ``i``'s, from ``goal_for``) with the plan's next
    waypoints as ``ahead``, up to ``cfg.window_waypoints`` in all, and its stop flag and
    tolerance by the same rule as theirs: a waypoint is a real stop where the path turns by
    more than ``cfg.stop_turn_rad`` (or ends, or starts an excursion), unless the turn is at
    most ``cfg.arc_turn_rad`` and ``turning`` has room for its arc (the local planner then
    drives it as an arc); else it is driven through with the pass-through tolerance. A reverse goal stays
    a goal alone, and the window ends before the next reverse waypoint. ``goal_id`` names
    waypoint k."""
    if goal.reverse or goal.straight:
        return goal
    ahead: list[m.AheadWaypoint] = []
    for k in range(i + 1, min(len(plan), i + cfg.window_waypoints)):
        if _is_reverse(plan[k - 1], plan[k]):
            break
        stop, tolerance = _stop_and_tolerance(plan, k, cfg, turning)
        ahead.append(m.AheadWaypoint(goal_id=goal_id(k), x_m=float(plan[k, 0]),
                                     y_m=float(plan[k, 1]), tolerance_m=tolerance, stop=stop))
    stop, tolerance = _stop_and_tolerance(plan, i, cfg, turning)
    return replace(goal, ahead=ahead, pass_through=not stop, tolerance_m=tolerance)


def _stop_and_tolerance(plan: np.ndarray, k: int, cfg: ExecutiveConfig,
                        turning: ArcRoom | None = None) -> tuple[bool, float]:
    """Continuous execution: whether waypoint k is a real stop, and its tolerance."""
    excursion = k + 1 < len(plan) and _is_reverse(plan[k], plan[k + 1])
    stop = excursion or not (_passes_through(plan, k, cfg.stop_turn_rad)
                             or _arc_has_room(plan, k, cfg, turning))
    return stop, cfg.goal_tolerance_m if stop else cfg.pass_through_tolerance_m


def _arc_has_room(plan: np.ndarray, k: int, cfg: ExecutiveConfig,
                  turning: ArcRoom | None) -> bool:
    """Waypoint k is a corner of at most ``cfg.arc_turn_rad`` whose arc (as the local planner's
    route draws it: ``common.fillet``) has room for the footprint."""
    if turning is None or k == 0 or k + 1 >= len(plan):
        return False
    if abs(fillets.turn_rad(plan[k - 1], plan[k], plan[k + 1])) > cfg.arc_turn_rad:
        return False
    return turning.fits(fillets.fillet_poses(plan[k - 1], plan[k], plan[k + 1]))


def _passes_through(plan: np.ndarray, i: int, max_turn_rad: float) -> bool:
    """Waypoint i lies on a straight run: the path turns by less than ``max_turn_rad`` there."""
    if i == 0 or i + 1 >= len(plan):
        return False
    d_in, d_out = plan[i, :2] - plan[i - 1, :2], plan[i + 1, :2] - plan[i, :2]
    if np.hypot(*d_in) < 1e-3 or np.hypot(*d_out) < 1e-3:
        return False
    turn = math.atan2(d_in[0] * d_out[1] - d_in[1] * d_out[0], float(d_in @ d_out))
    return abs(turn) < max_turn_rad


def _is_reverse(a: np.ndarray, b: np.ndarray) -> bool:
    """b is reached by backing straight up from a: the step points against b's heading."""
    d = b[:2] - a[:2]
    length = float(np.hypot(*d))
    if length < 1e-3:
        return False
    return float(d @ (math.cos(b[2]), math.sin(b[2]))) < -0.95 * length


def _is_along(a: np.ndarray, b: np.ndarray, *, max_angle_rad: float) -> bool:
    """The step a → b runs within ``max_angle_rad`` of b's heading, forward or backward."""
    d = b[:2] - a[:2]
    length = float(np.hypot(*d))
    if length < 0.05:
        return False
    cross = abs(float(d[0] * math.sin(b[2]) - d[1] * math.cos(b[2])))
    return cross <= math.sin(max_angle_rad) * length


def _on_lane(a: np.ndarray, b: np.ndarray, max_angle_rad: float) -> bool:
    """a and b share a heading and the step between them runs within ``max_angle_rad`` of it:
    a step of a wall lane (its poses all carry the lane's heading; links carry their own)."""
    same_heading = abs(math.remainder(float(b[2] - a[2]), 2 * math.pi)) < 0.01
    return same_heading and _is_along(a, b, max_angle_rad=max_angle_rad)


def _cancel(goal: m.Goal, now: float) -> m.Goal:
    return m.Goal(stamp=now, goal_id=goal.goal_id, x_m=goal.x_m, y_m=goal.y_m, cancel=True)


def snapshot(root: py_trees.behaviour.Behaviour) -> list[list]:
    """[name, status, depth] for every behaviour, in tree order."""
    out: list[list] = []

    def visit(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        out.append([node.name, node.status.value, depth])
        for child in node.children:
            visit(child, depth + 1)

    visit(root, 0)
    return out
