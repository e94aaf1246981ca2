"""The executive's wall-lane pass: when it is asked for, and the goals its waypoints become."""

from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.common import Status
from test_tree import NO_PLAN, FakePorts, plan, run

from common import messages as m
from services.executive.config import ExecutiveConfig
from services.executive.tree import WALL_LANES, Mission, goal_for

CFG = ExecutiveConfig()
PI = math.pi

# one drive along the south wall of indoor_square, heading west: E, M, A, B, M2, X
LANE = np.array([
    (3.0, 1.5, 0.0),  # the start (a link pose)
    (3.6, 0.62, PI), (2.4, 0.465, PI), (0.445, 0.465, PI), (5.555, 0.465, PI),
    (3.6, 0.465, PI), (2.4, 0.62, PI),
])


def goals(poses: np.ndarray, wall_lanes: bool = True) -> list[m.Goal]:
    return [goal_for(poses, i, CFG, stamp=0.0, goal_id=f"g{i}", wall_lanes=wall_lanes)
            for i in range(len(poses))]


def test_a_lane_drive_becomes_join_lane_reverse_and_exit_goals():
    start, entry, join, first_end, other_end, back, exit_ = goals(LANE)
    assert not entry.straight and not entry.reverse  # into turning space: the sampler's job
    # joining: track the lane itself (a point 1 m behind the join pose), loose tolerance
    assert join.straight and join.tolerance_m == CFG.wall_lane_join_tolerance_m
    assert (join.prev_x_m, join.prev_y_m) == pytest.approx((3.4, 0.465))
    # along the lane: straight with the tight tolerance, the far end in reverse
    assert first_end.straight and not first_end.reverse
    assert other_end.straight and other_end.reverse and other_end.yaw_tolerance_rad >= 0
    assert back.straight and not back.reverse
    for goal in (first_end, other_end, back):
        assert goal.tolerance_m == CFG.wall_lane_tolerance_m
    # leaving: the line is the step itself, from the lane to turning space
    assert exit_.straight and (exit_.prev_x_m, exit_.prev_y_m) == (3.6, 0.465)
    # no waypoint of a wall-lane plan is crossed at speed
    assert not any(g.pass_through for g in (start, entry, join, first_end, other_end, back, exit_))


def test_the_same_poses_in_an_ordinary_plan_are_not_straight():
    assert not any(g.straight for g in goals(LANE, wall_lanes=False))


def test_a_link_that_happens_to_run_along_a_lane_heading_is_not_a_lane():
    # the previous lane's exit heads north; the next entry heads west: different headings
    poses = np.array([(5.4, 3.6, PI / 2), (3.6, 5.4, PI), (2.4, 5.55, PI), (0.45, 5.55, PI)])
    link, join, end = goals(poses)[1:]
    assert not link.straight and join.straight and end.straight


def lanes_reply() -> m.CoveragePlanReply:
    return m.CoveragePlanReply(stamp=0.0, poses=LANE.copy())


def test_wall_lanes_follow_the_first_plan_when_the_planner_reverses():
    ports = FakePorts([plan(3), lanes_reply(), NO_PLAN], reverses=True)
    mission = Mission("w1", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    assert ports.plan_algorithms == [None, WALL_LANES, None]
    assert mission.plans == 2 and mission.waypoints_reached == 3 + len(LANE)
    lane_goals = ports.sent[3:3 + len(LANE)]
    assert [g.straight for g in lane_goals] == [False, False, True, True, True, True, True]


def test_no_wall_lanes_with_a_forward_only_planner_or_when_switched_off():
    ports = FakePorts([plan(3), NO_PLAN], reverses=False)
    assert run(ports, Mission("w2", "boustrophedon", 1)) == Status.SUCCESS
    assert ports.plan_algorithms == [None, None]
    ports = FakePorts([plan(3), NO_PLAN], reverses=True)
    cfg = ExecutiveConfig(wall_lanes=False)
    assert run(ports, Mission("w3", "boustrophedon", 1), cfg) == Status.SUCCESS
    assert ports.plan_algorithms == [None, None]


def test_a_section_without_wall_lanes_goes_on_to_its_replans():
    none = m.CoveragePlanReply(stamp=0.0, code="NO_COVERABLE_AREA", message="no wall",
                               poses=np.zeros((0, 3)))
    ports = FakePorts([plan(3), none, plan(2), NO_PLAN], reverses=True)
    mission = Mission("w4", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    # asked once per section, not counted as a plan; the replan after it still comes
    assert ports.plan_algorithms == [None, WALL_LANES, None, None]
    assert mission.plans == 2 and mission.sections_given_up == []
    assert ports.plan_radii[2] == CFG.replan_robot_radius_m


class SwapToForwardOnly(FakePorts):
    """The local planner is swapped for a forward-only one after ``after`` goals."""

    def __init__(self, *args, after: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.after = after

    def send_goal(self, goal: m.Goal) -> None:
        super().send_goal(goal)
        if len({g.goal_id for g in self.sent if not g.cancel}) >= self.after:
            self.reverses = False


def test_a_swap_to_a_forward_only_planner_drops_the_rest_of_the_wall_lanes():
    ports = SwapToForwardOnly([plan(3), lanes_reply(), plan(2), NO_PLAN], reverses=True,
                              after=3 + 2)
    mission = Mission("w5", "boustrophedon", 1)
    assert run(ports, mission) == Status.SUCCESS
    # two lane goals were sent before the swap was seen, none after; the replan still comes
    assert sum(g.straight for g in ports.sent) == 0 and len(ports.sent) == 3 + 2 + 2
    assert ports.plan_algorithms == [None, WALL_LANES, None, None]
