"""Process replay: feed a service core the inputs a log holds, at their logged times, and diff what
it outputs against the logged outputs or against reference outputs.

In-process and deterministic: the core runs on the runner's pure ``Loop`` (``common.runner``),
fed every logged sample of its input keys in log order, stepping as the live runner does (a tick
after each trigger sample). Queries the core serves are answered from the logged requests, so
their replies are outputs too. Requests the core makes go to ``LogPorts``: each is answered with
the logged reply of its key (the one whose request equals it, else the next in order), and a
request submitted to run off the loop completes when the replay reaches the logged reply's time,
as it did live.

Live, samples reach a service in an order the log does not fix exactly (threads, congestion), so
a replay of a live log matches the live outputs within tolerances, while a replay of a replay is
exact: the process-replay test tier keeps reference outputs made by this replay and requires the
new ones to be equal, key by key, within the per-key tolerances of ``TOLERANCES``.

``diff(reference, outputs)`` pairs each key's samples in order and reports, per key, how many
agree and the first disagreement (field, both values, the tolerance).
"""

from __future__ import annotations

import dataclasses
import heapq
import logging
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from common import messages as m
from common.runner import Core, Loop, Ports

log = logging.getLogger("covnav.replay")

# Absolute tolerance per output key for replays of a live log (exact replays use 0). The
# localizer's particle filter is seeded but resamples on the order samples arrive.
TOLERANCES: dict[str, float] = {"pose": 0.02, "map_from_odom": 0.02,
                                # the log keeps lidar as range images, within 1 mm
                                "scan": 0.002, "cloud2d": 0.002}
# Fields that hold wall-clock measurements, never compared.
WALL_CLOCK_FIELDS = frozenset({"CoveragePlanReply.stats['compute_time_s']",
                               "CoveragePlanReply.stats['smooth_time_s']"})


@dataclass(frozen=True)
class Sample:
    """One published message: key name, log time (ns; orders the log), the message."""

    name: str
    log_ns: int
    msg: m.Message


@dataclass(frozen=True)
class Exchange:
    """One answered query: the served key, log time (ns) of the reply, request and reply."""

    name: str
    log_ns: int
    request: m.Message
    reply: m.Message


Record = Sample | Exchange


@dataclass
class ReplayResult:
    outputs: list[Record] = field(default_factory=list)  # published samples and answered queries
    steps: int = 0
    inputs_fed: int = 0
    rejects: list[tuple[str, str]] = field(default_factory=list)
    unanswered_requests: list[str] = field(default_factory=list)
    output_keys: tuple[str, ...] = ()  # what the core publishes and serves (its spec)


class LogPorts:
    """``Ports`` answered from a log's exchanges (see the module docstring)."""

    def __init__(self, service: str, exchanges: Iterable[Exchange], *, robot: str = "r1") -> None:
        self.service = service
        self.robot = robot
        self._by_key: dict[str, list[Exchange]] = defaultdict(list)
        for ex in exchanges:
            self._by_key[ex.name].append(ex)
        self._used: set[tuple[str, int]] = set()  # (key, index) of the exchanges given out
        self._pending: list[tuple[int, int, Future]] = []  # (log_ns, order, future) heap
        self._outcomes: dict[int, tuple[bool, Any]] = {}  # id(future) -> (ok, result or error)
        self._order = 0
        self._latest_used_ns = 0
        self.now_ns = 0
        self.unanswered: list[str] = []

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        return self._find(name, msg).reply

    def waiting(self, name: str) -> list[m.Message]:
        """No query waits behind another in a replay: the log holds when each reply went out,
        not when the next request came (a plan preempted live is planned whole here)."""
        return []

    def submit(self, fn: Callable[..., Any], *args: object) -> Future:
        """Run ``fn`` now (its requests read the log) but hand its result over only when the
        replay reaches the log time of the last reply it used."""
        future: Future = Future()
        self._latest_used_ns = self.now_ns
        try:
            result = fn(*args)
            outcome: tuple[bool, Any] = (True, result)
        except Exception as exc:  # the future carries it, as a live worker thread's would
            outcome = (False, exc)
        done_ns = max(self.now_ns, self._latest_used_ns)
        self._order += 1
        heapq.heappush(self._pending, (done_ns, self._order, future))
        self._outcomes[id(future)] = outcome
        return future

    def advance(self, log_ns: int) -> None:
        """The replay reached ``log_ns``: complete the submitted work whose replies came by then."""
        self.now_ns = log_ns
        while self._pending and self._pending[0][0] <= log_ns:
            _, _, future = heapq.heappop(self._pending)
            ok, value = self._outcomes.pop(id(future))
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)

    def _find(self, name: str, msg: m.Message) -> Exchange:
        candidates = [(i, ex) for i, ex in enumerate(self._by_key.get(name, []))
                      if (name, i) not in self._used]
        if not candidates:
            known = self._by_key.get(name)
            if known:  # asked more often than the log says (e.g. the map at start): the last one
                return known[-1]
            self.unanswered.append(name)
            raise ReplayError(f"{self.service} asked {name}, and the log holds no reply to it")
        index, chosen = next(((i, ex) for i, ex in candidates if _same(ex.request, msg)),
                             candidates[0])
        self._used.add((name, index))
        self._latest_used_ns = max(self._latest_used_ns, chosen.log_ns)
        return chosen


