"""A service Node's time sanity over a real Zenoh session (two sessions in this process): the
clock sink gets only the samples accepted as time, messages stamped ahead of it are dropped and
counted once per key, and a declared reset (a new epoch restarting at 0) is time at once."""

from __future__ import annotations

import time

import numpy as np
import pytest

from common import messages as m
from common.bus import Fifo, Latest, Node, bus_from_env
from common.demo import private_group
from common.keys import key
from common.timesanity import TimeSanityConfig

pytestmark = pytest.mark.e2e  # real Zenoh sessions (in this process)


@pytest.fixture
def nodes():
    bus = bus_from_env(group=private_group(), robot="timetest")
    with Node("svc", bus, announce=False, time=TimeSanityConfig()) as svc, \
            Node("test", bus, announce=False) as test:
        yield svc, test


def pose(stamp_s: float) -> m.PoseEstimate:
    return m.PoseEstimate(stamp=stamp_s, covariance=np.eye(3))


def settle(pub, msg, sink, timeout_s: float = 10.0):
    """Publish ``msg`` until the sink has it (the sessions discover each other first)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pub.put(msg)
        got = sink.get(0.2) if isinstance(sink, Fifo) else sink.take_new(0.2)
        if got is not None:
            return got
    raise AssertionError("the service node never heard the test node")


def test_clock_and_stamps_are_judged_and_a_declared_reset_is_followed(nodes):
    svc, test = nodes
    clock_sink = svc.subscribe("clock", Latest[m.Clock]())
    poses = svc.subscribe("pose", Fifo[m.PoseEstimate](64))
    clock, pose_pub = test.publisher("clock"), test.publisher("pose")
    settle(clock, m.Clock(stamp=10.0, epoch="a"), clock_sink)
    settle(pose_pub, pose(9.9), poses)
    assert svc.sim_time is not None and svc.sim_time.now_s == 10.0

    pose_pub.put(pose(1e12))
    for bad in (m.Clock(stamp=1e12), m.Clock(stamp=1e12, epoch="a"), m.Clock(stamp=3.0, epoch="a")):
        clock.put(bad)
    pose_pub.put(pose(10.5))
    assert poses.get(5.0).stamp == 10.5  # the 1e12 pose never reached the loop
    clock.put(m.Clock(stamp=10.02, epoch="a"))
    assert clock_sink.take_new(5.0).stamp == 10.02  # nor did the three bad clocks
    assert svc.drops.counts == {"pose/stamp": 1, "clock/stamp": 3}

    clock.put(m.Clock(stamp=0.02, epoch="b"))  # the sim restarted
    assert clock_sink.take_new(5.0).stamp == 0.02
    pose_pub.put(pose(9.0))  # still in flight from the old run: ahead of the new time
    pose_pub.put(pose(0.02))
    assert poses.get(5.0).stamp == 0.02
    assert svc.sim_time.epoch == "b" and svc.sim_time.restarts == 1
    assert svc.drops.counts == {"pose/stamp": 2, "clock/stamp": 3}


def test_judge_serves_a_raw_subscriber_as_the_recorder_has(nodes):
    svc, _ = nodes
    assert svc.judge("clock", m.Clock(stamp=5.0, epoch="a"))
    assert svc.judge("pose", pose(5.5)) and not svc.judge("pose", pose(1e12))
    assert not svc.judge("clock", m.Clock(stamp=1e12, epoch="a"))
    assert svc.drops.counts == {"pose/stamp": 1, "clock/stamp": 1}


def test_a_node_without_time_sanity_passes_everything(nodes):
    _, test = nodes
    assert test.sim_time is None and test.judge("pose", pose(1e12))


def test_a_payload_over_the_key_limit_is_dropped_unread(nodes):
    svc, test = nodes
    goals = svc.subscribe("goal", Fifo[m.Goal](8))
    pub = test.publisher("goal")
    settle(pub, m.Goal(stamp=1.0, goal_id="small"), goals)
    big = m.Goal(stamp=1.0, goal_id="x" * (key("goal").max_bytes + 1))
    pub.put(big)
    pub.put(m.Goal(stamp=1.0, goal_id="after"))
    assert goals.get(5.0).goal_id == "after"
    assert svc.drops.counts == {"goal": 1}
