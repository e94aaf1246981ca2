"""Issue #21 against running processes on a real Zenoh session: one PoseEstimate and one Clock
stamped 1e12, AreaOfInterests whose region is not a PNG and a LidarPoints with a 2-element
sensor mount are each dropped with one log line; every service stays up and keeps working (the
local planner drives to a goal, the tracker's progress advances, the executive ticks, perception
publishes scans). Then the sim is restarted fresh (``--fresh``: not from its checkpoint, which
would go on with its clock, tests/e2e/test_sim_restart.py): its new clock epoch, restarting at 0,
is accepted as a declared reset and the stack follows the new time (the amcl localizer starts
again at the initial pose, as the restarted robot does)."""

from __future__ import annotations

import os
import signal
import time
from dataclasses import replace

import msgpack
import numpy as np
import pytest
from e2e_harness import running, wait_alive

from common import messages as m
from common.bus import Fifo, Node
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e

SERVICES = ["sim", "perception", "localizer", "local_planner", "coverage_tracker", "executive"]
ENV = {"COVNAV_LOCALIZER_METHOD": "amcl"}  # started by the sim's initial-pose hint
FUTURE_S = 1e12
WAIT_S = 30.0


class Watch:
    """The streams the test judges the services by, from the test's own (unjudged) Node."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.clock = node.subscribe("clock", Fifo[m.Clock](4096))
        self.cmd = node.subscribe("cmd_vel", Fifo[m.CmdVel](8192))
        self.status = node.subscribe("goal_status", Fifo[m.GoalStatus](1024))
        self.progress = node.subscribe("progress", Fifo[m.CoverageProgress](1024))
        self.state = node.subscribe("executive_state", Fifo[m.ExecutiveState](1024))
        self.scan = node.subscribe("scan", Fifo[m.LaserScan](1024))
        self.sim_clock: m.Clock | None = None

    def now(self, epoch: str | None = None) -> m.Clock:
        """The sim's latest clock sample (of ``epoch``, if given), ignoring what the test forged."""
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            for c in self.clock.drain():
                if c.epoch and c.stamp < FUTURE_S / 2 and epoch in (None, c.epoch):
                    self.sim_clock = c
            if self.sim_clock is not None and epoch in (None, self.sim_clock.epoch):
                return self.sim_clock
            time.sleep(0.05)
        raise AssertionError(f"no sim clock (epoch {epoch})")

    def drive(self, goal_id: str, x_m: float, y_m: float) -> tuple[m.GoalStatus, list[m.CmdVel]]:
        """Send a goal until it ends; its final status and the commands published meanwhile."""
        self.cmd.drain()
        pub = self.node.publisher("goal")
        goal = m.Goal(stamp=self.now().stamp, goal_id=goal_id, x_m=x_m, y_m=y_m, tolerance_m=0.25,
                      timeout_s=40.0)
        cmds: list[m.CmdVel] = []
        deadline, resend = time.monotonic() + WAIT_S * 2, 0.0
        while time.monotonic() < deadline:
            if time.monotonic() > resend:  # as the executive does, until a status answers
                pub.put(replace(goal, stamp=self.now().stamp))
                resend = time.monotonic() + 1.0
            for st in self.status.drain():
                if st.goal_id == goal_id and st.state != m.GoalState.ACTIVE.value:
                    return st, cmds + self.cmd.drain()
                if st.goal_id == goal_id:
                    resend = deadline
            cmds += self.cmd.drain()
            time.sleep(0.05)
        raise AssertionError(f"goal {goal_id} did not end")


def forge(node: Node, sim_epoch: str, t_s: float) -> None:
    """The fuzzed payloads of issue #21, each once (the clock also as a same-epoch jump)."""
    node.publisher("pose").put(m.PoseEstimate(stamp=FUTURE_S, x_m=1.0, y_m=1.0,
                                              covariance=np.eye(3)))
    clock = node.publisher("clock")
    clock.put(m.Clock(stamp=FUTURE_S))
    clock.put(m.Clock(stamp=FUTURE_S, epoch=sim_epoch))
    clock.put(m.Clock(stamp=max(t_s - 5.0, 0.0), epoch=sim_epoch))  # back in time, same run
    area = node.session.declare_publisher(node.expr("area"))
    for region in (b"not a png at all", b"", m.PNG_SIGNATURE + b"\0" * 64):  # the last: decoded
        body = msgpack.unpackb(m.encode(m.AreaOfInterest(stamp=t_s, mission_id="fuzz")))
        body["region_png"] = region
        area.put(msgpack.packb(body, use_bin_type=True))
    lidar = msgpack.unpackb(m.encode(m.LidarPoints(
        stamp=t_s, points=np.zeros((4, 3), np.float32), ring=np.zeros(4, np.uint16))))
    lidar["sensor_in_base"] = [0.0, 0.55]
    node.session.put(node.expr("lidar"), msgpack.packb(lidar, use_bin_type=True))


