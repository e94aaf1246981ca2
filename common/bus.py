"""Zenoh plumbing shared by every service: session config, typed publishers, subscribers that only
hand data off to channels, queryables drained by the service loop, and drop counters.

A service's Node judges stamps (``common.timesanity``): it subscribes covnav/<robot>/sim/clock
once, refuses clock samples that jump without a declared reset, and drops any subscribed message
stamped too far ahead of the accepted clock and of its key's previous message, counting and
logging it like any other reject.

Default transport: peer mode listening on 127.0.0.1 only, multicast scouting on the loopback
interface — a demo never talks to the network. ``COVNAV_ZENOH_GROUP`` picks the multicast group:
the demo and the tests give each stack its own, so stacks sharing a host never discover each other.
``--mode client --connect tcp/router:7447`` (or
``COVNAV_ZENOH_MODE`` / ``COVNAV_ZENOH_CONNECT`` / ``COVNAV_ZENOH_LISTEN``) joins a router instead.

``COVNAV_ZENOH_CONFIG`` (``--zenoh-config``) names a zenoh config file (json5) that the options
above are written over: it carries what they do not, such as the TLS certificate a service joins
an access-controlled router with (``deploy/zenoh/``, README "Networked deployment"). A missing or
malformed file, or one that sets ``mode``, ``connect/endpoints`` or ``listen/endpoints`` (the bus
options own those), is a ``BusConfigError``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

import zenoh

from common import messages as m
from common.keys import ALIVE_TEMPLATE, Key, key
from common.timesanity import SimTime, TimeSanityConfig

T = TypeVar("T")


class Sink(Protocol):
    """Where a subscription hands its decoded samples (a channel, or the runner's loop)."""

    def put(self, value: Any, /) -> None: ...


S = TypeVar("S", bound=Sink)

log = logging.getLogger("covnav.bus")

REQUEST_RETRY_S = 0.2


@dataclass(frozen=True)
class BusConfig:
    """Zenoh transport options; ``from_env`` reads the COVNAV_ROBOT / COVNAV_ZENOH_* variables."""

    robot: str = "r1"
    mode: str = "peer"  # peer | client | router
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    multicast_interface: str = "lo"  # "" disables multicast scouting
    # Peers only discover peers of the same multicast group: give each stack its own
    # (COVNAV_ZENOH_GROUP, e.g. 224.0.0.224:17446) and stacks on one host never mix.
    multicast_group: str = "224.0.0.224:7446"
    config_file: str = ""  # a zenoh config (json5) the options above are written over; "" = none


class BusConfigError(ValueError):
    """Bus options zenoh cannot use (e.g. a missing or malformed COVNAV_ZENOH_CONFIG file)."""


def bus_from_env(**overrides: str) -> BusConfig:
    """A BusConfig from the environment (what every service, the demo and tests share)."""
    values = {
        "robot": os.environ.get("COVNAV_ROBOT", BusConfig.robot),
        "mode": os.environ.get("COVNAV_ZENOH_MODE", BusConfig.mode),
        "connect": os.environ.get("COVNAV_ZENOH_CONNECT", ""),
        "listen": os.environ.get("COVNAV_ZENOH_LISTEN", ",".join(BusConfig.listen)),
        "group": os.environ.get("COVNAV_ZENOH_GROUP", BusConfig.multicast_group),
        "config": os.environ.get("COVNAV_ZENOH_CONFIG", BusConfig.config_file),
    }
    values.update(overrides)
    return BusConfig(robot=values["robot"], mode=values["mode"],
                     connect=tuple(e for e in values["connect"].split(",") if e),
                     listen=tuple(e for e in values["listen"].split(",") if e),
                     multicast_interface="lo" if values["mode"] == "peer" else "",
                     multicast_group=values["group"], config_file=values["config"])


def zenoh_config(bus: BusConfig) -> zenoh.Config:
    """The session config: ``bus.config_file`` (if any) with the bus options written over it."""
    conf = load_config_file(bus.config_file) if bus.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(bus.mode))
    if bus.connect:
        conf.insert_json5("connect/endpoints", json.dumps(list(bus.connect)))
    if bus.listen or bus.mode == "router":
        conf.insert_json5("listen/endpoints", json.dumps(list(bus.listen)))
    if bus.multicast_interface and bus.mode == "peer":
        conf.insert_json5("scouting/multicast/enabled", "true")
        conf.insert_json5("scouting/multicast/interface", json.dumps(bus.multicast_interface))
        conf.insert_json5("scouting/multicast/address", json.dumps(bus.multicast_group))
    else:
        conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