class ReplayError(RuntimeError):
    pass


def replay(make_core: Callable[[Ports], Core], records: Iterable[Record], *,
           service: str) -> ReplayResult:
    """Feed ``records`` (log order) to the core ``make_core(ports)`` builds; its outputs."""
    records = sorted(records, key=lambda r: r.log_ns)
    ports = LogPorts(service, (r for r in records if isinstance(r, Exchange)))
    core = make_core(ports)
    loop = Loop(core)
    spec = core.spec
    inputs = {i.name for i in spec.inputs}
    result = ReplayResult(output_keys=(*spec.outputs, *spec.serves))
    for record in records:
        ports.advance(record.log_ns)
        if isinstance(record, Exchange):
            if record.name in spec.serves:
                reply = loop.answer(record.name, record.request)
                result.outputs.append(Exchange(record.name, record.log_ns, record.request, reply))
            continue
        if record.name not in inputs:
            continue
        accept = spec.input(record.name).accept
        if accept is not None and accept(record.msg):
            continue
        loop.offer(record.name, record.msg)
        result.inputs_fed += 1
        if record.name == spec.trigger:
            outputs = loop.tick()
            for name, msg in outputs or ():
                result.outputs.append(Sample(name, record.log_ns, msg))
    result.steps = loop.stats.steps
    result.rejects = loop.rejects
    result.unanswered_requests = ports.unanswered
    close = getattr(core, "close", None)
    if close is not None:
        close()
    return result


# --- diff ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class KeyDiff:
    name: str
    reference: int  # samples in the reference
    replayed: int  # samples the replay produced
    equal: int  # pairs within tolerance
    first: str = ""  # the first disagreement, readable

    @property
    def ok(self) -> bool:
        return self.reference == self.replayed == self.equal


@dataclass(frozen=True)
class Diff:
    keys: tuple[KeyDiff, ...]

    @property
    def ok(self) -> bool:
        return all(k.ok for k in self.keys)

    def report(self) -> str:
        width = max((len(k.name) for k in self.keys), default=4)
        lines = [f"{'key':<{width}}  reference  replayed  equal  verdict"]
        for k in self.keys:
            verdict = "ok" if k.ok else "DIFFERS"
            lines.append(f"{k.name:<{width}}  {k.reference:>9}  {k.replayed:>8}  {k.equal:>5}  "
                         f"{verdict}")
            if k.first:
                lines.append(f"{'':<{width}}  first difference: {k.first}")
        lines.append("replay matches the reference" if self.ok else "replay DIFFERS from the reference")
        return "\n".join(lines)


