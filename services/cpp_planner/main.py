"""cpp_planner: coverage path planning as a queryable (the six ipa_room_exploration planners).

Serves: covnav/<robot>/planner/coverage (CoveragePlanRequest → CoveragePlanReply)
Each query is answered in the service loop, never in the Zenoh callback.
"""

from __future__ import annotations

import logging
import sys

import numpy as np

from common import messages as m
from common.bus import Node
from common.service import run
from services.cpp_planner.config import PlannerConfig
from services.cpp_planner.handler import handle

log = logging.getLogger("covnav.cpp_planner")


def make_loop(node: Node, cfg: PlannerConfig):
    queries = node.queryable("coverage_plan")

    def answer(req: m.Message) -> m.Message:
        assert isinstance(req, m.CoveragePlanRequest)
        reply = handle(req, cfg)
        log.info("%s: %s %s (%d poses, %.2f s)", req.algorithm, reply.code, reply.message,
                 len(reply.poses), reply.stats.get("compute_time_s", 0.0))
        return reply

    def invalid(reason: str) -> m.Message:
        return m.CoveragePlanReply(stamp=0.0, code="INVALID_REQUEST", message=reason,
                                   poses=np.zeros((0, 3)))

    def step(timeout_s: float) -> bool:
        return queries.poll(answer, invalid, timeout_s) > 0

    return step


def main(argv: list[str] | None = None) -> int:
    return run("cpp_planner", PlannerConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
