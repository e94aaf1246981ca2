"""Issue #18 against a real sim process: drive the robot off its start with cmd_vel, add an
obstacle, let a checkpoint be written, SIGKILL the sim and start it again. The new process goes
on from the checkpoint: the ground-truth pose is where the robot stood (not the world's start),
the clock keeps its epoch and goes on past the last stamp the killed process published, and the
obstacle is back."""

from __future__ import annotations

import json
import math
import os
import signal
import time

import pytest
from e2e_harness import running, wait_alive

from common import messages as m
from common.bus import Fifo, Latest, Node
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e

START_XY = (1.0, 1.0)  # indoor_square's start
WAIT_S = 20.0


def ask(node: Node, **fields) -> m.Reply:
    reply = node.request("obstacles", m.ObstacleRequest(stamp=0.0, **fields), timeout_s=10.0)
    assert isinstance(reply, m.Reply), reply
    return reply


def drive(node: Node, clock: Latest[m.Clock], v_mps: float, w_radps: float, wall_s: float) -> None:
    """cmd_vel at 20 Hz for ``wall_s``, stamped with the sim's latest clock."""
    pub = node.publisher("cmd_vel")
    end = time.monotonic() + wall_s
    while time.monotonic() < end:
        c = clock.peek()
        pub.put(m.CmdVel(stamp=c.stamp if c else 0.0, v_mps=v_mps, w_radps=w_radps))
        time.sleep(0.05)


def checkpoint_after(path, stamp_s: float) -> dict:
    """The sim's checkpoint once it is of a sim time after ``stamp_s``."""
    deadline = time.monotonic() + WAIT_S
    while True:
        try:
            doc = json.loads(path.read_text())
            if doc["stamp"] > stamp_s:
                return doc
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        assert time.monotonic() < deadline, f"no checkpoint after t={stamp_s:.2f} s"
        time.sleep(0.1)


def test_a_killed_sim_restarts_where_the_robot_stood_with_its_clock_and_obstacle(stack_log,
                                                                                  tmp_path):
    path = tmp_path / "sim_checkpoint.json"  # the harness's private path
    env = {"COVNAV_SIM_SPEED": "1", "COVNAV_SIM_LIDAR_CHANNELS": "16",  # light: no one reads it
           "COVNAV_SIM_LIDAR_COLUMNS": "256",
           "COVNAV_SIM_MAX_CONTROL_LAG_S": "0"}  # the test is no controller to wait for
    with running(["sim"], stack_log, env=env) as (stack, node):
        clock = node.subscribe("clock", Latest[m.Clock]())
        truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
        drive(node, clock, 0.6, 0.3, 3.0)
        assert ask(node, obstacle_id="crate", x_m=5.0, y_m=5.0, size_m=(0.6, 0.6, 0.6)).code == "OK"
        drive(node, clock, 0.0, 0.0, 0.5)  # and no command: the sim stops the base after 0.5 s
        time.sleep(1.0)
        stopped = truth.take_new(5.0)
        assert stopped is not None
        doc = checkpoint_after(path, stopped.stamp)
        stood = (doc["robot"]["x_m"], doc["robot"]["y_m"], doc["robot"]["yaw_rad"])
        assert math.dist(stood[:2], START_XY) > 1.0, f"the robot hardly moved: {stood}"
        time.sleep(1.0)  # the kill comes a second of sim time after that checkpoint
        last = clock.take_new(5.0)
        assert last is not None
        os.killpg(stack.procs["sim"].pid, signal.SIGKILL)
        stack.procs["sim"].wait(timeout=10)
        last = clock.peek() or last  # the last sample the killed process published
        doc = json.loads(path.read_text())  # what the new process starts from

        clocks = node.subscribe("clock", Fifo[m.Clock](1024))
        truths = node.subscribe("ground_truth", Fifo[m.GroundTruth](1024))
        spec = next(s for s in load_compose("compose.yaml") if s.name == "sim")
        again = Stack([spec], env=stack.extra_env, log_stream=stack_log.open("a"))
        again.start()
        try:
            wait_alive(node, ["sim"])
            first = clocks.get(timeout_s=WAIT_S)
            gt = truths.get(timeout_s=WAIT_S)
            assert first is not None and gt is not None
            listed = ask(node, action=m.ObstacleAction.LIST)
        finally:
            again.stop()
    print(f"checkpoint t={doc['stamp']:.2f} s, resume at {doc['clock']['resume_at_s']:.2f} s; "
          f"last clock before the kill {last.stamp:.2f} s, first after {first.stamp:.2f} s; "
          f"pose error {math.dist((gt.x_m, gt.y_m), stood[:2]) * 1000:.1f} mm")
    assert first.epoch == last.epoch == doc["clock"]["epoch"]
    assert last.stamp < first.stamp <= doc["clock"]["resume_at_s"] + 1.0  # on, forward
    assert first.stamp > doc["stamp"] > stopped.stamp
    assert math.dist((gt.x_m, gt.y_m), stood[:2]) < 0.03
    assert abs(math.remainder(gt.yaw_rad - stood[2], math.tau)) < 0.01
    assert gt.collisions == doc["robot"]["collisions"]
    assert listed.code == "OK" and listed.message.startswith("crate: box 0.60 x 0.60 x 0.60 m "
                                                             "at (5.00, 5.00)"), listed
    log = stack_log.read_text()
    assert "resumed from the checkpoint" in log and "Traceback" not in log
