"""The coverage planner's core through ``common.runner.Loop``: a serve-only core (no trigger, no
steps) whose queries plan, and whose undecodable queries are refused."""

from __future__ import annotations

import numpy as np

from common import messages as m
from common.grid import encode_png
from common.runner import Loop
from services.cpp_planner.config import PlannerConfig
from services.cpp_planner.core import PlannerCore


def room_request() -> m.CoveragePlanRequest:
    free = np.zeros((80, 100), bool)
    free[5:-5, 5:-5] = True
    return m.CoveragePlanRequest(stamp=4.0, free_png=encode_png(free), resolution_m=0.05,
                                 robot_radius_m=0.58, coverage_radius_m=0.4, start_x_m=1.0,
                                 start_y_m=1.0, algorithm="boustrophedon")


def test_the_planner_serves_only_and_answers_each_query_with_a_plan():
    loop = Loop(PlannerCore(PlannerConfig()))
    assert loop.spec.trigger is None and loop.tick() is None  # nothing ever steps it
    reply = loop.answer("coverage_plan", room_request())
    assert isinstance(reply, m.CoveragePlanReply) and reply.ok and len(reply.poses) > 2
    assert reply.stamp == 4.0  # the request's stamp, as before the runner


def test_a_query_that_does_not_decode_is_refused():
    reply = Loop(PlannerCore(PlannerConfig())).invalid("coverage_plan", "not msgpack")
    assert isinstance(reply, m.CoveragePlanReply)
    assert reply.code == "INVALID_REQUEST" and reply.message == "not msgpack" and not reply.ok
