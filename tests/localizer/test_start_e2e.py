"""End to end: the amcl localizer, with its defaults and no pose injected by anyone, localises
from the simulator's initial-pose hint. Real sim, perception and localizer processes from
compose.yaml, in a private Zenoh group.

indoor_square: all three start together. outdoor_open: the localizer starts late — the sim has
run and the robot has driven 1 m east before the localizer process exists, so the hint (stamp
0, the world's start, odometry at zero) reaches it only through the 1 Hz re-publishing and
must be moved on by the odometry since. Then the robot turns on the spot, every cmd_vel stamped
with the newest scan the localizer filtered (the sim's back-pressure waits for it, as in
test_kidnap_e2e), and the pose must converge on ground truth: below CONVERGED_M within
CONVERGE_WITHIN_SIM_S of the first valid pose, and stay there for HOLD_SIM_S. Bounds are in sim
time (message stamps); the wall-clock limits only stop a hung run."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from bench import localizer_mission as mb
from common import messages as m
from common.bus import Fifo, Latest, Node, bus_from_env
from common.demo import private_group
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
CONVERGED_M = 0.05
CONVERGE_WITHIN_SIM_S = 8.0
HOLD_SIM_S = 2.0
PRE_DRIVE_M = 1.0
WALL_LIMIT_S = 240.0


def _drive_east(node: Node, truth: Latest, distance_m: float) -> None:
    """Drive straight on ground truth (commands stamped with it), then stop."""
    cmd = node.publisher("cmd_vel")
    start = truth.take_new(30.0)
    assert start is not None, "no ground truth"
    deadline = time.monotonic() + WALL_LIMIT_S
    while (gt := truth.take_new(1.0) or truth.peek()).x_m < start.x_m + distance_m:
        assert time.monotonic() < deadline, "hung: the robot did not get there"
        cmd.put(m.CmdVel(stamp=gt.stamp, v_mps=0.4, w_radps=0.0))
    stop_at = gt.stamp + 1.0
    while (gt := truth.take_new(1.0) or truth.peek()).stamp < stop_at:
        cmd.put(m.CmdVel(stamp=gt.stamp, v_mps=0.0, w_radps=0.0))


def _turn_until(node: Node, truth: Latest, filtered: Latest, until_s: float) -> None:
    """Turn on the spot until sim time ``until_s``, each command stamped with the newest scan
    the localizer filtered (so the sim waits for the localizer)."""
    cmd = node.publisher("cmd_vel")
    deadline = time.monotonic() + WALL_LIMIT_S
    while (gt := truth.peek()) is None or gt.stamp < until_s:
        assert time.monotonic() < deadline, "hung: sim time did not advance"
        if (correction := filtered.take_new(0.5)) is not None:
            cmd.put(m.CmdVel(stamp=correction.stamp, v_mps=0.0, w_radps=0.6))
    cmd.put(m.CmdVel(stamp=gt.stamp, v_mps=0.0, w_radps=0.0))


@pytest.mark.parametrize(("world", "localizer_late"), [("indoor_square", False),
                                                       ("outdoor_open", True)])
def test_amcl_localises_from_the_hint_with_no_pose_injected(world, localizer_late, tmp_path):
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_WORLD": world, "COVNAV_SIM_SPEED": "max",
           "COVNAV_SIM_MAP_DIR": str(tmp_path / "maps"), "COVNAV_LOCALIZER_SEED": "0",
           "COVNAV_SIM_CHECKPOINT_PATH": str(tmp_path / "sim_checkpoint.json")}
    specs = {s.name: s for s in load_compose(REPO / "compose.yaml")}
    log_path = tmp_path / "stack.log"
    log = log_path.open("w")
    first = ["sim", "perception"] if localizer_late else ["sim", "perception", "localizer"]
    stacks = [Stack([specs[name] for name in first], env=env, log_stream=log)]
    stacks[0].start()
    try:
        with Node("start_e2e", bus_from_env(group=group)) as node:
            truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
            filtered = node.subscribe("map_from_odom", Latest[m.MapFromOdom]())
            all_truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
            poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
            mb.wait_for(node, tuple(first))
            if localizer_late:
                _drive_east(node, truth, PRE_DRIVE_M)
                stacks.append(Stack([specs["localizer"]], env=env, log_stream=log))
                stacks[-1].start()
                mb.wait_for(node, ("localizer",))
            assert filtered.take_new(60.0) is not None, "the localizer filtered no scan"
            t_first = filtered.peek().stamp  # type: ignore[union-attr]
            _turn_until(node, truth, filtered, t_first + CONVERGE_WITHIN_SIM_S + HOLD_SIM_S)
            time.sleep(0.3)  # the last messages in flight
            gt = {round(g.stamp, 2): g for g in all_truth.drain()}
            scored = [(p.stamp, math.hypot(p.x_m - gt[k].x_m, p.y_m - gt[k].y_m))
                      for p in poses.drain() if p.valid and (k := round(p.stamp, 2)) in gt]
    finally:
        for stack in reversed(stacks):
            stack.stop()
        log.close()
    text = log_path.read_text()
    assert "from the initial-pose hint" in text, text[-3000:]
    assert "amcl: global localisation" not in text, text[-3000:]
    assert scored, "no valid pose scored against ground truth"
    stamps, err = np.array(scored).T
    if localizer_late:
        assert stamps[0] > 1.0, "the localizer was meant to start after the sim"
    assert err[0] < 0.5, f"first valid pose {err[0]:.2f} m off: not started from the hint"
    good = err < CONVERGED_M
    held = [t for t in stamps[good] if t + HOLD_SIM_S <= stamps[-1]
            and good[(stamps >= t) & (stamps <= t + HOLD_SIM_S)].all()]
    print(f"{world}: first valid pose at {stamps[0]:.2f} s, {err[0] * 100:.1f} cm off; "
          f"final {err[-1] * 100:.2f} cm; converged at "
          f"{(held[0] - stamps[0]) if held else math.nan:.2f} s after it")
    assert held, f"never below {CONVERGED_M} m for {HOLD_SIM_S} s: final error {err[-1]:.3f} m"
    assert held[0] - stamps[0] <= CONVERGE_WITHIN_SIM_S
    assert err[stamps >= held[0]].max() < CONVERGED_M
