"""The one service loop: a pure core fed by a runner that knows each input's key, rate and age.

A service is a *core*: an object with

- ``spec``: a ``Spec`` naming its inputs (registry keys, each latest-value or queued, with the age
  past which it is stale), the keys it publishes, the queryables it serves, the input whose new
  samples wake it (the *trigger*, whose stamps are the core's time) and the sim-time rate it
  steps at;
- ``step(now_s, inputs) -> list[Out]``: one tick, given the ``Inputs`` snapshot, returning the
  messages to publish as ``(key name, message)`` pairs;
- ``handle(name, request, now_s) -> reply``: answer one query of a served key (optional when
  ``spec.serves`` is empty);
- optionally ``close()``, called once on the way out (save state).

A core imports no Zenoh and reads no wall clock, so a unit test ticks it with fake inputs and
``covnav replay`` feeds it a log. Requests a core makes (the executive asks the planner; the
tracker asks for the map at start) go through the ``Ports`` it is built with: live, a Zenoh
request on a worker thread; in a replay, the reply the log holds.

``Loop`` is the pure driver both share: ``offer(name, msg)`` hands it one decoded input sample,
``tick()`` runs the core when the trigger has news and the rate says it is due, ``answer(name,
request)`` serves one query. ``LiveLoop`` wires a ``Loop`` to a ``Node``: subscription callbacks
only hand samples to it under one lock (and wake the loop), the loop thread answers queries
(outside that lock, so a handler may make a blocking request), ticks and publishes. ``run_core``
is what a service's ``main`` calls.

Staleness follows openpilot's SubMaster: an input is *fresh* while ``now_s - stamp`` is within
its ``max_age_s`` (by default ``STALE_PERIODS`` periods of the registry rate; keys sent on event
never go stale) and *ok* when fresh and, for messages that carry one, ``valid``. Lag: a core paced
at ``rate_hz`` is late when a step comes more than ``LATE_PERIODS`` periods of sim time after the
one before; a core that steps at every trigger sample lags when a sample is replaced before the
loop took it. A warning says how often, at most once per ``LAG_WARN_EVERY_S`` of sim time.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Protocol

from common import messages as m
from common.bus import Node
from common.bus import RequestError as RequestError  # what Ports.request raises, for the cores
from common.keys import key
from common.service import run
from common.timesanity import Every

log = logging.getLogger("covnav.runner")

STALE_PERIODS = 5.0  # an input is stale after this many periods of its registry rate
LAG_WARN_EVERY_S = 10.0  # sim seconds between lag warnings
LATE_PERIODS = 1.5  # a paced step this many periods after the one before is late

Out = tuple[str, m.Message]


@dataclass(frozen=True)
class Input:
    """One subscribed key.

    ``queue`` 0 keeps the newest sample only; N > 0 keeps every sample, up to N between two
    steps (the oldest dropped and counted beyond). ``max_age_s`` None: ``STALE_PERIODS`` periods
    of the key's registry rate (never stale for keys sent on event); 0: never stale.
    ``accept`` may return a reason to reject a sample that decodes but is unusable (counted).
    """

    name: str
    queue: int = 0
    max_age_s: float | None = None
    accept: Callable[[Any], str | None] | None = None

    def age_limit_s(self) -> float:
        if self.max_age_s is not None:
            return self.max_age_s if self.max_age_s > 0 else float("inf")
        rate_hz = key(self.name).rate_hz
        return STALE_PERIODS / rate_hz if rate_hz > 0 else float("inf")


@dataclass(frozen=True)
class Spec:
    """What a core reads, writes and serves, and how it is paced.

    ``trigger``: the input whose new samples wake the loop; the newest one's stamp is ``now_s``.
    None: the core serves only (no inputs, outputs or steps; queries are answered as they come,
    at ``now_s`` 0), as the coverage planner does.
    ``wakes``: other inputs whose new samples step the core at once too, at the trigger's latest
    stamp and whatever the rate (perception: paced by the clock, a lidar revolution processed as
    it comes); none of them steps it before the trigger's first sample.
    ``rate_hz``: step at most this often in sim time (0: at every trigger sample taken).
    """

    inputs: tuple[Input, ...]
    trigger: str | None
    outputs: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()
    rate_hz: float = 0.0
    wakes: tuple[str, ...] = ()
    watch_alive: bool = False  # Inputs.alive: the services whose liveliness tokens are up

    def __post_init__(self) -> None:
        names = [i.name for i in self.inputs]
        if len(set(names)) != len(names):
            raise ValueError(f"an input is listed twice: {names}")
        if self.trigger is None:
            if names or self.outputs or not self.serves or self.rate_hz:
                raise ValueError("a core without a trigger serves only: queryables, no inputs, "
                                 "outputs or rate")
        elif self.trigger not in names:
            raise ValueError(f"trigger {self.trigger!r} is not an input ({names})")
        if not set(self.wakes) <= set(names) - {self.trigger}:
            raise ValueError(f"wakes {self.wakes} must be inputs other than the trigger ({names})")
        for name in (*names, *self.outputs, *self.serves):
            key(name)  # KeyError for a key the registry lacks
        for name in self.serves:
            if key(name).reply is None:
                raise ValueError(f"{name} is not a queryable")
        if self.rate_hz < 0:
            raise ValueError(f"rate_hz must be >= 0, got {self.rate_hz}")

    def input(self, name: str) -> Input:
        for spec in self.inputs:
            if spec.name == name:
                return spec
        raise KeyError(name)


class Core(Protocol):
    spec: Spec

    def step(self, now_s: float, inputs: Inputs) -> list[Out]: ...


class Ports(Protocol):
    """Requests a core makes. Live: Zenoh queries; in a replay: the logged replies."""

    service: str
    robot: str  # the robot id (per-robot file names, such as the tracker's saved state)

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        """Blocking, raises ``RequestError``: for start-up (the map), worker threads and a
        handler that must know an answer before it replies (the executive's start)."""
        ...

    def submit(self, fn: Callable[..., Any], *args: object) -> Future:
        """Run ``fn`` (typically a chain of ``request`` calls) off the loop thread."""
        ...

    def waiting(self, name: str) -> list[m.Message]:
        """The valid requests of the served key ``name`` waiting behind the one being answered,
        oldest first (a handler may drop long work for a newer request)."""
        ...


class Inputs:
    """What one step sees: the newest sample of every input, the samples new since the last
    step, and each input's age against ``now_s``."""

    def __init__(self, now_s: float, spec: Spec, latest: dict[str, m.Message],
                 new: dict[str, list[m.Message]]) -> None:
        self.now_s = now_s
        self._spec = spec
        self._latest = latest
        self._new = new
        self.rejects: list[tuple[str, str]] = []
        self.alive: frozenset[str] | None = None  # with Spec.watch_alive: the live services

    def reject(self, where: str, reason: str) -> None:
        """Count an input the core refused (the runner logs and counts it like a bad payload)."""
        self.rejects.append((where, reason))

    def latest(self, name: str) -> Any:
        """The newest sample ever taken of ``name`` (stale or not), or None."""
        self._spec.input(name)
        return self._latest.get(name)

    def new(self, name: str) -> list[Any]:
        """The samples of ``name`` that arrived since the last step, oldest first (a latest-value
        input gives at most its newest)."""
        self._spec.input(name)
        return self._new.get(name, [])

    def age_s(self, name: str) -> float:
        """Sim seconds since the newest sample's stamp (inf before the first)."""
        msg = self.latest(name)
        return float("inf") if msg is None else self.now_s - msg.stamp

    def fresh(self, name: str) -> bool:
        """A sample arrived, and it is not older than the input's age limit (nor from the future
        of ``now_s`` by more than that: a sample of a run whose time went back)."""
        if self.latest(name) is None:
            return False
        age = self.age_s(name)
        limit = self._spec.input(name).age_limit_s()
        return -limit <= age <= limit

    def ok(self, name: str) -> bool:
        """Fresh, and ``valid`` for messages that carry the flag."""
        return self.fresh(name) and bool(getattr(self.latest(name), "valid", True))


@dataclass
class LoopStats:
    steps: int = 0
    skipped_triggers: int = 0  # trigger samples replaced before a step took them
    late_steps: int = 0  # paced steps later than LATE_PERIODS periods after the one before
    overflows: dict[str, int] = field(default_factory=dict)  # queued samples dropped, per input


class Loop:
    """The pure driver of one core (no bus, no locks, no wall clock): the live runner and the
    replay both feed it samples and run its ticks."""

    def __init__(self, core: Core) -> None:
        self.core = core
        self.spec = core.spec
        if self.spec.serves and not (hasattr(core, "handle") and hasattr(core, "invalid")):
            raise TypeError(f"{type(core).__name__} serves {self.spec.serves}: it needs "
                            f"handle(name, request, now_s) and invalid(name, reason)")
        self.stats = LoopStats()
        self._latest: dict[str, m.Message] = {}
        self._new: dict[str, deque[m.Message]] = {
            i.name: deque(maxlen=i.queue if i.queue > 0 else 1) for i in self.spec.inputs}
        self._due = Every(1.0 / self.spec.rate_hz) if self.spec.rate_hz > 0 else None
        self._lag_warn = Every(LAG_WARN_EVERY_S)
        self._lag_warned = 0
        self._last_step_s: float | None = None
        self.rejects: list[tuple[str, str]] = []  # (where, reason) the core refused; the owner drains
        self.alive: frozenset[str] | None = None  # set by the owner (Spec.watch_alive)

    def offer(self, name: str, msg: m.Message) -> None:
        """One decoded, accepted sample of input ``name``."""
        pending = self._new[name]
        if pending.maxlen is not None and len(pending) == pending.maxlen:
            if name == self.spec.trigger:
                self.stats.skipped_triggers += 1
            if self.spec.input(name).queue > 0:
                self.stats.overflows[name] = self.stats.overflows.get(name, 0) + 1
        pending.append(msg)
        self._latest[name] = msg

    @property
    def triggered(self) -> bool:
        return self.spec.trigger is not None and (
            bool(self._new[self.spec.trigger]) or self._woken())

    def _woken(self) -> bool:
        return self.spec.trigger in self._latest and any(self._new[w] for w in self.spec.wakes)

    def tick(self) -> list[Out] | None:
        """Step the core if the trigger has news and the rate says it is due, or a wake input
        has news; None otherwise (the trigger's news is taken either way)."""
        trigger = self.spec.trigger
        if trigger is None:
            return None
        woken = self._woken()
        if not woken and not self._new[trigger]:
            return None
        now_s = self._latest[trigger].stamp
        due = bool(self._new[trigger]) and (self._due is None or self._due.due(now_s))
        if not (due or woken):
            self._new[trigger].clear()
            return None
        new = {name: list(q) for name, q in self._new.items() if q}
        for q in self._new.values():
            q.clear()
        inputs = Inputs(now_s, self.spec, dict(self._latest), new)
        inputs.alive = self.alive
        outputs = list(self.core.step(now_s, inputs))
        self.rejects.extend(inputs.rejects)
        self.stats.steps += 1
        for name, msg in outputs:
            self._check_output(name, msg)
        self._note_lag(now_s)
        return outputs

    def now_s(self) -> float:
        """The trigger's latest stamp (0 before the first): the time a query is answered at."""
        latest = self._latest.get(self.spec.trigger) if self.spec.trigger is not None else None
        return latest.stamp if latest is not None else 0.0

    def answer(self, name: str, request: m.Message, now_s: float | None = None) -> m.Message:
        """The core's reply to one query of a served key (``now_s``: the trigger's latest stamp)."""
        if name not in self.spec.serves:
            raise KeyError(f"{name} is not served by this core")
        if now_s is None:
            now_s = self.now_s()
        reply = self.core.handle(name, request, now_s)  # type: ignore[attr-defined]
        expected = key(name).reply
        assert expected is not None and isinstance(reply, expected), \
            f"{name} replies {expected}, the core gave {type(reply).__name__}"
        return reply

    def invalid(self, name: str, reason: str) -> m.Message:
        """The core's reply to a query of ``name`` that did not decode."""
        reply: m.Message = self.core.invalid(name, reason)  # type: ignore[attr-defined]
        return reply

    def forget(self) -> None:
        """Drop every held sample (sim time started again: they belong to the old run)."""
        self._latest.clear()
        for q in self._new.values():
            q.clear()
        if self._due is not None:
            self._due.restart()

    def _check_output(self, name: str, msg: m.Message) -> None:
        if name not in self.spec.outputs:
            raise KeyError(f"the core published {name!r}, not among its outputs {self.spec.outputs}")
        expected = key(name).message
        if not isinstance(msg, expected):
            raise TypeError(f"{name} carries {expected.__name__}, the core gave {type(msg).__name__}")

    def _note_lag(self, now_s: float) -> None:
        rate_hz = self.spec.rate_hz
        last, self._last_step_s = self._last_step_s, now_s
        if rate_hz > 0:
            if last is not None and 0.0 < now_s - last > LATE_PERIODS / rate_hz:
                self.stats.late_steps += 1
            lag, what = self.stats.late_steps, f"steps later than {LATE_PERIODS:g} periods"
        else:
            lag, what = self.stats.skipped_triggers, f"{self.spec.trigger} samples not stepped on"
        if lag > self._lag_warned and self._lag_warn.due(now_s):
            log.warning("lagging: %d %s since the last warning (%d in all)",
                        lag - self._lag_warned, what, lag)
            self._lag_warned = lag


class _Sink:
    """Hands one input's samples to the loop under the shared lock, and wakes it on a trigger."""

    def __init__(self, live: LiveLoop, name: str) -> None:
        self._live, self._name = live, name

    def put(self, msg: m.Message) -> None:
        self._live.offer(self._name, msg)


class NodePorts:
    """``Ports`` on a live Node."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.service = node.service
        self.robot = node.bus.robot

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        return self.node.request(name, msg, timeout_s=timeout_s)

    def submit(self, fn: Callable[..., Any], *args: object) -> Future:
        return self.node.submit(fn, *args)

    def waiting(self, name: str) -> list[m.Message]:
        queryable = self.node.queryables.get(name)
        return queryable.waiting_requests() if queryable is not None else []


class LiveLoop:
    """A ``Loop`` on a Node: subscribes the spec's inputs, serves its queryables, publishes what
    the core returns. ``step(timeout_s)`` is one turn of ``common.service.run``'s loop."""

    def __init__(self, node: Node, core: Core) -> None:
        self.node = node
        self.loop = Loop(core)
        self._cond = threading.Condition()
        self._restarts = node.time_restarts
        self.faults = 0  # exceptions a step or a handler raised (logged, counted, survived)
        spec = core.spec
        for item in spec.inputs:
            node.subscribe(item.name, _Sink(self, item.name), accept=item.accept)
        self._publishers = {name: node.publisher(name) for name in spec.outputs}
        self._queryables = {name: node.queryable(name) for name in spec.serves}
        if spec.watch_alive:
            node.watch_alive(self._on_alive)

    def _on_alive(self, services: frozenset[str]) -> None:
        with self._cond:
            self.loop.alive = services

    def offer(self, name: str, msg: m.Message) -> None:
        with self._cond:
            self.loop.offer(name, msg)
            if name == self.loop.spec.trigger or name in self.loop.spec.wakes:
                self._cond.notify_all()

    def step(self, timeout_s: float) -> bool:
        if self.loop.spec.trigger is None:
            return self._serve(timeout_s)
        for name, queryable in self._queryables.items():
            queryable.poll(partial(self._answer, name), partial(self._invalid, name))
        with self._cond:
            if not self.loop.triggered:
                self._cond.wait_for(lambda: self.loop.triggered, timeout=timeout_s)
            if self.node.time_restarts != self._restarts:
                self._restarts = self.node.time_restarts
                log.info("sim time started again: the held inputs are dropped")
                self.loop.forget()
                self._restart_core()
                return False
            try:
                outputs = self.loop.tick()
            except Exception as exc:  # one bad step must not take the service down
                self._fault("step", exc)
                return False
            rejects, self.loop.rejects = self.loop.rejects, []
        for where, reason in rejects:
            self.node.drops.reject(where, reason)
        if outputs is None:
            return False
        for name, msg in outputs:
            self._publishers[name].put(msg)
        return True

    def _serve(self, timeout_s: float) -> bool:
        """A serve-only core's turn: answer queries, waiting up to ``timeout_s`` for the first;
        productive when one was answered."""
        answered = 0
        for name, queryable in self._queryables.items():
            answered += queryable.poll(partial(self._answer, name), partial(self._invalid, name),
                                       0.0 if answered else timeout_s)
        return answered > 0

    def close(self) -> None:
        close = getattr(self.loop.core, "close", None)
        if close is not None:
            close()
        stats = self.loop.stats
        log.info("%d steps (%d late); %d %s samples not stepped on; queue overflows %s",
                 stats.steps, stats.late_steps, stats.skipped_triggers, self.loop.spec.trigger,
                 stats.overflows or "none")

    def _answer(self, name: str, request: m.Message) -> m.Message:
        # on the loop thread, like the steps, but outside the lock: a handler that makes a request
        # (the executive's start resets the tracker) must not hold up the subscription callbacks
        with self._cond:
            now_s = self.loop.now_s()
        try:
            return self.loop.answer(name, request, now_s)
        except Exception as exc:  # a core bug must cost one reply, not the service
            self._fault(name, exc)
            return self.loop.invalid(name, f"internal error: {type(exc).__name__}: {exc}")

    def _fault(self, where: str, exc: Exception) -> None:
        self.faults += 1
        if self.faults == 1 or self.faults % 100 == 0:
            log.exception("%s: %s raised (%d faults so far); the service goes on", self.node.service,
                          where, self.faults, exc_info=exc)

    def _invalid(self, name: str, reason: str) -> m.Message:
        return self.loop.invalid(name, reason)

    def _restart_core(self) -> None:
        restart = getattr(self.loop.core, "on_time_restart", None)
        if restart is not None:
            restart()


def run_core(service: str, config_cls: Any, make_core: Callable[[Any, Ports], Core],
             argv: list[str] | None = None, description: str = "") -> int:
    """A service's whole ``main``: parse its config, build the core, run it on the bus."""

    def make_loop(node: Node, cfg: Any) -> LiveLoop:
        return LiveLoop(node, make_core(cfg, NodePorts(node)))

    return run(service, config_cls, make_loop, argv, description=description)


def outputs_of(pairs: Iterable[Out | None]) -> list[Out]:
    """The pairs that are not None (cores build their output lists with conditionals)."""
    return [p for p in pairs if p is not None]
