"""A full coverage mission (every service a process) that survives what operators do to it: at 30 %
coverage the DWA local planner is stopped and the forward-only one started in its place; at 55 %
the coverage tracker is SIGKILLed and restarted, and the DWA is swapped back in. The mission
still succeeds, without collisions, both planners drove goals of it, and the restarted tracker
has lost at most its save interval of coverage.

The swap back bounds the forward-only planner's share of the mission to the room's middle: left
to the end it drove the lane ends in the room's corners, where a forward-only base can be stranded
(it can neither turn nor back out; seen on fresh clones, every later waypoint failing with no
progress until the 600 s limit). That is a known limit of the base, not what this test is about.
"""

from __future__ import annotations

import os
import signal
import time
import uuid

import pytest
from e2e_harness import REPO, wait_alive

from common import messages as m
from common.bus import Fifo, Latest, Node, bus_from_env
from common.demo import private_group
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e

SWAP_AT, KILL_AT = 0.30, 0.55
WALL_TIMEOUT_S = 600.0


def _can_turn(gt: m.GroundTruth | None) -> bool:
    """The robot is where the forward-only planner can turn: swapped in at a lane end in a
    corner of the room (0.55 m and 0.7 m from two walls, seen on a fresh clone) it can neither
    turn nor back out, and every later waypoint fails with no progress; a known limit of a
    forward-only base, not what this test is about."""
    return gt is not None and min(gt.x_m, gt.y_m, 6.0 - gt.x_m, 6.0 - gt.y_m) >= 0.8


def _start(specs, names, env, log) -> Stack:
    stack = Stack([s for s in specs if s.name in names], env=env, log_stream=log)
    stack.start()
    return stack


def test_mission_completes_through_a_planner_swap_and_a_tracker_kill(stack_log, tmp_path):
    specs = [s for s in load_compose(REPO / "compose.yaml") if s.name != "recorder"]
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_SPEED": "max",
           "COVNAV_SIM_MAP_DIR": str(tmp_path / "maps"),
           "COVNAV_COVERAGE_TRACKER_STATE_PATH": str(tmp_path / "coverage.npz"),
           "COVNAV_EXECUTIVE_CHECKPOINT_PATH": str(tmp_path / "executive_checkpoint.json"),
           "COVNAV_SIM_CHECKPOINT_PATH": str(tmp_path / "sim_checkpoint.json"),
           "COVNAV_COVERAGE_TRACKER_SAVE_INTERVAL_S": "1.0"}
    log = stack_log.open("w")
    stack = _start(specs, [s.name for s in specs], env, log)
    extra: list[Stack] = []
    try:
        with Node("test", bus_from_env(group=group)) as node:
            wait_alive(node, [s.name for s in specs])
            progress = node.subscribe("progress", Latest[m.CoverageProgress]())
            state = node.subscribe("executive_state", Latest[m.ExecutiveState]())
            truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
            statuses = node.subscribe("goal_status", Fifo[m.GoalStatus](maxlen=4096))
            drivers: set[str] = set()  # the planners that reached goals of the mission
            last_goal: m.GoalStatus | None = None
            mission_id = f"disrupt-{uuid.uuid4().hex[:6]}"
            # goal by goal: what is tested is surviving the swap and the kill; continuous
            # execution has its own mission test (with the forward-only planner swapped in for
            # 70 % of the room it took this test from ~100 to 396 s wall, over the suite's budget)
            reply = node.request("mission", m.MissionCommand(
                stamp=0.0, command="start", mission_id=mission_id, execution="waypoints"),
                timeout_s=10.0)
            assert isinstance(reply, m.ExecutiveState), reply
            assert reply.mission_state is m.MissionState.RUNNING, reply

            def fraction() -> float:
                p = progress.peek()
                return p.fraction if p is not None and p.mission_id == mission_id else 0.0

            swapped = killed = False
            before_kill = after_kill = 0.0
            deadline = time.monotonic() + WALL_TIMEOUT_S
            final = None
            while time.monotonic() < deadline:
                st = state.take_new(0.5) or state.peek()
                for last_goal in statuses.drain():
                    if last_goal.state == "succeeded":
                        drivers.add(last_goal.planner)
                if st is not None and st.mission_id == mission_id and st.mission_state.finished:
                    final = st
                    break
                if not swapped and fraction() >= SWAP_AT and _can_turn(truth.peek()):
                    os.killpg(stack.procs["local_planner"].pid, signal.SIGTERM)
                    stack.procs["local_planner"].wait(timeout=20)
                    extra.append(_start(specs, ["local_planner"],
                                        {**env, "COVNAV_LOCAL_PLANNER_PLANNER": "pure_pursuit"}, log))
                    swapped = True
                elif swapped and not killed and fraction() >= KILL_AT:
                    time.sleep(1.0)  # let the tracker pass a save interval of sim time
                    before_kill = fraction()
                    os.killpg(stack.procs["coverage_tracker"].pid, signal.SIGKILL)
                    stack.procs["coverage_tracker"].wait(timeout=10)
                    swapped_in = extra[-1]
                    swapped_in.stop()  # ... and the DWA back in place of the forward-only planner
                    extra.append(_start(specs, ["coverage_tracker", "local_planner"], env, log))
                    wait_alive(node, ["coverage_tracker", "local_planner"])
                    status = node.request("coverage_cmd", m.CoverageCommand(stamp=0.0),
                                          timeout_s=10.0)
                    assert isinstance(status, m.CoverageStatus)
                    after_kill = status.fraction
                    killed = True
            assert swapped and killed, f"mission ended before the disruptions ({fraction():.2f})"
            st, gt = state.peek(), truth.peek()
            assert final is not None, (
                f"mission did not end in {WALL_TIMEOUT_S:.0f} s wall: coverage {fraction():.3f}, "
                f"sim {gt.stamp if gt else float('nan'):.0f} s, robot at "
                f"{(round(gt.x_m, 2), round(gt.y_m, 2), round(gt.yaw_rad, 2)) if gt else None}, "
                f"waypoint {st.waypoint_index if st else '?'}/{st.waypoints_total if st else '?'}, "
                f"reached {st.waypoints_reached if st else '?'}, failed "
                f"{st.waypoints_failed_by_reason if st else '?'}, last goal {last_goal}")
            assert final.mission_state is m.MissionState.SUCCEEDED, final
            assert after_kill >= before_kill - 0.05, (before_kill, after_kill)
            assert fraction() >= 0.88
            gt = truth.peek()
            assert gt is not None and gt.collisions == 0
            assert drivers == {"dwa", "pure_pursuit"}, drivers  # both drove goals of the mission
    finally:
        for s in extra:
            s.stop()
        stack.stop()
        log.close()