BUS_OWNED = ("mode", "connect/endpoints", "listen/endpoints")  # set only by the bus options


def load_config_file(path: str) -> zenoh.Config:
    """The zenoh config in ``path``; BusConfigError if it is missing, malformed, or sets one of
    ``BUS_OWNED`` (which the bus options would silently write over)."""
    if not os.path.isfile(path):
        raise BusConfigError(f"zenoh config file {path}: no such file (COVNAV_ZENOH_CONFIG)")
    try:
        conf = zenoh.Config.from_file(path)
    except zenoh.ZError as exc:
        raise BusConfigError(f"zenoh config file {path}: {exc}") from exc
    defaults = zenoh.Config()
    owned = [k for k in BUS_OWNED if conf.get_json(k) != defaults.get_json(k)]
    if owned:
        raise BusConfigError(f"zenoh config file {path} sets {', '.join(owned)}: set them with "
                             "COVNAV_ZENOH_MODE/CONNECT/LISTEN (or --mode/--connect/--listen)")
    return conf


class Latest(Generic[T]):
    """Latest-value channel: a callback writes, the loop reads the newest (or waits for a new one)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._value: T | None = None
        self._seq = 0
        self._seen = 0

    def put(self, value: T) -> None:
        with self._cond:
            self._value = value
            self._seq += 1
            self._cond.notify_all()

    def peek(self) -> T | None:
        with self._cond:
            return self._value

    def take_new(self, timeout_s: float = 0.0) -> T | None:
        """The newest value if one arrived since the last take, waiting up to ``timeout_s``."""
        with self._cond:
            if self._seq == self._seen and timeout_s > 0:
                self._cond.wait_for(lambda: self._seq != self._seen, timeout=timeout_s)
            if self._seq == self._seen:
                return None
            self._seen = self._seq
            return self._value

    def clear(self) -> None:
        """Forget the value (e.g. one of a run whose sim time has ended): peek gives None until
        the next put."""
        with self._cond:
            self._value = None
            self._seen = self._seq


class Fifo(Generic[T]):
    """Bounded FIFO channel for commands and events (oldest dropped and counted when full)."""

    def __init__(self, maxlen: int = 256) -> None:
        self._cond = threading.Condition()
        self._items: deque[T] = deque()
        self._maxlen = maxlen
        self.overflows = 0

    def put(self, value: T) -> None:
        with self._cond:
            if len(self._items) >= self._maxlen:
                self._items.popleft()
                self.overflows += 1
            self._items.append(value)
            self._cond.notify_all()

    def get(self, timeout_s: float = 0.0) -> T | None:
        with self._cond:
            if not self._items and timeout_s > 0:
                self._cond.wait_for(lambda: bool(self._items), timeout=timeout_s)
            return self._items.popleft() if self._items else None

    def drain(self) -> list[T]:
        with self._cond:
            items = list(self._items)
            self._items.clear()
            return items

    def snapshot(self) -> list[T]:
        """The items waiting, oldest first, left in place."""
        with self._cond:
            return list(self._items)


@dataclass
class DropCounter:
    """Counts rejected payloads per key; logs the first at once, then at most one line per key
    per ``LOG_EVERY_S`` with how many came since (a monotonic clock: this paces lines for people,
    it is no robot time)."""

    service: str
    counts: dict[str, int] = field(default_factory=dict)
    _logged: dict[str, tuple[float, int]] = field(default_factory=dict)  # where -> (when, count)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    LOG_EVERY_S = 1.0

    def reject(self, where: str, reason: str) -> None:
        now = time.monotonic()
        with self._lock:
            n = self.counts.get(where, 0) + 1
            self.counts[where] = n
            last_s, last_n = self._logged.get(where, (-math.inf, 0))
            if now - last_s < self.LOG_EVERY_S:
                return
            self._logged[where] = (now, n)
        if n == 1:
            log.warning("%s: dropped payload on %s: %s", self.service, where, reason)
        else:
            log.warning("%s: dropped %d more payloads on %s (%d so far), the last: %s",
                        self.service, n - last_n, where, n, reason)

    @property
    def total(self) -> int:
        return sum(self.counts.values())


class Node:
    """One service's session: everything declared up front, closed on exit.

    ``time``: judge the stamps of everything subscribed against the sim clock (services do;
    tools and tests that only watch the bus pass None).
    """

    def __init__(self, service: str, bus: BusConfig, *, announce: bool = True,
                 time: TimeSanityConfig | None = None) -> None:
        self.service = service
        self.bus = bus
        self.drops = DropCounter(service)
        self.sim_time = SimTime(time) if time is not None else None
        self._time_lock = threading.Lock()
        self._clock_sinks: list[Sink] = []
        self._clock_watched = False
        self.session = zenoh.open(zenoh_config(bus))
        self._declared: list = []
        self.queryables: dict[str, Queryable] = {}  # by key name, as declared
        self._query_log: Publisher | None = None
        self._requests = ThreadPoolExecutor(max_workers=2, thread_name_prefix=f"{service}-req")
        if announce:
            self.announce()

    def announce(self) -> None:
        """Declare this service's liveliness token: call once everything is declared, so that
        "alive" means "answering"."""
        token_key = ALIVE_TEMPLATE.format(robot=self.bus.robot, service=self.service)
        self._declared.append(self.session.liveliness().declare_token(token_key))

    def expr(self, name: str) -> str:
        return key(name).expr(self.bus.robot)

    # --- publish / subscribe ---------------------------------------------------------------------

    def publisher(self, name: str) -> Publisher:
        k = key(name)
        congestion = zenoh.CongestionControl.BLOCK if k.reliable else zenoh.CongestionControl.DROP
        pub = self.session.declare_publisher(k.expr(self.bus.robot), congestion_control=congestion)
        self._declared.append(pub)
        return Publisher(k, pub)

    def subscribe(self, name: str, sink: S, accept: Callable[[Any], str | None] | None = None,
                  *, check_stamps: bool = True) -> S:
        """Decode each sample of ``name`` into ``sink``; rejects are counted, never raised.

        ``accept`` may return a reason string to reject a message that decodes but is unusable.
        With time sanity on (and ``check_stamps``), messages stamped too far ahead of the sim
        clock are rejected too, and a "clock" sink gets only the clock samples accepted as time.
        """
        k = key(name)
        judged = self.sim_time is not None and check_stamps
        if judged:
            self._watch_clock()
            if name == "clock":
                assert accept is None, "the clock is judged by time sanity alone"
                self._clock_sinks.append(sink)
                return sink

        def on_sample(sample: zenoh.Sample) -> None:
            if len(sample.payload) > k.max_bytes:
                self.drops.reject(k.name, f"payload of {len(sample.payload)} bytes, more than "
                                  f"the key's {k.max_bytes}")
                return
            try:
                msg = m.decode(sample.payload.to_bytes(), k.message)
            except m.MessageError as exc:
                self.drops.reject(k.name, str(exc))
                return
            if judged and not self.judge(k.name, msg):
                return
            reason = accept(msg) if accept else None
            if reason:
                self.drops.reject(k.name, reason)
                return
            sink.put(msg)

        self._declared.append(self.session.declare_subscriber(k.expr(self.bus.robot), on_sample))
        return sink

    def judge(self, name: str, msg: m.Message) -> bool:
        """Time sanity for one decoded message of key ``name``: False (counted, logged) to drop
        it. A Clock updates the time; anything else is checked against it."""
        if self.sim_time is None:
            return True
        with self._time_lock:
            if isinstance(msg, m.Clock):
                verdict = self.sim_time.on_clock(msg.stamp, msg.epoch)
                reason = "" if verdict.accepted else verdict.reason
            else:
                verdict, reason = None, self.sim_time.check(msg.stamp, name) or ""
        if verdict is not None and verdict.reset:
            log.warning("%s: sim clock %s", self.service, verdict.reason)
        if reason:
            self.drops.reject(f"{name}/stamp", reason)
            return False
        return True

    @property
    def time_restarts(self) -> int:
        """How many times sim time started again (``SimTime.restarts``; 0 without time sanity)."""
        return self.sim_time.restarts if self.sim_time is not None else 0

    def _watch_clock(self) -> None:
        """Subscribe the clock once: it feeds the time sanity and the service's clock sinks."""
        if self._clock_watched:
            return
        self._clock_watched = True
        k = key("clock")

        def on_clock(sample: zenoh.Sample) -> None:
            try:
                msg = m.decode(sample.payload.to_bytes(), m.Clock)
            except m.MessageError as exc:
                self.drops.reject(k.name, str(exc))
                return
            if self.judge(k.name, msg):
                for sink in self._clock_sinks:
                    sink.put(msg)

        self._declared.append(self.session.declare_subscriber(k.expr(self.bus.robot), on_clock))

    # --- request / reply -------------------------------------------------------------------------

    def queryable(self, name: str) -> Queryable:
        k = key(name)
        pending: Fifo[Arrived] = Fifo(64)
        if self._query_log is None:
            self._query_log = self.publisher("query_log")
        queryable = self.queryables[name] = Queryable(k, pending, self.drops, self._record_query)
        self._declared.append(self.session.declare_queryable(k.expr(self.bus.robot),
                                                             queryable.arrive))
        return queryable

    def _record_query(self, k: Key, request: bytes, reply_stamp_s: float, reply: bytes) -> None:
        """Publish one QueryRecord (``query_log``) for an answered query; counted, never raised."""
        now_s = self.sim_time.now_s if self.sim_time is not None else None
        record = m.QueryRecord(stamp=reply_stamp_s if now_s is None else now_s,
                               service=self.service, key=k.name, request=request, reply=reply)
        try:
            assert self._query_log is not None
            self._query_log.put(record)
        except zenoh.ZError as exc:
            self.drops.reject("query_log", f"not published: {exc}")

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        """Send a query and return the first decoded reply; raises RequestError.

        A query that no queryable matches returns at once, so it is re-sent until ``timeout_s``
        (wall clock: this is transport, not robot time) to ride out a service that is starting.
        """
        k = key(name)
        assert k.reply is not None, f"{name} is not a queryable"
        payload = m.encode(msg)
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            replies = self.session.get(k.expr(self.bus.robot), payload=payload,
                                       timeout=max(remaining, 0.05))
            for reply in replies:
                if reply.ok is None:
                    continue
                if len(reply.ok.payload) > k.max_bytes:
                    raise RequestError(f"{name}: reply of {len(reply.ok.payload)} bytes, more "
                                       f"than the key's {k.max_bytes}")
                try:
                    return m.decode(reply.ok.payload.to_bytes(), k.reply)
                except m.MessageError as exc:
                    raise RequestError(f"{name}: undecodable reply: {exc}") from exc
            if time.monotonic() + REQUEST_RETRY_S >= deadline:
                raise RequestError(f"{name}: no reply within {timeout_s:.1f} s (is the service running?)")
            time.sleep(REQUEST_RETRY_S)

    def submit(self, fn: Callable[..., T], *args: object) -> Future:
        """Run ``fn`` (typically a chain of requests) on a worker thread; the future holds its
        result or its exception, so a loop can poll instead of blocking."""
        return self._requests.submit(fn, *args)

    def watch_alive(self, on_change: Callable[[frozenset[str]], None]) -> None:
        """Call ``on_change`` with the set of live services (liveliness tokens) at every change,
        starting with the tokens already up."""
        prefix = ALIVE_TEMPLATE.format(robot=self.bus.robot, service="")
        alive: set[str] = set()
        lock = threading.Lock()

        def on_token(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr)[len(prefix):]
            with lock:
                if sample.kind == zenoh.SampleKind.DELETE:
                    alive.discard(name)
                else:
                    alive.add(name)
                snapshot = frozenset(alive)
            on_change(snapshot)

        self._declared.append(self.session.liveliness().declare_subscriber(
            prefix + "*", on_token, history=True))

    def alive_services(self) -> set[str]:
        """Names of the services whose liveliness tokens are visible now."""
        prefix = ALIVE_TEMPLATE.format(robot=self.bus.robot, service="")
        names = set()
        for reply in self.session.liveliness().get(prefix + "*", timeout=1.0):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr)[len(prefix):])
        return names

    def close(self) -> None:
        self._requests.shutdown(wait=False, cancel_futures=True)
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass
        self._declared.clear()
        self.session.close()

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RequestError(RuntimeError):
    pass


