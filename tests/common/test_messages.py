"""Every message type round-trips; malformed and wrong-schema payloads are rejected cleanly."""

from __future__ import annotations

import dataclasses
import math
import typing

import msgpack
import numpy as np
import pytest

from common import messages as m
from common.grid import PngError, decode_png, encode_png
from common.keys import KEYS

PNG = encode_png(np.eye(3, dtype=bool))


def sample(cls: type[m.Message]) -> m.Message:
    """An instance of ``cls`` with every array field filled with a small valid array and every
    PNG field with a small image."""
    kwargs: dict[str, typing.Any] = {"stamp": 12.5}
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if meta.get("png"):
            kwargs[f.name] = PNG
        if meta.get("dtype"):
            shape = (meta.get("rows") or 4, meta["cols"]) if meta["cols"] else (4,)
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


def _fields(kind: str) -> list[tuple[type[m.Message], str, typing.Any]]:
    """(class, field name, type hint) of every field of every message that is of ``kind``."""
    found = []
    for cls in m.all_message_types():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            fixed_tuple = typing.get_origin(hint) is tuple and Ellipsis not in typing.get_args(hint)
            if (kind == "fixed_tuple" and fixed_tuple) or (kind == "png" and f.metadata.get("png")):
                found.append((cls, f.name, hint))
    return found


def _with(cls: type[m.Message], name: str, value: typing.Any) -> bytes:
    body = msgpack.unpackb(m.encode(sample(cls)))
    body[name] = value
    return msgpack.packb(body, use_bin_type=True)


@pytest.mark.parametrize(("cls", "name", "hint"), _fields("fixed_tuple"),
                         ids=lambda v: getattr(v, "__name__", str(v)))
def test_every_fixed_length_tuple_field_checks_its_length(cls, name, hint):
    n = len(typing.get_args(hint))
    assert m.decode(_with(cls, name, [1.0] * n), cls)
    for bad in ([1.0] * (n - 1), [1.0] * (n + 1), []):
        with pytest.raises(m.MessageError, match=f"{name} must have {n} elements"):
            m.decode(_with(cls, name, bad), cls)
    with pytest.raises(m.MessageError, match="finite number"):
        m.decode(_with(cls, name, [math.inf] * n), cls)


def test_the_two_element_sensor_mount_of_issue_21_is_rejected():
    with pytest.raises(m.MessageError, match="sensor_in_base must have 4 elements, got 2"):
        m.decode(_with(m.LidarPoints, "sensor_in_base", [0.1, 0.2]), m.LidarPoints)
    assert ("LidarPoints", "sensor_in_base") in [(c.__name__, n) for c, n, _ in _fields("fixed_tuple")]


def test_variable_length_tuples_take_any_length():
    for size in ([0.5, 1.0], [0.5, 0.5, 0.5]):
        assert m.decode(_with(m.ObstacleRequest, "size_m", size), m.ObstacleRequest).size_m == \
            tuple(size)


@pytest.mark.parametrize(("cls", "name", "hint"), _fields("png"),
                         ids=lambda v: getattr(v, "__name__", str(v)))
def test_every_png_field_rejects_bytes_that_are_not_a_png(cls, name, hint):
    for bad in (b"not a png", b"GIF89a\x01\x00", "text"):
        with pytest.raises(m.MessageError, match=name):
            m.decode(_with(cls, name, bad), cls)
    required = dataclasses.fields(cls)[[f.name for f in dataclasses.fields(cls)].index(name)] \
        .metadata["required"]
    if required:
        with pytest.raises(m.MessageError, match="empty"):
            m.decode(_with(cls, name, b""), cls)
    else:
        assert getattr(m.decode(_with(cls, name, b""), cls), name) == b""


def test_the_png_fields_are_the_ones_we_expect():
    names = {(c.__name__, n) for c, n, _ in _fields("png")}
    assert names == {("AreaOfInterest", "region_png"), ("CoverageMap", "covered_png"),
                     ("CoverageCommand", "region_png"), ("CoveragePlanRequest", "free_png"),
                     ("CoveragePlanRequest", "target_png"), ("CoverageStatus", "covered_png"),
                     ("CostGrid", "costs_png"),
                     ("MapMsg", "image_png"), ("MapMsg", "region_png"),
                     ("MissionCommand", "region_png")}
    bytes_fields = {(c.__name__, f.name) for c in m.all_message_types()
                    for f in dataclasses.fields(c) if typing.get_type_hints(c)[f.name] is bytes}
    raw = {("QueryRecord", "request"), ("QueryRecord", "reply")}  # payloads, not images
    assert bytes_fields == names | raw, "a bytes field that is not declared as PNG (or the reverse)"


def test_query_record_keeps_request_and_reply_payloads_verbatim():
    request = m.encode(m.MapRequest(stamp=0.0))
    reply = m.encode(m.MapMsg(stamp=3.5, name="indoor", image_png=PNG))
    record = m.QueryRecord(stamp=3.5, service="sim", key="map", request=request, reply=reply)
    back = m.decode(m.encode(record), m.QueryRecord)
    assert back == record
    assert m.decode(back.reply, m.MapMsg).image_png == PNG


@pytest.mark.parametrize("data", [b"", b"x", b"GIF89a", m.PNG_SIGNATURE, m.PNG_SIGNATURE + b"\0" * 40,
                                  PNG[: len(PNG) // 2]])
def test_decode_png_raises_a_typed_error_for_anything_but_a_png(data):
    with pytest.raises(PngError):
        decode_png(data)
    assert issubclass(PngError, ValueError)


def test_a_refused_map_request_is_an_error_not_an_empty_map():
    from common.mapclient import decode_map

    refused = m.decode(m.encode(m.MapMsg(stamp=1.0, error="invalid map request: not msgpack")),
                       m.MapMsg)
    with pytest.raises(ValueError, match="refused the request: invalid map request"):
        decode_map(refused)
