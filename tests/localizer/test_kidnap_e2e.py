"""End to end: real sim, perception and amcl localizer processes in a private Zenoh group. The
robot turns on the spot in outdoor_open, the sim teleports it 3 m (a kidnapping its wheels do not
see), and the localizer with its defaults — recovery by scored random-particle injection with
refinement, behind the evidence gate, the best candidates entering as copies, and the trickle —
must find it again.

Deterministic pacing: this test is the robot's controller, and it stamps each cmd_vel with the
stamp of the newest scan the localizer has filtered (its map_from_odom). The sim's controller
back-pressure (``max_control_lag_s``) then holds sim time until the localizer has caught up, so
the filter sees every scan whatever the machine's load — without it (COVNAV_SIM_SPEED=max, no
pacing) it filtered ~20 % of the scans on a loaded machine and the result depended on the load.
The check that every scan was filtered is part of the test. Seeds are fixed; the remaining
run-to-run variation is the sim tick at which the teleport request is served.

Bounds are in sim time (message stamps); the wall-clock limits only stop a hung run. The
recovery bound (RECOVER_WITHIN_SIM_S): before the copies and the trickle (2026-12-15) 3 of 26
runs failed — the filter settled on a wrong mode 0.4-1.3 m off along the one fence in range (or
on the yard's mirror 18 m off) with no dip left, so nothing was drawn again; 16 of those runs
recorded and replayed offline with 8 filter seeds each: 15/128 not recovered. Since: 32/32 live
runs recovered in 0.32-1.80 s sim, median 0.67 s; the 128 replays 0.3-2.2 s, median 0.58 s.
The live recovery *rate* over many kidnaps while driving is the bench's figure (``covnav bench
localizer --kidnap``), not this test's.
Not asserted: that a wrong pose is reported with a large covariance. It is not — the published
covariance is the heaviest cluster's spread, and a filter settled on a wrong mode (e.g. 0.9 m
off) reports a few cm; only recovery bounds the time it is confidently wrong."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from bench import localizer_mission as mb
from common import messages as m
from common.bus import Fifo, Latest, Node

RECOVER_WITHIN_SIM_S = 20.0  # target 10 s; see the module docstring for the measured times
HOLD_SIM_S = 2.0
SETTLE_SIM_S = 8.0
TELEPORT_TO = (10.0, 21.5, 1.0)  # 3.04 m from the start (7, 21), open ground
SCAN_PERIOD_S = 0.1  # the sim's lidar at 10 Hz


@pytest.fixture(scope="module")
def stack():
    env = {"COVNAV_LOCALIZER_SEED": "0", "COVNAV_LOG_LEVEL": "WARNING"}
    with mb.localizer_stack("outdoor_open", "amcl", seed=3, extra_env=env,
                            name="kidnap_e2e") as node:
        yield node


def _turn_until(node: Node, truth: Latest, filtered: Latest, until_s: float) -> None:
    """Turn on the spot until sim time ``until_s``; every command carries the stamp of the
    newest scan the localizer filtered, so the sim waits for the localizer (back-pressure)."""
    cmd = node.publisher("cmd_vel")
    deadline = time.monotonic() + 240.0
    while True:
        assert time.monotonic() < deadline, "hung: sim time did not advance"
        correction = filtered.take_new(0.5)
        gt = truth.peek()
        if gt is not None and gt.stamp >= until_s:
            return
        if correction is not None:
            cmd.put(m.CmdVel(stamp=correction.stamp, v_mps=0.0, w_radps=0.6))


@pytest.mark.e2e
def test_teleport_is_detected_and_recovered(stack):
    node = stack
    truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
    filtered = node.subscribe("map_from_odom", Latest[m.MapFromOdom]())
    all_truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
    poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
    scans = node.subscribe("scan", Fifo[m.LaserScan](100_000))
    corrections = node.subscribe("map_from_odom", Fifo[m.MapFromOdom](100_000))
    first = truth.take_new(30.0)
    assert first is not None and filtered.take_new(30.0) is not None, "no ground truth / pose"
    _turn_until(node, truth, filtered, first.stamp + SETTLE_SIM_S)  # settle: w_slow, tracking
    reply = node.request("obstacles", m.ObstacleRequest(
        stamp=0.0, action="teleport", x_m=TELEPORT_TO[0], y_m=TELEPORT_TO[1],
        yaw_rad=TELEPORT_TO[2]), timeout_s=10.0)
    assert isinstance(reply, m.Reply) and reply.ok, reply
    t_kidnap = reply.stamp
    bad = node.request("obstacles", m.ObstacleRequest(
        stamp=0.0, action="teleport", x_m=16.3, y_m=27.0), timeout_s=10.0)  # in the fountain
    assert isinstance(bad, m.Reply) and bad.code == "IN_OBSTACLE"
    _turn_until(node, truth, filtered, t_kidnap + RECOVER_WITHIN_SIM_S + HOLD_SIM_S)
    node.publisher("cmd_vel").put(m.CmdVel(stamp=0.0, v_mps=0.0, w_radps=0.0))
    time.sleep(0.3)  # the last messages in flight

    # the pacing worked: the localizer filtered (nearly) every scan (measured 95-100 %; unpaced
    # at COVNAV_SIM_SPEED=max on a loaded machine ~20 %)
    window = (first.stamp + 2.0, t_kidnap + RECOVER_WITHIN_SIM_S)
    scan_stamps = {round(s.stamp, 2) for s in scans.drain() if window[0] <= s.stamp <= window[1]}
    done = {round(c.stamp, 2) for c in corrections.drain()}
    filtered_share = len(scan_stamps & done) / max(1, len(scan_stamps))
    assert len(scan_stamps) >= 0.9 * (window[1] - window[0]) / SCAN_PERIOD_S
    assert filtered_share >= 0.8, f"localizer filtered only {filtered_share:.0%} of the scans"

    gt = {round(g.stamp, 2): g for g in all_truth.drain()}
    scored = [(p.stamp, math.hypot(p.x_m - gt[k].x_m, p.y_m - gt[k].y_m),
               math.sqrt(p.covariance[0, 0] + p.covariance[1, 1]))
              for p in poses.drain() if p.valid and (k := round(p.stamp, 2)) in gt]
    stamps, err, std = np.array(scored).T
    before = err[(stamps > t_kidnap - 2.0) & (stamps < t_kidnap)]
    assert before.size and before.max() < 0.2  # localised before the kidnapping
    after = stamps > t_kidnap + 0.1
    # the jump is seen as a 3 m error at first (poses follow odometry until the next scan is
    # filtered; the filter can recover within 0.3 s, so only the first half second is checked)
    assert err[after & (stamps <= t_kidnap + 0.5)].max() > 2.0
    ok = after & (err < 0.2)
    held = [t for t in stamps[ok] if np.all(err[after & (stamps >= t) & (stamps <= t + HOLD_SIM_S)] < 0.2)
            and stamps[after][-1] >= t + HOLD_SIM_S]
    wrong = after & (err > 0.5)
    print(f"filtered {filtered_share:.1%} of {len(scan_stamps)} scans; "
          f"max error {err[after].max():.2f} m; confidently wrong (> 0.5 m, std < 0.5 m) "
          f"{(wrong & (std < 0.5)).sum()} poses, std there max {std[wrong].max(initial=0):.3f} m")
    assert held, f"not recovered within {RECOVER_WITHIN_SIM_S} s: final error {err[-1]:.2f} m"
    recovered_s = held[0] - t_kidnap
    print(f"recovered {recovered_s:.2f} s sim after the teleport")
    assert recovered_s <= RECOVER_WITHIN_SIM_S
    # once recovered it stays recovered to the end of the run
    assert err[stamps >= held[0]].max() < 0.2
