"""A plan's CPU-time budget, and its preemption by a newer request.

``CpuBudget(seconds, preempt=...)`` around a plan raises ``PlanningTimeout`` once the process has
spent ``seconds`` of CPU time on it, and ``Preempted`` as soon as ``preempt()`` says a newer
request is waiting; both are checked every ``check_s`` of CPU time by a SIGPROF interval timer
(``setitimer(ITIMER_PROF)``). CPU time, not wall time, so that other load on a shared machine
does not turn slow plans into timeouts. The exceptions land between Python bytecodes: a long C
call (a scipy graph search) finishes first. Main thread only (signals are delivered there); a
no-op elsewhere or without ``setitimer``, so cores stay usable in tests and replays.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from types import FrameType

from services.cpp_planner.problem import PlanningError, PlanningTimeout


class Preempted(PlanningError):
    code = "PREEMPTED"


class CpuBudget:
    def __init__(self, seconds: float, *, preempt: Callable[[], bool] | None = None,
                 check_s: float = 0.05) -> None:
        self.seconds = seconds
        self.preempt = preempt
        self.check_s = min(check_s, seconds) if seconds > 0 else check_s
        self.active = hasattr(signal, "setitimer") and \
            threading.current_thread() is threading.main_thread()
        self._start_s = 0.0
        self._previous: object = None

    def __enter__(self) -> CpuBudget:
        if self.active:
            self._start_s = time.process_time()
            self._previous = signal.signal(signal.SIGPROF, self._check)
            signal.setitimer(signal.ITIMER_PROF, self.check_s, self.check_s)
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self.active:
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.signal(signal.SIGPROF, self._previous)  # type: ignore[arg-type]

    def _check(self, signum: int, frame: FrameType | None) -> None:
        if self.seconds > 0 and time.process_time() - self._start_s >= self.seconds:
            signal.setitimer(signal.ITIMER_PROF, 0)
            raise PlanningTimeout(f"no plan within {self.seconds:g} s of CPU time")
        if self.preempt is not None and self.preempt():
            signal.setitimer(signal.ITIMER_PROF, 0)
            raise Preempted("a newer plan request came while this one was planned")
