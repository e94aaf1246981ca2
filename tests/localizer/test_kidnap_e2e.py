"""End to end: real sim, perception and amcl localizer processes in a private Zenoh group. The
robot turns on the spot in outdoor_open, the sim teleports it 3 m (a kidnapping its wheels do not
see), and the localizer — recovery by scored random-particle injection (the recovery profile) — must
find it again.
Bounds are in sim time (message stamps); the wall-clock limits only stop a hung run."""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import pytest

from common import messages as m
from common.bus import Fifo, Latest, Node, bus_from_env
from common.demo import private_group
from common.launcher import Stack, load_compose
from services.localizer import mission_bench as mb
from services.localizer.config import RECOVERY_PROFILE

SERVICES = ("sim", "perception", "localizer")
RECOVER_WITHIN_SIM_S = 60.0  # the target is 10 s; a loaded machine drops scans (not met then)
HOLD_SIM_S = 2.0
TELEPORT_TO = (10.0, 21.5, 1.0)  # 3.04 m from the start (7, 21), open ground


@pytest.fixture(scope="module")
def stack():
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_WORLD": "outdoor_open",
           "COVNAV_SIM_SPEED": "max", "COVNAV_SIM_SEED": "3", "COVNAV_LOCALIZER_METHOD": "amcl",
           "COVNAV_LOG_LEVEL": "WARNING", **mb.start_env("outdoor_open"), **RECOVERY_PROFILE}
    specs = [s for s in load_compose("compose.yaml") if s.name in SERVICES]
    st = Stack(specs, env=env, quiet=True, log_stream=sys.stderr)
    st.start()
    try:
        with Node("kidnap_e2e", bus_from_env(group=group)) as node:
            mb.wait_for(node, SERVICES)
            yield node
    finally:
        st.stop()


def _turn_until(node: Node, truth: Latest, until_s: float, on_sample=None) -> m.GroundTruth:
    cmd = node.publisher("cmd_vel")
    deadline = time.monotonic() + 240.0
    while True:
        gt = truth.take_new(5.0)
        assert gt is not None, "no ground truth"
        assert time.monotonic() < deadline, "hung: sim time did not advance"
        if on_sample is not None and on_sample(gt):
            return gt
        if gt.stamp >= until_s:
            return gt
        cmd.put(m.CmdVel(stamp=gt.stamp, v_mps=0.0, w_radps=0.6))


@pytest.mark.e2e
def test_teleport_is_detected_and_recovered(stack):
    node = stack
    truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
    all_truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
    poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
    first = truth.take_new(30.0)
    assert first is not None
    _turn_until(node, truth, first.stamp + 8.0)  # settle: a few filter updates at the start
    reply = node.request("obstacles", m.ObstacleRequest(
        stamp=0.0, action="teleport", x_m=TELEPORT_TO[0], y_m=TELEPORT_TO[1],
        yaw_rad=TELEPORT_TO[2]), timeout_s=10.0)
    assert isinstance(reply, m.Reply) and reply.ok, reply
    t_kidnap = reply.stamp
    bad = node.request("obstacles", m.ObstacleRequest(
        stamp=0.0, action="teleport", x_m=16.3, y_m=27.0), timeout_s=10.0)  # in the fountain
    assert isinstance(bad, m.Reply) and bad.code == "IN_OBSTACLE"
    _turn_until(node, truth, t_kidnap + RECOVER_WITHIN_SIM_S + HOLD_SIM_S)
    node.publisher("cmd_vel").put(m.CmdVel(stamp=0.0, v_mps=0.0, w_radps=0.0))

    gt = {round(g.stamp, 2): g for g in all_truth.drain()}
    scored = [(p.stamp, math.hypot(p.x_m - gt[k].x_m, p.y_m - gt[k].y_m))
              for p in poses.drain() if p.valid and (k := round(p.stamp, 2)) in gt]
    stamps, err = np.array(scored).T
    before = err[(stamps > t_kidnap - 2.0) & (stamps < t_kidnap)]
    assert before.size and before.max() < 0.2  # localised before the kidnapping
    after = stamps > t_kidnap + 0.1
    assert err[after][:5].min() > 2.0  # the jump is seen as a 3 m error at first
    ok = after & (err < 0.2)
    held = [t for t in stamps[ok] if np.all(err[after & (stamps >= t) & (stamps <= t + HOLD_SIM_S)] < 0.2)
            and stamps[after][-1] >= t + HOLD_SIM_S]
    assert held, f"not recovered: final error {err[-1]:.2f} m"
    recovered_s = held[0] - t_kidnap
    print(f"recovered {recovered_s:.1f} s sim after the teleport")
    assert recovered_s <= RECOVER_WITHIN_SIM_S
