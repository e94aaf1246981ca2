"""Real processes: a box the map lacks stands on the straight line between two waypoints of
indoor_square; with the navigation service running, the local planner follows its path round
the box and reaches the far waypoint, with no collision (a robot that merely stops short fails:
the far waypoint must succeed, and the ground-truth track must leave the line by more than the
box's and the footprint's half widths beside the box)."""

from __future__ import annotations

import math
import time

import pytest
from e2e_harness import running

from common import messages as m
from common.bus import Fifo, Latest

pytestmark = pytest.mark.e2e

SERVICES = ["sim", "perception", "localizer", "navigation", "local_planner"]
NEAR, FAR = (1.5, 3.0), (4.5, 3.0)  # indoor_square, start (1, 1, 0)
BOX_XY, BOX_M = (3.0, 3.0), 0.6
WALL_TIMEOUT_S = 50.0


def test_the_robot_follows_the_navigation_path_round_an_unmapped_box(stack_log):
    env = {"COVNAV_LOCALIZER_METHOD": "ground_truth"}
    with running(SERVICES, stack_log, env) as (stack, node):
        reply = node.request("obstacles", m.ObstacleRequest(
            stamp=0.0, action="add", obstacle_id="box", x_m=BOX_XY[0], y_m=BOX_XY[1],
            size_m=(BOX_M, BOX_M, BOX_M)), timeout_s=10.0)
        assert isinstance(reply, m.Reply) and reply.ok, reply
        truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
        paths = node.subscribe("nav_path", Fifo[m.NavPath](100))
        statuses = node.subscribe("goal_status", Fifo[m.GoalStatus](1000))
        clock = node.subscribe("clock", Latest[m.Clock]())
        goals = node.publisher("goal")
        deadline = time.monotonic() + WALL_TIMEOUT_S
        finals = []
        prev = (1.0, 1.0)
        for index, xy in enumerate((NEAR, FAR)):
            while clock.peek() is None:
                assert time.monotonic() < deadline, "no clock"
                time.sleep(0.1)
            goal = m.Goal(stamp=clock.peek().stamp, goal_id=f"nav-{index}", x_m=xy[0], y_m=xy[1],
                          prev_x_m=prev[0], prev_y_m=prev[1], timeout_s=60.0)
            finals.append(_drive(goals, statuses, goal, deadline))
            prev = xy
        track = truth.drain()
        sent = paths.drain()
    assert not stack.unexpected, stack.unexpected
    assert [f.state for f in finals] == ["succeeded", "succeeded"], [f.reason for f in finals]
    assert any(p.goal_id == "nav-1" and p.status is m.PlanStatus.OK for p in sent), sent
    assert track and track[-1].collisions == 0
    assert min(t.clearance_unmapped_m for t in track) > 0.0
    beside = [abs(t.y_m - BOX_XY[1]) for t in track if abs(t.x_m - BOX_XY[0]) <= BOX_M / 2]
    assert beside and min(beside) >= BOX_M / 2 + 0.40, "passed the box without going round it"
    end = track[-1]
    assert math.hypot(end.x_m - FAR[0], end.y_m - FAR[1]) <= 0.25


def _drive(goals, statuses, goal: m.Goal, deadline: float) -> m.GoalStatus:
    """Send ``goal`` every second, as the executive does, until a terminal status."""
    next_send = 0.0
    while True:
        assert time.monotonic() < deadline, f"{goal.goal_id} unfinished"
        if time.monotonic() >= next_send:
            goals.put(goal)
            next_send = time.monotonic() + 1.0
        status = statuses.get(0.1)
        if status is not None and status.goal_id == goal.goal_id and status.state != "active":
            return status
