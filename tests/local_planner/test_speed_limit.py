"""The place's speed limit (#16): the mission's area carries it, the local planner drives at it
(1.0 m/s indoors, the Panther's 2.0 outdoors), never faster, and a lower one slows it down."""

from __future__ import annotations

import numpy as np
import pytest
from local_planner_sim import drive_plan, room_points

from common import messages as m
from common.grid import GridSpec, encode_png
from services.executive.config import ExecutiveConfig
from services.local_planner.config import LocalPlannerConfig
from services.local_planner.core import LocalPlannerCore
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState

YARD = room_points(size_m=20.0)
RUN = np.array([(1.0 + x, 10.0, 0.0) for x in np.linspace(0.0, 17.0, 18)])  # 17 m east


@pytest.mark.parametrize(("planner", "limit", "top"), [
    ("dwa", 2.0, 2.0), ("dwa", 0.5, 0.5), ("pure_pursuit", 2.0, 1.6)])
def test_a_straight_run_is_driven_at_the_speed_limit_and_never_faster(planner, limit, top):
    runner = GoalRunner(planner, forward_only=planner == "pure_pursuit")
    runner.set_speed_limit(limit)
    run = drive_plan(runner, RUN, YARD, start=RobotState(1.0, 10.0, 0.0),
                     cfg=ExecutiveConfig(execution="continuous"), max_time_s=60.0)
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(RUN)
    fastest = max(c.v_mps for c in run.commands)
    assert fastest <= limit + 1e-9 and fastest >= 0.9 * top
    assert run.min_clearance_m > 0.0


def area(max_speed_mps: float) -> m.AreaOfInterest:
    spec = GridSpec(0.1, 0.0, 0.0, 200, 200)
    return m.AreaOfInterest(stamp=0.0, mission_id="m", region_png=encode_png(
        np.ones((spec.height, spec.width), bool)), resolution_m=spec.resolution_m,
        max_speed_mps=max_speed_mps)


def test_the_area_sets_the_limit_up_to_the_base_s_own():
    core = LocalPlannerCore(LocalPlannerConfig(max_speed_mps=1.5))
    assert core.goals.max_speed_mps == 1.0  # until an area comes: the indoor default
    core._on_area(area(2.0), inputs=None)  # type: ignore[arg-type]  # no error: never rejects
    assert core.goals.max_speed_mps == 1.5  # this base's own top speed caps the place's
    core._on_area(area(0.6), inputs=None)  # type: ignore[arg-type]
    assert core.goals.max_speed_mps == 0.6 and core.goals.route_cfg.max_v_mps == 0.6
