"""Malformed payloads on every key a service reads, then the garbage barrage of issue #21 on every
key and queryable: dropped, logged (at most once per key per second), counted; the services stay
up and keep their state. Against running processes over a real Zenoh session. (A whole mission
under the barrage is ``covnav bench barrage``, docs/results_barrage.md.)"""

from __future__ import annotations

import threading
import time

import msgpack
import numpy as np
import pytest
from e2e_harness import running, wait_alive

from bench.barrage import Barrage, drop_lines_per_second, run_barrage
from common import messages as m
from common.bus import Latest
from common.grid import encode_png
from common.keys import key

pytestmark = pytest.mark.e2e

SERVICES = ["sim", "perception", "cpp_planner", "local_planner", "coverage_tracker", "executive"]
GARBAGE = [b"", b"\xc1\xc1", msgpack.packb({"_type": "Nope", "_v": 1}),
           msgpack.packb({"_type": "CmdVel", "_v": 99, "stamp": 0.0})]


VALID = {
    "cmd_vel": m.CmdVel(stamp=0.0),
    "lidar": m.LidarPoints(stamp=0.0, points=np.zeros((1, 3), np.float32), ring=np.zeros(1, np.uint16)),
    "clock": m.Clock(stamp=0.0),
    "pose": m.PoseEstimate(stamp=0.0, covariance=np.eye(3)),
    "ground_truth": m.GroundTruth(stamp=0.0),
    "cloud2d": m.Cloud2D(stamp=0.0, points=np.zeros((1, 2), np.float32)),
    "odom": m.Odometry(stamp=0.0),
    "goal": m.Goal(stamp=0.0, goal_id="g"),
    "goal_status": m.GoalStatus(stamp=0.0),
}


def nan_of(name: str) -> bytes:
    """A payload of the right type whose numbers are NaN (decodes as msgpack, fails validation)."""
    body = msgpack.unpackb(m.encode(VALID[name]))
    for field in ("x_m", "v_mps", "stamp"):
        if field in body:
            body[field] = float("nan")
    return msgpack.packb(body)


def assert_refused(name: str, reply: m.Message) -> None:
    """The answer to an undecodable query says it was refused; each reply type has its way."""
    if isinstance(reply, m.MapMsg):
        assert reply.error.startswith("invalid map request") and reply.image_png == b"", \
            f"{name} answered junk with a map, not an error"
    elif isinstance(reply, m.ExecutiveState):
        assert "invalid" in reply.message, (name, reply)
    else:
        assert getattr(reply, "code", None) == "INVALID_REQUEST", (name, reply)


def room_plan_request() -> m.CoveragePlanRequest:
    free = np.zeros((80, 100), bool)
    free[5:-5, 5:-5] = True  # a 4.5 m × 3.5 m room, its corner at the map origin + 0.25 m
    return m.CoveragePlanRequest(stamp=0.0, free_png=encode_png(free), resolution_m=0.05,
                                 start_x_m=1.0, start_y_m=1.0, algorithm="boustrophedon")


def test_garbage_on_every_input_is_dropped_and_services_keep_working(stack_log):
    subscribed = list(VALID)
    with running(SERVICES, stack_log) as (stack, node):
        for name in subscribed:
            expr = key(name).expr("r1")
            for payload in [*GARBAGE, nan_of(name)]:
                node.session.put(expr, payload)
        for name in ("coverage_plan", "coverage_cmd", "mission", "obstacles", "map"):
            replies = list(node.session.get(key(name).expr("r1"), payload=b"\xc1junk", timeout=5.0))
            assert replies and replies[0].ok is not None, f"{name} did not answer junk"
            assert_refused(name, m.decode(replies[0].ok.payload.to_bytes(), key(name).reply))
        # then issue #21's barrage (bench/barrage.py): every kind of refused payload on every
        # key and garbage to every queryable, for 3 s
        stop, barrage = threading.Event(), Barrage()
        attacker = threading.Thread(target=run_barrage, args=(node.bus.multicast_group, stop),
                                    kwargs={"period_s": 0.2, "seed": 0, "result": barrage})
        attacker.start()
        time.sleep(3.0)
        stop.set()
        attacker.join(30.0)
        assert barrage.rounds >= 2 and barrage.sent > 300, barrage
        time.sleep(2.0)
        wait_alive(node, SERVICES, timeout_s=5.0)
        assert not stack.unexpected
        # still working: the sim's clock advances, the tracker answers, the planner plans
        clock = node.subscribe("clock", Latest[m.Clock]())
        first = clock.take_new(5.0)
        assert first is not None, "no clock after the barrage"
        latest, deadline = first, time.monotonic() + 5.0
        while latest.stamp <= first.stamp and time.monotonic() < deadline:
            latest = clock.take_new(0.5) or latest
        assert latest.stamp > first.stamp, f"the sim's clock stopped at {first.stamp} s"
        status = node.request("coverage_cmd", m.CoverageCommand(stamp=0.0), timeout_s=5.0)
        assert isinstance(status, m.CoverageStatus) and status.code == "OK"
        plan = node.request("coverage_plan", room_plan_request(), timeout_s=30.0)
        assert isinstance(plan, m.CoveragePlanReply) and plan.ok and len(plan.poses) > 2, plan
    log = stack_log.read_text()
    for service in ("sim", "local_planner", "coverage_tracker", "perception", "executive"):
        assert f"{service}: dropped payload" in log, f"{service} did not report its drops"
    assert "Traceback" not in log
    worst = max(drop_lines_per_second(log).values())
    assert worst == 1, f"a key's drops were logged {worst} times in one second"
