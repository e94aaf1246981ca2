"""The coverage planner's core through ``common.runner.Loop``: a serve-only core (no trigger, no
steps) whose queries plan, and whose undecodable queries are refused."""

from __future__ import annotations

import time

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


def big_request(side_px: int, algorithm: str = "grid_tsp") -> m.CoveragePlanRequest:
    free = np.ones((side_px, side_px), bool)
    free[[0, -1], :] = free[:, [0, -1]] = False
    return m.CoveragePlanRequest(stamp=1.0, free_png=encode_png(free), resolution_m=0.05,
                                 robot_radius_m=0.58, coverage_radius_m=0.4, start_x_m=1.0,
                                 start_y_m=1.0, algorithm=algorithm)


def test_a_map_over_the_cell_budget_is_refused_from_its_header():
    """The hostile-inputs issue's 10,000 x 10,000 px request: refused before any decoding."""
    free = np.zeros((10_000, 10_000), bool)  # compresses to ~100 kB of PNG
    req = m.CoveragePlanRequest(stamp=1.0, free_png=encode_png(free), resolution_m=0.05)
    cpu0 = time.process_time()
    reply = Loop(PlannerCore(PlannerConfig())).answer("coverage_plan", req)
    assert reply.code == m.PlanCode.TOO_LARGE and "100,000,000 cells" in reply.message
    assert time.process_time() - cpu0 < 0.5


def test_a_plan_over_its_cpu_budget_times_out():
    loop = Loop(PlannerCore(PlannerConfig(cpu_budget_s=0.3)))
    cpu0 = time.process_time()
    reply = loop.answer("coverage_plan", big_request(600))  # 30 x 30 m: seconds of grid_tsp
    assert reply.code == m.PlanCode.TIMEOUT, reply.message
    assert time.process_time() - cpu0 < 3.0  # the budget, plus what a C call finishes


class Waiting:
    """Ports whose served queue holds ``newer`` after ``after`` checks."""

    service, robot = "cpp_planner", "r1"

    def __init__(self, after: int, newer: m.CoveragePlanRequest) -> None:
        self.after, self.newer = after, newer

    def waiting(self, name: str) -> list[m.Message]:
        self.after -= 1
        return [self.newer] if self.after < 0 else []


def test_a_newer_request_preempts_the_plan_in_progress():
    loop = Loop(PlannerCore(PlannerConfig(), Waiting(after=3, newer=room_request())))
    reply = loop.answer("coverage_plan", big_request(600))
    assert reply.code == m.PlanCode.PREEMPTED
    idle = Loop(PlannerCore(PlannerConfig(), Waiting(after=10**9, newer=room_request())))
    assert idle.answer("coverage_plan", room_request()).ok


def test_a_waiting_request_the_planner_would_refuse_does_not_preempt():
    huge = m.CoveragePlanRequest(stamp=1.0, free_png=encode_png(np.zeros((10_000, 10_000), bool)))
    loop = Loop(PlannerCore(PlannerConfig(), Waiting(after=0, newer=huge)))
    assert loop.answer("coverage_plan", room_request()).ok
