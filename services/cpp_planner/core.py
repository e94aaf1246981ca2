"""The coverage planner's core on the runner (``common.runner``): it serves only.

No inputs, no outputs, no steps (``Spec.trigger`` None): each coverage-plan query is answered
by ``handler.handle`` as it comes, on the service loop, never in the Zenoh callback, within the
handler's CPU budget; a plan is dropped (PREEMPTED) as soon as a newer request it would take
waits behind it.
"""

from __future__ import annotations

import logging

import numpy as np

from common import messages as m
from common.runner import Inputs, Out, Ports, Spec
from services.cpp_planner.config import PlannerConfig
from services.cpp_planner.handler import admissible, handle

log = logging.getLogger("covnav.cpp_planner")


def make_core(cfg: PlannerConfig, ports: Ports) -> PlannerCore:
    return PlannerCore(cfg, ports)


class PlannerCore:
    def __init__(self, cfg: PlannerConfig, ports: Ports | None = None) -> None:
        self.cfg = cfg
        self.ports = ports
        self.spec = Spec(inputs=(), trigger=None, serves=("coverage_plan",))

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        return []  # never called: the core has no trigger

    def handle(self, name: str, request: m.CoveragePlanRequest, now_s: float) -> m.CoveragePlanReply:
        reply = handle(request, self.cfg, preempt=self._newer_waiting)
        log.info("%s: %s %s (%d poses, %.2f s)", request.algorithm, reply.code, reply.message,
                 len(reply.poses), reply.stats.get("compute_time_s", 0.0))
        return reply

    def _newer_waiting(self) -> bool:
        """A newer request the planner would take waits (one it would refuse at once, e.g.
        TOO_LARGE, does not preempt)."""
        if self.ports is None:
            return False
        return any(admissible(req, self.cfg) for req in self.ports.waiting("coverage_plan")
                   if isinstance(req, m.CoveragePlanRequest))

    def invalid(self, name: str, reason: str) -> m.CoveragePlanReply:
        return m.CoveragePlanReply(stamp=0.0, code=m.PlanCode.INVALID_REQUEST, message=reason,
                                   poses=np.zeros((0, 3)))