class Publisher:
    def __init__(self, k: Key, pub: zenoh.Publisher) -> None:
        self.key = k
        self._pub = pub

    def put(self, msg: m.Message) -> None:
        assert isinstance(msg, self.key.message), f"{self.key.name} carries {self.key.message.__name__}"
        self._pub.put(m.encode(msg))


@dataclass(frozen=True)
class Arrived:
    """A query as its callback received it: decoded there (as subscriptions decode samples), so
    that the loop knows which waiting queries are real requests. ``request`` None: refused,
    ``error`` says why; ``payload`` is b"" when it was refused unread for its size."""

    query: zenoh.Query
    payload: bytes
    request: m.Message | None
    error: str = ""


class Queryable:
    """Queries wait in a FIFO (the callback decodes and hands them off); the loop answers them,
    and ``record`` is told of each answer (the Node publishes it as a QueryRecord)."""

    def __init__(self, k: Key, pending: Fifo[Arrived], drops: DropCounter,
                 record: Callable[[Key, bytes, float, bytes], None]) -> None:
        self.key = k
        self._pending = pending
        self._drops = drops
        self._record = record

    def arrive(self, query: zenoh.Query) -> None:
        """The Zenoh callback: decode, then queue."""
        size = len(query.payload) if query.payload is not None else 0
        if size > self.key.max_bytes:
            reason = f"request of {size} bytes, more than the key's {self.key.max_bytes}"
            self._pending.put(Arrived(query, b"", None, reason))
            return
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            self._pending.put(Arrived(query, payload, m.decode(payload, self.key.message)))
        except m.MessageError as exc:
            self._pending.put(Arrived(query, payload, None, str(exc)))

    def waiting_requests(self) -> list[m.Message]:
        """The valid requests waiting, oldest first."""
        return [a.request for a in self._pending.snapshot() if a.request is not None]

    def poll(self, handler: Callable[[Any], m.Message],
             on_invalid: Callable[[str], m.Message], timeout_s: float = 0.0) -> int:
        """Answer waiting queries (waiting up to ``timeout_s`` for the first); returns the count.

        ``handler`` gets each decoded request; refused ones are answered ``on_invalid(reason)``.
        """
        answered = 0
        arrived = self._pending.get(timeout_s)
        while arrived is not None:
            if arrived.request is None:
                self._drops.reject(self.key.name, arrived.error)
                reply = on_invalid(arrived.error)
            else:
                reply = handler(arrived.request)
            payload = m.encode(reply)
            arrived.query.reply(arrived.query.key_expr, payload)
            arrived.query.drop()
            self._record(self.key, arrived.payload, reply.stamp, payload)
            answered += 1
            arrived = self._pending.get()
        return answered