def diff(reference: Iterable[Record], outputs: Iterable[Record], *,
         tolerances: dict[str, float] | None = None, keys: Iterable[str] | None = None,
         by_stamp: bool = False) -> Diff:
    """Each key's samples paired in order (``by_stamp``: the first unpaired one of the same
    stamp, for a live log whose samples the replay may order differently); numbers agree within
    the key's absolute tolerance."""
    tolerances = {} if tolerances is None else tolerances
    ref_by, out_by = _by_key(reference), _by_key(outputs)
    names = sorted(set(ref_by) | set(out_by)) if keys is None else sorted(keys)
    result = []
    for name in names:
        refs, outs = ref_by.get(name, []), out_by.get(name, [])
        tol = tolerances.get(name, 0.0)
        equal, first = 0, ""
        pairs = _pairs_by_stamp(refs, outs) if by_stamp else zip(refs, outs, strict=False)
        for i, (a, b) in enumerate(pairs):
            why = _differs(a.msg, b.msg, tol, type(a.msg).__name__)
            if why is None:
                equal += 1
            elif not first:
                first = f"#{i} (stamp {a.msg.stamp:.3f}): {why}"
        if not first and len(refs) != len(outs):
            first = f"{len(refs)} samples in the reference, {len(outs)} replayed"
        result.append(KeyDiff(name, len(refs), len(outs), equal, first))
    return Diff(tuple(result))


def _pairs_by_stamp(refs: list[Sample], outs: list[Sample]) -> Iterator[tuple[Sample, Sample]]:
    waiting: dict[float, list[Sample]] = defaultdict(list)
    for out in reversed(outs):
        waiting[out.msg.stamp].append(out)
    for ref in refs:
        same = waiting.get(ref.msg.stamp)
        if same:
            yield ref, same.pop()


def _by_key(records: Iterable[Record]) -> dict[str, list[Sample]]:
    """Samples per key; an answered query counts as a sample of its reply."""
    by: dict[str, list[Sample]] = defaultdict(list)
    for r in records:
        by[r.name].append(Sample(r.name, r.log_ns, r.reply) if isinstance(r, Exchange) else r)
    return by


def _differs(a: Any, b: Any, tol: float, where: str) -> str | None:
    """None when ``a`` and ``b`` agree (numbers within ``tol``), else where and how they differ."""
    if where in WALL_CLOCK_FIELDS:
        return None
    if _real(a) and _real(b):  # a core's numpy scalar and its decoded float are the same number
        a, b = float(a), float(b)
        return None if abs(a - b) <= tol or (a != a and b != b) else f"{where}: {a!r} vs {b!r}"
    if type(a) is not type(b):
        return f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        for f in dataclasses.fields(a):
            why = _differs(getattr(a, f.name), getattr(b, f.name), tol, f"{where}.{f.name}")
            if why is not None:
                return why
        return None
    if isinstance(a, np.ndarray):
        if a.shape != b.shape:
            return f"{where}: shape {a.shape} vs {b.shape}"
        if a.dtype.kind in "fc":
            finite = np.isfinite(a)
            if not np.array_equal(finite, np.isfinite(b)) or \
                    not np.array_equal(a[~finite], b[~finite], equal_nan=True):
                return f"{where}: NaN or inf in other places"
            gap = float(np.max(np.abs(a[finite] - b[finite]))) if finite.any() else 0.0
            return None if gap <= tol else f"{where}: max |diff| {gap:.6g} > {tol:g}"
        return None if np.array_equal(a, b) else f"{where}: arrays differ"
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return f"{where}: {len(a)} items vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            why = _differs(x, y, tol, f"{where}[{i}]")
            if why is not None:
                return why
        return None
    if isinstance(a, dict):
        if a.keys() != b.keys():
            return f"{where}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            why = _differs(a[k], b[k], tol, f"{where}[{k!r}]")
            if why is not None:
                return why
        return None
    if isinstance(a, float) and not isinstance(a, bool):
        return None if abs(a - b) <= tol or (a != a and b != b) else f"{where}: {a!r} vs {b!r}"
    if isinstance(a, Enum):
        return None if a is b else f"{where}: {a.value} vs {b.value}"
    return None if a == b else f"{where}: {a!r} vs {b!r}"


def _real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _same(a: m.Message, b: m.Message) -> bool:
    """Two requests ask the same, stamps aside."""
    return _differs(dataclasses.replace(a, stamp=0.0), dataclasses.replace(b, stamp=0.0), 0.0,
                    "") is None

