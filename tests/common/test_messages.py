"""Every message type round-trips; malformed and wrong-schema payloads are rejected cleanly."""

from __future__ import annotations

import dataclasses
import math
import typing

import msgpack
import numpy as np
import pytest

from common import messages as m
from common.keys import KEYS


def sample(cls: type[m.Message]) -> m.Message:
    """An instance of ``cls`` with every array field filled with a small valid array."""
    kwargs: dict[str, typing.Any] = {"stamp": 12.5}
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if meta.get("dtype"):
            shape = (4, meta["cols"]) if meta["cols"] else (4,)
            if meta["ndim"] == 2 and not meta["cols"]:
                shape = (4, 4)
            kwargs[f.name] = np.arange(np.prod(shape)).reshape(shape).astype(meta["dtype"])
    return cls(**kwargs)


@pytest.mark.parametrize("cls", m.all_message_types(), ids=lambda c: c.__name__)
def test_round_trip(cls):
    msg = sample(cls)
    back = m.decode(m.encode(msg), cls)
    for f in dataclasses.fields(cls):
        a, b = getattr(msg, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        elif isinstance(a, float) and math.isnan(a):
            assert math.isnan(b)
        else:
            assert a == b, f.name


@pytest.mark.parametrize("payload", [b"", b"\xc1garbage", msgpack.packb([1, 2, 3]),
                                     msgpack.packb({"_type": "CmdVel"})])
def test_garbage_is_rejected(payload):
    with pytest.raises(m.MessageError):
        m.decode(payload, m.CmdVel)


def test_wrong_type_and_version_are_rejected():
    data = m.encode(m.CmdVel(stamp=1.0, v_mps=0.5))
    with pytest.raises(m.MessageError, match="expected Odometry"):
        m.decode(data, m.Odometry)
    body = msgpack.unpackb(data)
    body["_v"] = m.SCHEMA_VERSION + 1
    with pytest.raises(m.MessageError, match="schema version"):
        m.decode(msgpack.packb(body), m.CmdVel)


def test_nan_and_bad_arrays_are_rejected():
    with pytest.raises(m.MessageError, match="not finite"):
        m.decode(m.encode(m.CmdVel(stamp=1.0, v_mps=math.nan)), m.CmdVel)
    cloud = m.Cloud2D(stamp=1.0, points=np.zeros((3, 3), np.float32))
    with pytest.raises(m.MessageError, match="columns"):
        m.decode(m.encode(cloud), m.Cloud2D)
    cloud = m.Cloud2D(stamp=1.0, points=np.zeros((3, 2), np.float64))
    with pytest.raises(m.MessageError, match="float32"):
        m.decode(m.encode(cloud), m.Cloud2D)
    scan = m.LaserScan(stamp=1.0, ranges=np.array([1.0, np.nan], np.float32))
    with pytest.raises(m.MessageError, match="NaN"):
        m.decode(m.encode(scan), m.LaserScan)


def test_a_field_of_the_wrong_type_is_rejected():
    body = msgpack.unpackb(m.encode(m.Goal(stamp=1.0, goal_id="g")))
    body["x_m"] = "three"
    with pytest.raises(m.MessageError, match="x_m must be a number"):
        m.decode(msgpack.packb(body), m.Goal)


def test_every_key_names_a_message_type_and_a_unique_expression():
    exprs = [k.expr("r1") for k in KEYS.values()]
    assert len(set(exprs)) == len(exprs)
    for k in KEYS.values():
        assert issubclass(k.message, m.Message)
        assert (k.kind == "queryable") == (k.reply is not None)


def test_enums_records_and_typed_maps_round_trip():
    state = m.ExecutiveState(
        stamp=3.0, mission_state=m.MissionState.INCOMPLETE,
        waypoints_failed_by_reason={m.GoalFailure.TIMED_OUT: 2, m.GoalFailure.NO_PROGRESS: 1},
        sections_given_up=[m.GivenUpSection(section=1, reason=m.SectionGiveUp.PLAN_CAP, plans=4,
                                            detail="still uncovered after 4 plans")],
        tree=[["Mission", "RUNNING", 0]])
    back = m.decode(m.encode(state), m.ExecutiveState)
    assert back == state
    assert back.mission_state is m.MissionState.INCOMPLETE
    assert all(isinstance(k, m.GoalFailure) for k in back.waypoints_failed_by_reason)
    assert back.sections_given_up[0].reason is m.SectionGiveUp.PLAN_CAP


@pytest.mark.parametrize("field_name, value, match", [
    ("mission_state", "done", "mission_state must be one of"),
    ("waypoints_failed_by_reason", {"lost": 1}, "key must be one of"),
    ("waypoints_failed_by_reason", {"timed_out": "two"}, "must be an integer"),
    ("sections_given_up", [{"section": 0, "reason": "bored"}], r"sections_given_up\[0\]\.reason"),
    ("sections_given_up", [{"section": 0, "colour": "red"}], "unknown fields"),
    ("sections_given_up", ["section 0"], "must be a map"),
])
def test_bad_enum_values_and_records_are_rejected(field_name, value, match):
    body = msgpack.unpackb(m.encode(m.ExecutiveState(stamp=1.0)))
    body[field_name] = value
    with pytest.raises(m.MessageError, match=match):
        m.decode(msgpack.packb(body), m.ExecutiveState)


@pytest.mark.parametrize("state, failure, expected", [
    (m.GoalState.SUCCEEDED, m.GoalFailure.NONE, m.GoalFailure.NONE),
    (m.GoalState.ACTIVE, m.GoalFailure.NONE, m.GoalFailure.NONE),
    (m.GoalState.ABORTED, m.GoalFailure.NO_PROGRESS, m.GoalFailure.NO_PROGRESS),
    (m.GoalState.ABORTED, m.GoalFailure.NONE, m.GoalFailure.ABORTED),
    (m.GoalState.TIMED_OUT, m.GoalFailure.NONE, m.GoalFailure.TIMED_OUT),
    (m.GoalState.CANCELED, m.GoalFailure.PREEMPTED, m.GoalFailure.PREEMPTED),
    (m.GoalState.CANCELED, m.GoalFailure.NONE, m.GoalFailure.CANCELED),
])
def test_goal_status_failure_reason(state, failure, expected):
    status = m.GoalStatus(stamp=0.0, state=state.value, failure=failure)
    assert status.failure_reason is expected
