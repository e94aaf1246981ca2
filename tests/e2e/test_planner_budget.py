"""The planner under a hostile request, as a real process on a real Zenoh session: a 10,000 x
10,000 px map is refused at once (TOO_LARGE), and a long plan is preempted by the next request,
which gets its plan (the executive's replans are never stuck behind someone's huge one)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from e2e_harness import running

from common import messages as m
from common.grid import encode_png

pytestmark = pytest.mark.e2e


def request(free: np.ndarray, algorithm: str) -> m.CoveragePlanRequest:
    return m.CoveragePlanRequest(stamp=1.0, free_png=encode_png(free), resolution_m=0.05,
                                 robot_radius_m=0.58, coverage_radius_m=0.4, start_x_m=1.0,
                                 start_y_m=1.0, algorithm=algorithm)


def test_huge_requests_are_refused_and_long_plans_preempted(tmp_path):
    with running(["cpp_planner"], tmp_path / "stack.log") as (_stack, node):
        started = time.monotonic()
        huge = node.request("coverage_plan", request(np.zeros((10_000, 10_000), bool),
                                                     "boustrophedon"), timeout_s=30.0)
        assert isinstance(huge, m.CoveragePlanReply) and huge.code == m.PlanCode.TOO_LARGE
        refused_s = time.monotonic() - started

        open_field = np.ones((600, 600), bool)  # 30 x 30 m: grid_tsp takes many seconds
        open_field[[0, -1], :] = open_field[:, [0, -1]] = False
        long_reply: dict[str, m.Message] = {}
        worker = threading.Thread(target=lambda: long_reply.setdefault("r", node.request(
            "coverage_plan", request(open_field, "grid_tsp"), timeout_s=60.0)))
        worker.start()
        time.sleep(1.0)  # the long plan is under way
        room = np.zeros((80, 100), bool)
        room[5:-5, 5:-5] = True
        asked = time.monotonic()
        normal = node.request("coverage_plan", request(room, "boustrophedon"), timeout_s=30.0)
        normal_s = time.monotonic() - asked
        worker.join(60.0)
    assert isinstance(normal, m.CoveragePlanReply) and normal.ok and len(normal.poses) > 2
    assert long_reply["r"].code == m.PlanCode.PREEMPTED, long_reply["r"].message
    print(f"TOO_LARGE refused in {refused_s:.2f} s wall; the room plan behind a preempted "
          f"grid_tsp came in {normal_s:.2f} s wall")
