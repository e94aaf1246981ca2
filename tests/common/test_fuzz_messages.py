"""Property-based fuzzing of the wire format (hypothesis, fixed seed, bounded examples).

For every message type:
- a valid message, drawn field by field from its declared types, survives encode/decode;
- any byte string decodes to a valid message or raises ``MessageError`` — nothing else;
- a valid encoding with one field replaced by an arbitrary msgpack value, an unknown field added
  or a field removed does the same, and what decodes re-encodes to an equal message.
Then every core on the runner (``common.cores``) is fed messages that pass validation
(including PNG fields that only carry the signature) on every input, and must not raise.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from concurrent.futures import Future
from enum import Enum
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from common import cores
from common import messages as m
from common.grid import encode_png
from common.keys import key
from common.runner import Loop

FUZZ = settings(max_examples=25, derandomize=True, deadline=None,
                suppress_health_check=list(HealthCheck))
TYPES = m.all_message_types()

PNGS = st.sampled_from([
    encode_png(np.eye(4, dtype=bool)),
    encode_png(np.ones((40, 60), dtype=bool)),
    m.PNG_SIGNATURE,  # the signature alone: passes decode, is no image
    m.PNG_SIGNATURE + b"\x00garbage" * 3,
])
FLOATS = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
ANY_MSGPACK = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats() | st.text(max_size=8) | st.binary(max_size=16),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner,
                                                                max_size=4),
    max_leaves=12)


def value_strategy(hint: Any, meta: typing.Mapping[str, Any]) -> st.SearchStrategy[Any]:
    """Values of one field that the validator must accept."""
    if meta.get("png"):
        return (st.just(b"") | PNGS) if not meta.get("required") else PNGS
    if meta.get("dtype"):
        return array_strategy(meta)
    low = meta.get("low")
    if hint is float:
        if low is not None:
            return st.floats(min_value=low, max_value=1e4, exclude_min=meta["strict"],
                             allow_nan=False)
        return FLOATS | st.just(math.nan) if meta.get("nonfinite") else FLOATS
    if hint is int:
        return st.integers(min_value=low if low is not None else -(2**40), max_value=2**40)
    if hint is bool:
        return st.booleans()
    if hint is str:
        return st.text(max_size=12)
    if hint is bytes:
        return st.binary(max_size=32)
    if isinstance(hint, type) and issubclass(hint, Enum):
        return st.sampled_from(list(hint))
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return record_strategy(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return st.lists(FLOATS, max_size=4).map(tuple)
        return st.tuples(*[FLOATS for _ in args])
    if origin is list:
        return st.lists(value_strategy(args[0], {}), max_size=3)
    if origin is dict:
        return st.dictionaries(value_strategy(args[0], {}), value_strategy(args[1], {}), max_size=3)
    if hint is Any:
        return st.text(max_size=4) | st.integers(0, 9)
    raise AssertionError(f"no strategy for {hint}")


def array_strategy(meta: typing.Mapping[str, Any]) -> st.SearchStrategy[np.ndarray]:
    dtype = np.dtype(meta["dtype"])
    rows = st.just(meta["rows"]) if meta.get("rows") else st.integers(0, 12)
    cols = meta["cols"]

    def build(n: int, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        shape = (n, cols) if cols else ((n, n) if meta["ndim"] == 2 else (n,))
        if dtype.kind == "f":
            arr = rng.normal(0.0, 50.0, shape).astype(dtype)
            if not meta["finite"] and arr.size:
                arr.flat[0] = np.inf
            return arr
        return rng.integers(0, 1000, shape).astype(dtype)

    return st.builds(build, rows, st.integers(0, 2**32 - 1))


def record_strategy(cls: type) -> st.SearchStrategy[Any]:
    hints = typing.get_type_hints(cls)
    fields = {f.name: value_strategy(hints[f.name], f.metadata) for f in dataclasses.fields(cls)}
    return st.fixed_dictionaries(fields).map(lambda kw: cls(**kw))


def message_strategy(cls: type[m.Message]) -> st.SearchStrategy[m.Message]:
    """Valid messages of ``cls``; those its own ``validate`` refuses are filtered out."""

    def valid(msg: m.Message) -> bool:
        try:
            msg.validate()
        except m.MessageError:
            return False
        return True

    return record_strategy(cls).filter(valid)


def equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(equal(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return bool(a == b)


def decode_or_reject(payload: bytes, cls: type[m.Message]) -> m.Message | None:
    """The property: a message or MessageError; any other exception fails the test."""
    try:
        msg = m.decode(payload, cls)
    except m.MessageError:
        return None
    again = m.decode(m.encode(msg), cls)  # what decodes is a message like any other
    assert equal(msg, again)
    return msg


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.__name__)
def test_valid_messages_round_trip(cls):
    @FUZZ
    @given(message_strategy(cls))
    def check(msg):
        assert equal(m.decode(m.encode(msg), cls), msg)

    check()


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.__name__)
def test_any_bytes_decode_or_are_rejected(cls):
    @FUZZ
    @given(st.binary(max_size=256) | ANY_MSGPACK.map(lambda v: msgpack.packb(v)))
    def check(payload):
        decode_or_reject(payload, cls)

    check()


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.__name__)
def test_mutated_encodings_decode_or_are_rejected(cls):
    names = [f.name for f in dataclasses.fields(cls)]

    @FUZZ
    @given(message_strategy(cls), st.sampled_from(names), ANY_MSGPACK,
           st.sampled_from(["replace", "add", "remove"]))
    def check(msg, name, value, how):
        body = msgpack.unpackb(m.encode(msg), raw=False)
        if how == "replace":
            body[name] = value
        elif how == "add":
            body[f"x_{name}"] = value
        else:
            body.pop(name)
        decoded = decode_or_reject(msgpack.packb(body, use_bin_type=True), cls)
        if how == "add":
            assert decoded is None, "an unknown field must be refused"

    check()


def test_validator_refusals_named_in_the_hostile_inputs_issue():
    base = msgpack.unpackb(m.encode(m.LidarPoints(
        stamp=1.0, points=np.zeros((2, 3), np.float32), ring=np.zeros(2, np.uint16))), raw=False)
    with pytest.raises(m.MessageError, match="4 elements"):
        m.decode(msgpack.packb({**base, "sensor_in_base": [0.0, 0.0]}), m.LidarPoints)
    goal = msgpack.unpackb(m.encode(m.Goal(stamp=1.0)), raw=False)
    with pytest.raises(m.MessageError, match="unknown fields"):
        m.decode(msgpack.packb({**goal, "priority": 1}), m.Goal)
    with pytest.raises(m.MessageError, match="out of range"):
        m.decode(msgpack.packb({**goal, "x_m": 2**64 - 1}), m.Goal)
    with pytest.raises(m.MessageError, match="not finite"):
        m.decode(msgpack.packb({**goal, "tolerance_m": math.inf}), m.Goal)
    status = msgpack.unpackb(m.encode(m.GoalStatus(stamp=1.0)), raw=False)
    with pytest.raises(m.MessageError, match="must be one of"):
        m.decode(msgpack.packb({**status, "state": "won"}), m.GoalStatus)
    area = msgpack.unpackb(m.encode(m.AreaOfInterest(
        stamp=1.0, region_png=encode_png(np.eye(3, dtype=bool)))), raw=False)
    with pytest.raises(m.MessageError, match="must be > 0"):
        m.decode(msgpack.packb({**area, "resolution_m": 0.0}), m.AreaOfInterest)


# --- the cores ------------------------------------------------------------------------------------

class FakePorts:
    """Requests answered at once: a 4 x 3 m room for the map, OK from the tracker, a 3-pose plan."""

    service, robot = "fuzz", "r1"

    def __init__(self) -> None:
        image = np.full((60, 80), 254, np.uint8)
        image[[0, -1], :] = image[:, [0, -1]] = 0
        self.map = m.MapMsg(stamp=0.0, name="room", image_png=encode_png(image),
                            region_png=encode_png(image > 0), resolution_m=0.05)

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        if name == "map":
            return self.map
        if name == "coverage_plan":
            return m.CoveragePlanReply(stamp=msg.stamp, poses=np.array(
                [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [3.0, 1.0, 0.0]]))
        if name == "coverage_cmd":
            return m.CoverageStatus(stamp=msg.stamp, covered_png=self.map.region_png)
        raise AssertionError(name)

    def submit(self, fn, *args) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:  # as a worker thread hands it over
            future.set_exception(exc)
        return future

    def waiting(self, name: str) -> list[m.Message]:
        return []


def core_cases() -> list[tuple[str, Any]]:
    """Every core on the runner that steps (the planner only serves: its handler is fuzzed by
    the mutated-encoding cases of CoveragePlanRequest and its own tests)."""
    names = [n for n in cores.SERVICES if n != "cpp_planner"]
    return [(n, lambda n=n: cores.build(n, FakePorts(), ["--seed", "0"] if n == "localizer"
                                        else [])) for n in names]


@pytest.mark.parametrize("name,make", core_cases(), ids=[c[0] for c in core_cases()])
def test_cores_survive_any_valid_input(name, make):
    """Every input key gets arbitrary valid messages, then the trigger fires: no exception."""
    core = make()
    inputs = [i.name for i in core.spec.inputs]
    draws = st.lists(st.tuples(st.sampled_from(inputs), st.data()), min_size=1, max_size=12)

    @settings(max_examples=40, derandomize=True, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(draws, st.data())
    def check(feed, data):
        loop = Loop(make())
        stamp = 1.0
        for input_name, _ in feed:
            msg = data.draw(message_strategy(key(input_name).message))
            loop.offer(input_name, dataclasses.replace(msg, stamp=stamp))
            stamp += 0.05
            if input_name == loop.spec.trigger:
                loop.tick()
        trigger = data.draw(message_strategy(key(loop.spec.trigger).message))
        loop.offer(loop.spec.trigger, dataclasses.replace(trigger, stamp=stamp + 1.0))
        loop.tick()

    check()
