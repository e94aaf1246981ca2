"""SIGKILL the coverage tracker mid-mission: its restart restores the covered cells (at most one
save interval lost) and answers the uncovered-section query from them."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from e2e_harness import running, wait_alive

from common import messages as m
from common.bus import Latest
from common.grid import decode_png, encode_png
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e


def drive(node, x0: float, x1: float, t0: float) -> float:
    pub = node.publisher("pose")
    t = t0
    for x in np.arange(x0, x1, 0.05):
        t += 0.05
        pub.put(m.PoseEstimate(stamp=t, x_m=float(x), y_m=3.0, yaw_rad=0.0, covariance=np.eye(3)))
        time.sleep(0.005)  # the pose key drops under congestion (a sensor stream): no burst
    return t


def past_stamp(node, behind_s: float) -> float:
    """A sim time ``behind_s`` before the sim's clock (poses ahead of the clock are dropped)."""
    clock = node.subscribe("clock", Latest[m.Clock]())
    deadline = time.monotonic() + 30.0
    while (c := clock.take_new(1.0)) is None or c.stamp < behind_s + 1.0:
        assert time.monotonic() < deadline, "the sim clock does not advance"
    return c.stamp - behind_s


def status(node, **kw) -> m.CoverageStatus:
    reply = node.request("coverage_cmd", m.CoverageCommand(stamp=0.0, **kw), timeout_s=10.0)
    assert isinstance(reply, m.CoverageStatus)
    return reply


def test_tracker_survives_sigkill_without_losing_coverage(stack_log, tmp_path):
    env = {"COVNAV_COVERAGE_TRACKER_STATE_PATH": str(tmp_path / "state.npz"),
           "COVNAV_COVERAGE_TRACKER_SAVE_INTERVAL_S": "1.0"}
    with running(["sim", "coverage_tracker"], stack_log, env=env) as (stack, node):
        assert status(node, action="reset", mission_id="kill-test").code == "OK"
        t = drive(node, 0.6, 5.4, past_stamp(node, 7.0))  # a 4.8 m lane, 4.8 s: several saves
        forced_at = time.time()
        t = drive(node, 5.4, 5.45, t + 1.5)  # one more pose past the interval forces a save
        before = status(node)
        assert before.fraction > 0.1 and before.mission_id == "kill-test"
        state = tmp_path / "state.npz"  # the kill comes after that save is on disk, not during it
        deadline = time.monotonic() + 10.0
        while not (state.exists() and state.stat().st_mtime >= forced_at):
            assert time.monotonic() < deadline, "the tracker never saved after the forcing pose"
            time.sleep(0.05)
        time.sleep(0.2)
        before = status(node)
        os.killpg(stack.procs["coverage_tracker"].pid, signal.SIGKILL)
        spec = next(s for s in load_compose("compose.yaml") if s.name == "coverage_tracker")
        again = Stack([spec], env={**stack.extra_env, **env}, log_stream=stack_log.open("a"))
        again.start()
        try:
            wait_alive(node, ["coverage_tracker"])
            after = status(node)
            assert after.mission_id == "kill-test"
            assert after.fraction == pytest.approx(before.fraction, abs=0.005)
            left_half = np.zeros(decode_png(after.covered_png).shape, bool)
            left_half[:, : left_half.shape[1] // 2] = True
            uncovered = decode_png(status(node, action="uncovered",
                                          region_png=encode_png(left_half)).covered_png) > 127
            assert uncovered.any() and not (uncovered & ~left_half).any()
            covered = decode_png(after.covered_png) > 127
            assert not (uncovered & covered).any()
        finally:
            again.stop()