def assert_stack_kept_working(watch: Watch, since: m.Clock, tag: str,
                              goal_xy: tuple[float, float]) -> None:
    watch.progress.drain(), watch.state.drain(), watch.scan.drain()
    final, cmds = watch.drive(f"{tag}-goal", *goal_xy)
    assert final.state == m.GoalState.SUCCEEDED.value, final
    moving = [c for c in cmds if abs(c.v_mps) > 0.1]
    assert len(moving) > 10, f"the robot hardly moved: {len(moving)} of {len(cmds)} commands"
    assert all(since.stamp - 1.0 < c.stamp < since.stamp + 1e4 for c in cmds)
    progress = [p for p in watch.progress.drain() if p.mission_id == "stamps"]
    assert len(progress) >= 3, "no coverage progress"
    assert all(p.stamp < since.stamp + 1e4 for p in progress)
    assert progress[-1].fraction > progress[0].fraction, "coverage did not advance"
    states = watch.state.drain()
    assert len(states) >= 3, "the executive stopped ticking"
    stamps = [s.stamp for s in states]
    assert stamps == sorted(stamps) and stamps[-1] < since.stamp + 1e4
    assert stamps[-1] - stamps[0] > 1.0
    scans = [s for s in watch.scan.drain() if s.valid]
    assert scans and scans[-1].stamp > since.stamp, "perception stopped"


def restart_sim(stack: Stack, node: Node, log_path) -> Stack:
    os.killpg(stack.procs["sim"].pid, signal.SIGTERM)
    stack.procs["sim"].wait(timeout=20)
    spec = next(s for s in load_compose("compose.yaml") if s.name == "sim")
    again = Stack([spec], env={**stack.extra_env, "COVNAV_SIM_FRESH": "true"},
                  log_stream=log_path.open("a"))
    again.start()
    wait_alive(node, ["sim"])
    return again


def test_bad_stamps_and_bad_payloads_are_dropped_and_a_sim_restart_is_followed(stack_log, tmp_path):
    env = {**ENV, "COVNAV_COVERAGE_TRACKER_STATE_PATH": str(tmp_path / "coverage.npz")}
    with running(SERVICES, stack_log, env=env) as (stack, node):
        watch = Watch(node)
        reset = node.request("coverage_cmd", m.CoverageCommand(
            stamp=0.0, action="reset", mission_id="stamps"), timeout_s=10.0)
        assert isinstance(reset, m.CoverageStatus) and reset.code == "OK"
        before = watch.now()
        forge(node, before.epoch, before.stamp)
        time.sleep(0.5)
        assert_stack_kept_working(watch, before, "after-fuzz", (2.6, 1.0))
        assert not stack.unexpected

        again = restart_sim(stack, node, stack_log)
        try:
            old_epoch = before.epoch
            deadline = time.monotonic() + WAIT_S
            while (c := watch.now()).epoch == old_epoch:
                assert time.monotonic() < deadline, "the restarted sim publishes no clock"
                time.sleep(0.1)
            assert c.stamp < before.stamp  # time started again
            time.sleep(1.0)  # every service has heard the new epoch
            assert_stack_kept_working(watch, c, "after-restart", (1.0, 2.6))
            assert watch.sim_clock is not None and watch.sim_clock.epoch == c.epoch
            assert not again.unexpected
        finally:
            again.stop()
        assert set(stack.unexpected) <= {"sim"}  # the one the test stopped
    log = stack_log.read_text()
    assert "Traceback" not in log

    def lines(service: str, where: str) -> int:
        return log.count(f"{service}: dropped payload on {where}:")

    for service in ("local_planner", "coverage_tracker", "executive"):
        assert lines(service, "pose/stamp") == 1, service
    for service in ("local_planner", "coverage_tracker", "executive", "perception", "localizer"):
        assert lines(service, "clock/stamp") == 1, service  # three forged samples, one line
    assert lines("local_planner", "area") == 1  # three bad areas, one line
    assert "grfmt_png" not in log  # nor OpenCV's own lines about the broken one
    assert lines("perception", "lidar") == 1
    for service in ("local_planner", "coverage_tracker", "executive", "perception", "localizer"):
        restarted = [line for line in log.splitlines() if f"{service}: sim clock " in line]
        # declared at once, or (a sim heard only after it ran past the margin) after
        # confirm-clocks samples of the new epoch
        assert restarted and ("declared reset" in restarted[0] or "a new run" in restarted[0]), \
            (service, restarted)
    assert "amcl: sim time started again" in log
