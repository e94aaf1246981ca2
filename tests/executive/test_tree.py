"""The mission tree ticked against fake ports: plan → execute → replan → section done."""

from __future__ import annotations

from concurrent.futures import Future

import numpy as np
from py_trees.common import Status

from common import messages as m
from common.grid import FREE_PX, GridSpec, OccupancyMap
from common.mapclient import KnownMap
from services.executive.config import ExecutiveConfig
from services.executive.tree import Mission, create_root, outcome, snapshot


def done(value) -> Future:
    f: Future = Future()
    f.set_result(value)
    return f


class FakePorts:
    """A robot that reaches (or fails) every goal one tick after it is sent."""

    def __init__(self, plans: list[m.CoveragePlanReply], fail_goals: set[int] = frozenset(),
                 silent_goals: int = 0, reverses: bool = False,
                 failures: dict[int, tuple[m.GoalState, m.GoalFailure]] | None = None) -> None:
        image = np.full((40, 60), FREE_PX, np.uint8)
        self.known = KnownMap(OccupancyMap(image, GridSpec(0.1, 0.0, 0.0, 60, 40)),
                              np.ones((40, 60), bool))
        self.plans = list(plans)
        self.plan_requests: list[np.ndarray] = []
        self.plan_radii: list[float | None] = []
        self.plan_algorithms: list[str | None] = []
        self.reverses = reverses  # the local planner's (False: no wall-lane pass)
        self.sent: list[m.Goal] = []
        self.status: dict[str, m.GoalStatus] = {}
        self.fail_goals = fail_goals
        self.failures = failures or {}  # goal index -> how it ends (else by fail_goals)
        self.silent_goals = silent_goals  # the first N sends get no answer (a planner swap)
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def known_map(self):
        return self.known

    def robot_pose(self):
        return m.PoseEstimate(stamp=self.t, x_m=1.0, y_m=1.0, yaw_rad=0.0, covariance=np.eye(3))

    def request_plan(self, section, start, robot_radius_m=None, algorithm=None):
        self.plan_requests.append(section)
        self.plan_radii.append(robot_radius_m)
        self.plan_algorithms.append(algorithm)
        return done(self.plans.pop(0))

    def planner_reverses(self) -> bool:
        return self.reverses

    def send_goal(self, goal: m.Goal) -> None:
        self.sent.append(goal)
        if goal.cancel:
            return
        if self.silent_goals > 0:
            self.silent_goals -= 1
            return
        index = len({g.goal_id for g in self.sent if not g.cancel}) - 1
        state = "aborted" if index in self.fail_goals else "succeeded"
        failure = m.GoalFailure.NONE
        if index in self.failures:
            state, failure = self.failures[index][0].value, self.failures[index][1]
        self.status[goal.goal_id] = m.GoalStatus(stamp=self.t, goal_id=goal.goal_id, state=state,
                                                 failure=failure)

    def goal_status(self, goal_id):
        return self.status.get(goal_id)

    def publish_plan(self, poses, label):
        pass


def plan(n: int) -> m.CoveragePlanReply:
    poses = np.stack([np.linspace(1, 5, n), np.full(n, 1.0), np.zeros(n)], axis=1)
    return m.CoveragePlanReply(stamp=0.0, poses=poses)


NO_PLAN = m.CoveragePlanReply(stamp=0.0, code="NO_COVERABLE_AREA", poses=np.zeros((0, 3)))


def run(ports: FakePorts, mission: Mission, cfg: ExecutiveConfig | None = None,
        ticks: int = 500) -> Status:
    root = create_root(cfg or ExecutiveConfig(), mission, ports)
    for _ in range(ticks):
        ports.t += 0.1
        root.tick_once()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            return root.status
    return root.status


