"""Sanity of sim-time stamps: which clock samples and message stamps a service may believe.

The simulator owns time and publishes it on covnav/<robot>/sim/clock with an ``epoch`` that names
one run of its clock. Every other service judges what it receives against the latest clock it
accepted (``SimTime``):

- a message stamped more than ``max_ahead_s`` ahead of both that clock and the previous message
  accepted on its key is refused (``check``). The second anchor is there because a process hears
  its keys on different threads: a stream straight from the sim (ground truth, odometry) runs up
  to ~2.5 s of sim time ahead of the clock the same process heard, at ``--speed max`` on a loaded
  machine. A stream is continuous, so it passes on its own sequence; one far-future stamp passes
  neither;
- a clock sample of the same epoch that goes back in time, or jumps forward by more than
  ``max_ahead_s``, is refused (``on_clock``); a sample with a new epoch that does not run ahead
  (stamp at most ``max_ahead_s`` past the current time) is a declared reset and is accepted at
  once: the sim restarted, its time starts again from 0 (and may have run a few seconds before
  this service heard it). A new epoch further ahead is refused like a jump. A run of
  ``confirm_clocks`` refused samples that agree with each other (each within ``max_ahead_s``
  after the one before) re-anchors time: a burst of lost clock samples, a clock source without
  epochs, or a restarted sim first heard after it ran past the margin must not freeze a service
  forever either (under a new epoch, or back by more than the margin, that is a new run);
- until the first clock sample, nothing can be judged and every stamp passes (a service driven
  without the sim, as in unit and process tests).

``restarts`` counts the times time started again (a declared reset, or a re-anchoring back by
more than ``max_ahead_s``): a loop whose state is ordered by stamps (odometry history, a goal's
start) starts that state again when it changes.

``Every`` is the loops' "due once per period" schedule: a stamp that goes back by more than a
period from the one that last made it due re-anchors it, so no single message (nor a reset) can
push a loop's next step into the future.

Pure: no bus, no wall clock, no locks (``common.bus.Node`` serialises the calls). Times are sim
seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class TimeSanityConfig:
    """How far a stamp may run ahead of the sim clock (env ``COVNAV_TIME_<NAME>``)."""

    max_ahead_s: float = field(default=5.0, metadata={"help": (
        "refuse messages stamped more than this ahead of both the latest sim clock and the "
        "previous message on their key, and clock samples jumping further forward. Events "
        "(goals, statuses) are judged by the clock alone, and the clock a process hears lags "
        "the sim by up to ~2.5 s of sim time at --speed max on a loaded machine: 5 s is twice "
        "that. A bad stamp inside the margin costs one loop step (Every re-anchors) or, for a "
        "clock sample, confirm-clocks samples of standstill")})
    confirm_clocks: int = field(default=25, metadata={"help": (
        "this many consecutive refused clock samples that agree with each other re-anchor "
        "time without a declared reset (0.5 s of sim time at 50 Hz)")})

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_ahead_s) and self.max_ahead_s > 0):
            raise ValueError(f"max_ahead_s must be a positive number, got {self.max_ahead_s}")
        if self.confirm_clocks < 1:
            raise ValueError(f"confirm_clocks must be >= 1, got {self.confirm_clocks}")


@dataclass(frozen=True)
class ClockVerdict:
    """``accepted``: the sample is the new time. ``reset``: time restarted or re-anchored.
    ``reason``: why a sample was refused, or what kind of reset it was."""

    accepted: bool
    reset: bool = False
    reason: str = ""


@dataclass
class _Candidate:
    epoch: str
    last_s: float
    count: int


class SimTime:
    """The latest accepted sim clock, and the rules above."""

    def __init__(self, cfg: TimeSanityConfig | None = None) -> None:
        self.cfg = cfg or TimeSanityConfig()
        self.now_s: float | None = None  # None until the first clock sample
        self.epoch: str | None = None
        self.restarts = 0
        self._candidate: _Candidate | None = None
        self._last_s: dict[str, float] = {}  # the last accepted stamp per key

    def on_clock(self, stamp_s: float, epoch: str) -> ClockVerdict:
        """Judge one clock sample; an accepted one becomes the time."""
        if self.now_s is None:
            return self._take(stamp_s, epoch, reset=False, reason="first clock")
        if epoch != self.epoch and stamp_s - self.now_s <= self.cfg.max_ahead_s:
            self.restarts += 1
            self._last_s.clear()  # what the old run still has in flight is judged by the new clock
            return self._take(stamp_s, epoch, reset=True,
                              reason=f"declared reset: epoch {self.epoch!r} -> {epoch!r} at "
                                     f"t={stamp_s:.3f} s (was {self.now_s:.3f} s)")
        step_s = stamp_s - self.now_s
        if epoch == self.epoch and 0.0 <= step_s <= self.cfg.max_ahead_s:
            self._candidate = None
            return self._take(stamp_s, epoch, reset=False, reason="")
        if self._confirms(stamp_s, epoch):
            new_run = epoch != self.epoch or step_s < -self.cfg.max_ahead_s
            if new_run:
                self.restarts += 1
                self._last_s.clear()
            return self._take(stamp_s, epoch, reset=True,
                              reason=f"re-anchored from {self.now_s:.3f} s to {stamp_s:.3f} s "
                                     f"(epoch {epoch!r}) after {self.cfg.confirm_clocks} "
                                     f"consistent samples{': a new run' if new_run else ''}")
        if epoch != self.epoch:
            return ClockVerdict(False, reason=f"clock of a new epoch {epoch!r} at t={stamp_s:.6g} s, "
                                              f"ahead of t={self.now_s:.3f} s: a reset restarts "
                                              "time, it does not jump ahead")
        what = "went back" if step_s < 0 else "jumped ahead"
        return ClockVerdict(False, reason=f"clock {what} {abs(step_s):.3g} s without a reset "
                                          f"(t={self.now_s:.3f} s, epoch {epoch!r}, margin "
                                          f"{self.cfg.max_ahead_s:g} s)")

    def check(self, stamp_s: float, key: str = "") -> str | None:
        """Why a message of ``key`` with this stamp must be dropped, or None to keep it."""
        if self.now_s is None:
            return None
        anchor_s = max(self.now_s, self._last_s.get(key, -math.inf))
        if stamp_s - anchor_s <= self.cfg.max_ahead_s:
            self._last_s[key] = stamp_s
            return None
        return (f"stamp {stamp_s:.6g} s is {stamp_s - self.now_s:.3g} s ahead of the sim clock "
                f"(t={self.now_s:.3f} s, margin {self.cfg.max_ahead_s:g} s)")

    def _confirms(self, stamp_s: float, epoch: str) -> bool:
        """Count a refused sample towards a new timeline; True once enough agree."""
        c = self._candidate
        if c is not None and c.epoch == epoch and 0.0 <= stamp_s - c.last_s <= self.cfg.max_ahead_s:
            c.last_s, c.count = stamp_s, c.count + 1
        else:
            c = self._candidate = _Candidate(epoch, stamp_s, 1)
        return c.count >= self.cfg.confirm_clocks

    def _take(self, stamp_s: float, epoch: str, *, reset: bool, reason: str) -> ClockVerdict:
        self.now_s, self.epoch = stamp_s, epoch
        if reset:
            self._candidate = None
        return ClockVerdict(True, reset=reset, reason=reason)


class Every:
    """Due at most once per ``period_s`` of stamps; re-anchored when stamps go back (see above)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._last_s = -math.inf  # the stamp that last made it due

    def due(self, stamp_s: float) -> bool:
        if self._last_s - self.period_s <= stamp_s < self._last_s + self.period_s:
            return False
        self._last_s = stamp_s
        return True

    def restart(self) -> None:
        """Due at the next stamp, whatever it is."""
        self._last_s = -math.inf
