"""A box the map lacks, centred on the line between two waypoints: the navigation core (fed the
unicycle world's cloud, on the indoor_square map) plans round it, and both local planners drive
the path to the far waypoint without touching it (issue 14's harness test). Without the
navigation core both stop short of the box and abort (test_dwa_scenarios)."""

from __future__ import annotations

import math
from concurrent.futures import Future

import numpy as np
import pytest
from local_planner_sim import (
    CONTROL_PERIOD_S,
    box_points,
    move,
    room_points,
    to_base,
    true_clearance_m,
)

from common import messages as m
from common.grid import OccupancyMap, encode_png
from common.runner import Loop
from services.local_planner.footprint import Footprint
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.navigation.config import NavigationConfig
from services.navigation.core import NavigationCore
from services.sim.maps import build_map
from services.sim.world import load_world

START, FAR, BOX = (1.0, 2.5), (5.0, 2.5), (3.0, 2.5, 0.6, 0.6)


class MapPorts:
    """Answers covnav/map at once."""

    service = "test"

    def __init__(self, occupancy: OccupancyMap) -> None:
        self.occupancy = occupancy

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        spec = self.occupancy.spec
        return m.MapMsg(stamp=msg.stamp, image_png=encode_png(self.occupancy.image),
                        resolution_m=spec.resolution_m, origin_x_m=spec.origin_x_m,
                        origin_y_m=spec.origin_y_m)

    def submit(self, fn, *args) -> Future:
        future: Future = Future()
        future.set_result(fn(*args))
        return future


@pytest.mark.parametrize("planner", ["dwa", "pure_pursuit"])
def test_both_planners_drive_the_path_round_a_box_on_the_line(planner):
    world = np.concatenate([room_points(), box_points(*BOX)])
    nav = Loop(NavigationCore(NavigationConfig(), MapPorts(build_map(load_world("indoor_square")))))
    runner = GoalRunner(planner, forward_only=planner == "pure_pursuit")
    state = RobotState(*START, 0.0)
    goal = m.Goal(stamp=0.0, goal_id="far", x_m=FAR[0], y_m=FAR[1], prev_x_m=START[0],
                  prev_y_m=START[1], timeout_s=90.0)
    runner.offer(goal, 0.0, state)
    nav.offer("goal", goal)
    status, paths, least_m, widest_m = None, 0, math.inf, 0.0
    for k in range(1, 1800):
        t = k * CONTROL_PERIOD_S
        points = to_base(world, state, range_m=5.0)
        nav.offer("pose", m.PoseEstimate(stamp=t, x_m=state.x_m, y_m=state.y_m,
                                         yaw_rad=state.yaw_rad, covariance=np.zeros((3, 3))))
        nav.offer("cloud2d", m.Cloud2D(stamp=t, points=points))
        for name, msg in nav.tick() or []:
            if name == "nav_path":
                runner.take_path(msg)
                paths += 1
        command, status = runner.step(t, state, points)
        if status is not None:
            nav.offer("goal_status", status)
            break
        state = move(state, command)
        least_m = min(least_m, true_clearance_m(world, state, Footprint()))
        widest_m = max(widest_m, abs(state.y_m - START[1]))
    assert status is not None and status.state == m.GoalState.SUCCEEDED.value, status
    assert math.hypot(state.x_m - FAR[0], state.y_m - FAR[1]) <= goal.tolerance_m + 0.05
    assert paths >= 1
    assert least_m > 0.0, "touched the box or a wall"
    assert widest_m >= BOX[3] / 2 + Footprint().width_m / 2 - 0.05, "went round, not through"