def test_plans_executes_and_replans_until_nothing_is_left():
    ports = FakePorts([plan(4), plan(2), NO_PLAN])
    mission = Mission("m1", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    assert mission.plans == 2 and mission.waypoints_reached == 6 and mission.waypoints_total == 6
    assert [g.goal_id for g in ports.sent] == [f"m1-{i}" for i in range(1, 7)]
    # a straight plan of 4: the inner two waypoints are crossed at speed, with the looser tolerance
    first_plan = ports.sent[:4]
    assert [g.pass_through for g in first_plan] == [False, True, True, False]
    cfg = ExecutiveConfig()
    assert [g.tolerance_m for g in first_plan] == [cfg.goal_tolerance_m, cfg.pass_through_tolerance_m,
                                                   cfg.pass_through_tolerance_m, cfg.goal_tolerance_m]


def test_each_section_is_planned_until_done():
    ports = FakePorts([plan(3), NO_PLAN, plan(2), NO_PLAN])
    mission = Mission("m2", "grid_tsp", 2)
    assert run(ports, mission) == Status.SUCCESS
    assert len(mission.sections) == 2 and mission.section == 2
    first, _, third, _ = ports.plan_requests
    assert not (first & third).any()  # the second section's requests cover other cells
    # each section's first plan uses the robot's own radius, its replans the wall-band radius
    replan = ExecutiveConfig().replan_robot_radius_m
    assert ports.plan_radii == [None, replan, None, replan]


def test_a_failed_waypoint_is_counted_and_skipped():
    ports = FakePorts([plan(3), NO_PLAN], fail_goals={1})
    mission = Mission("m3", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    assert mission.waypoints_reached == 2 and mission.waypoints_failed == 1


def test_an_unanswered_goal_is_re_sent_until_someone_answers():
    ports = FakePorts([plan(2), NO_PLAN], silent_goals=3)
    mission = Mission("m4", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    first_id = ports.sent[0].goal_id
    assert sum(g.goal_id == first_id for g in ports.sent) == 4  # same id: idempotent re-sends
    assert mission.waypoints_reached == 2


def test_a_section_that_never_finishes_is_given_up_after_the_cap():
    cfg = ExecutiveConfig(max_plans_per_section=3)
    ports = FakePorts([plan(1)] * 10)
    mission = Mission("m5", "boustrophedon", 1)
    assert run(ports, mission, cfg) == Status.SUCCESS
    assert mission.plans == 3 and len(mission.sections_given_up) == 1


def test_planner_errors_are_retried_then_the_section_is_given_up():
    error = m.CoveragePlanReply(stamp=0.0, code="TIMEOUT", message="slow", poses=np.zeros((0, 3)))
    ports = FakePorts([error] * 3)
    mission = Mission("m6", "convex_spp", 1)
    assert run(ports, mission, ExecutiveConfig(planner_retries=2)) == Status.SUCCESS
    [given_up] = mission.sections_given_up
    assert given_up.reason is m.SectionGiveUp.PLANNER_FAILED and "TIMEOUT" in given_up.detail
    assert "TIMEOUT" in mission.message
    assert outcome(mission) is m.MissionState.FAILED  # nothing was ever planned: not a success


def test_a_section_given_up_at_the_replan_cap_makes_the_mission_incomplete():
    ports = FakePorts([plan(1)] * 10)
    mission = Mission("m8", "boustrophedon", 1)
    assert run(ports, mission, ExecutiveConfig(max_plans_per_section=2)) == Status.SUCCESS
    assert outcome(mission) is m.MissionState.INCOMPLETE
    assert mission.sections_given_up == [m.GivenUpSection(
        section=0, reason=m.SectionGiveUp.PLAN_CAP, plans=2, detail="still uncovered after 2 plans")]


def test_only_the_section_given_up_is_reported_and_the_others_still_run():
    # section 0 is covered after one plan; section 1 never finishes and hits the cap of 2
    ports = FakePorts([plan(2), NO_PLAN, plan(1), plan(1), plan(1)])
    mission = Mission("m9", "boustrophedon", 2)
    assert run(ports, mission, ExecutiveConfig(max_plans_per_section=2)) == Status.SUCCESS
    assert [(g.section, g.reason) for g in mission.sections_given_up] == [(1, m.SectionGiveUp.PLAN_CAP)]
    assert outcome(mission) is m.MissionState.INCOMPLETE and mission.plans == 3


def test_a_mission_that_covers_every_section_succeeds():
    ports = FakePorts([plan(2), NO_PLAN, plan(2), NO_PLAN])
    mission = Mission("m10", "boustrophedon", 2)
    assert run(ports, mission) == Status.SUCCESS
    assert mission.sections_given_up == [] and outcome(mission) is m.MissionState.SUCCEEDED


def test_failed_waypoints_are_counted_by_their_reason():
    ports = FakePorts([plan(5), NO_PLAN], failures={
        0: (m.GoalState.TIMED_OUT, m.GoalFailure.TIMED_OUT),
        2: (m.GoalState.ABORTED, m.GoalFailure.NO_PROGRESS),
        3: (m.GoalState.TIMED_OUT, m.GoalFailure.TIMED_OUT),
        4: (m.GoalState.ABORTED, m.GoalFailure.NONE)})  # a planner that gives no code
    mission = Mission("m11", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    assert mission.waypoints_failed == 4 and mission.waypoints_reached == 1
    assert mission.waypoints_failed_by_reason == {
        m.GoalFailure.TIMED_OUT: 2, m.GoalFailure.NO_PROGRESS: 1, m.GoalFailure.ABORTED: 1}
    # failed waypoints alone do not make a mission incomplete: the replans cover what they left
    assert outcome(mission) is m.MissionState.SUCCEEDED


def test_snapshot_lists_the_tree_in_order():
    ports = FakePorts([NO_PLAN])
    root = create_root(ExecutiveConfig(), Mission("m7", "boustrophedon", 1), ports)
    root.tick_once()
    names = [row[0] for row in snapshot(root)]
    assert names == ["Mission", "LoadMap", "SplitSections", "UntilAllSectionsCovered",
                     "CoverSection", "ComputePlan", "ExecutePlan"]
