"""The sim as a real process on loopback Zenoh: an obstacle added through the queryable shows up
in the next lidar frame and is gone after removal; bad requests and commands get clear errors and
change nothing; pause / step / resume."""

import math
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from common import messages as m
from common.bus import BusConfig, Fifo, Latest, Node

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def sim_node(tmp_path_factory):
    robot = f"simtest{uuid.uuid4().hex[:8]}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.sim.main", "--robot", robot, "--speed", "2",
         "--lidar-channels", "32", "--lidar-columns", "512",
         "--map-dir", str(tmp_path_factory.mktemp("maps")), "--log-level", "WARNING",
         "--checkpoint-path", str(tmp_path_factory.mktemp("checkpoint") / "sim.json")],
        cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    node = Node("simtest", BusConfig(robot=robot))
    try:
        yield node, proc
    finally:
        node.close()
        proc.terminate()
        proc.wait(timeout=10)


def _next_frame(lidar: Fifo, after_stamp: float, timeout_s: float = 20.0) -> m.LidarPoints:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        frame = lidar.get(timeout_s=0.5)
        if frame is not None and frame.stamp > after_stamp:
            return frame
    raise AssertionError("no lidar frame")


def _box_points(frame: m.LidarPoints) -> int:
    """Points on the near face of a box 1.2 m ahead of the base (sensor frame, sensor at 0.55 m)."""
    p = frame.points
    return int(np.sum((p[:, 0] > 1.1) & (p[:, 0] < 1.3) & (np.abs(p[:, 1]) < 0.3) &
                      (p[:, 2] > -0.45) & (p[:, 2] < 0.05)))


def _ask(node: Node, **fields) -> m.Reply:
    reply = node.request("obstacles", m.ObstacleRequest(stamp=0.0, **fields), timeout_s=10.0)
    assert isinstance(reply, m.Reply)
    return reply


def test_obstacle_round_trip_bad_input_and_time_control(sim_node):
    node, proc = sim_node
    lidar = node.subscribe("lidar", Fifo(64))
    clock = node.subscribe("clock", Latest())
    truth = node.subscribe("ground_truth", Latest())
    cmd = node.publisher("cmd_vel")
    first = _next_frame(lidar, -1.0, timeout_s=60.0)
    assert _box_points(first) == 0

    added = _ask(node, action="add", obstacle_id="b1", shape="box", x_m=2.5, y_m=1.0,
                 size_m=(0.6, 0.6, 0.6))
    assert added.ok, added.message
    assert _box_points(_next_frame(lidar, added.stamp)) > 20
    removed = _ask(node, action="remove", obstacle_id="b1")
    assert removed.ok
    assert _box_points(_next_frame(lidar, removed.stamp)) == 0

    for fields, code in [
        (dict(action="add", obstacle_id="n", x_m=math.nan), "INVALID_REQUEST"),
        (dict(action="add", obstacle_id="far", x_m=99.0, y_m=1.0), "INVALID_REQUEST"),
        (dict(action="explode"), "INVALID_REQUEST"),
        (dict(action="remove", obstacle_id="never"), "NOT_FOUND"),
    ]:
        reply = _ask(node, **fields)
        assert reply.code == code and reply.message
    for v, w in [(math.nan, 0.0), (1000.0, 0.0)]:
        for _ in range(10):
            cmd.put(m.CmdVel(stamp=0.0, v_mps=v, w_radps=w))
            time.sleep(0.02)
    time.sleep(0.3)
    gt = truth.peek()
    assert gt is not None and abs(gt.x_m - 1.0) < 1e-3 and proc.poll() is None

    assert _ask(node, action="pause").ok
    time.sleep(0.5)
    paused = clock.take_new(timeout_s=2.0)
    assert paused is not None and paused.paused
    stepped = _ask(node, action="step")
    assert stepped.ok
    time.sleep(0.5)
    after = clock.take_new(timeout_s=2.0)
    assert after is not None and math.isclose(after.stamp, paused.stamp + 0.02, abs_tol=1e-9)
    assert _ask(node, action="resume").ok
    time.sleep(0.5)
    assert clock.take_new(timeout_s=2.0).stamp > after.stamp
    assert proc.poll() is None


def test_teleport_through_the_queryable(sim_node):
    """The robot jumps (ground truth follows, odometry does not); bad poses are refused with a
    typed code and the sim keeps running from where the robot was."""
    node, proc = sim_node
    truth = node.subscribe("ground_truth", Latest())
    odom = node.subscribe("odom", Latest())
    before = truth.take_new(timeout_s=10.0)
    odom_before = odom.take_new(timeout_s=10.0)
    assert before is not None and odom_before is not None
    moved = _ask(node, action="teleport", x_m=4.0, y_m=3.0, yaw_rad=1.5)
    assert moved.ok, moved.message
    deadline = time.monotonic() + 10.0
    gt = truth.take_new(timeout_s=2.0)
    while gt is not None and gt.stamp <= moved.stamp and time.monotonic() < deadline:
        gt = truth.take_new(timeout_s=2.0)
    assert gt is not None and (gt.x_m, gt.y_m) == pytest.approx((4.0, 3.0), abs=0.02)
    o = odom.take_new(timeout_s=2.0)
    assert o is not None and math.hypot(o.x_m - odom_before.x_m, o.y_m - odom_before.y_m) < 0.05
    for fields, code in [
        (dict(x_m=math.nan, y_m=1.0), "INVALID_REQUEST"),
        (dict(x_m=50.0, y_m=1.0), "INVALID_REQUEST"),  # outside indoor_square's bounds
        (dict(x_m=-0.1, y_m=3.0), "IN_OBSTACLE"),  # inside the west wall
    ]:
        reply = _ask(node, action="teleport", **fields)
        assert reply.code == code and reply.message
    time.sleep(0.3)
    gt = truth.take_new(timeout_s=2.0)
    assert gt is not None and (gt.x_m, gt.y_m) == pytest.approx((4.0, 3.0), abs=0.02)
    assert proc.poll() is None
