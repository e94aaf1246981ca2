"""Swap the local planner while a goal sequence runs: SIGTERM the DWA process mid-goal, start a
pure-pursuit one; the executive-style re-send (every second until a terminal status) makes the
new process take the current goal over and the sequence completes, without collisions."""

from __future__ import annotations

import math
import os
import random
import signal
import time
from pathlib import Path

import pytest

from common import messages as m
from common.bus import Fifo, Latest, Node, bus_from_env
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
SERVICES = ("sim", "perception", "localizer", "local_planner")
GOALS = ((3.5, 1.0), (3.5, 4.5), (1.5, 4.5))  # indoor_square, start (1, 1, 0)
SWAP_DURING = 1  # index of the goal during which the planner is replaced
WALL_TIMEOUT_S = 150.0


def test_goal_sequence_survives_a_planner_swap(tmp_path):
    group = f"224.0.0.224:{random.Random().randrange(20_000, 60_000)}"
    env = {
        "COVNAV_ZENOH_GROUP": group,
        "COVNAV_SIM_SPEED": "max",
        "COVNAV_LOCALIZER_METHOD": "ground_truth",
        "COVNAV_LOCAL_PLANNER_PLANNER": "dwa",
        "COVNAV_SIM_MAP_DIR": str(tmp_path / "maps"),
        "COVNAV_SIM_CHECKPOINT_PATH": str(tmp_path / "sim_checkpoint.json"),
    }
    specs = {s.name: s for s in load_compose(REPO / "compose.yaml") if s.name in SERVICES}
    log = (tmp_path / "stack.log").open("w")
    stack = Stack(list(specs.values()), env=env, log_stream=log)
    replacement = Stack(
        [specs["local_planner"]],
        env={**env, "COVNAV_LOCAL_PLANNER_PLANNER": "pure_pursuit"},
        log_stream=log,
    )
    stack.start()
    try:
        with Node("swap_test", bus_from_env(group=group)) as node:
            finals = _run_sequence(node, stack, replacement)
            collisions = _ground_truth_collisions(node)
    finally:
        replacement.stop()
        stack.stop()
        log.close()
    assert [f.state for f in finals] == ["succeeded"] * len(GOALS), [f.reason for f in finals]
    assert finals[0].planner == "dwa"
    assert finals[SWAP_DURING].planner == "pure_pursuit"
    assert collisions == 0


def _run_sequence(node: Node, stack: Stack, replacement: Stack) -> list[m.GoalStatus]:
    pub = node.publisher("goal")
    status = node.subscribe("goal_status", Fifo(1000))
    clock = node.subscribe("clock", Latest())
    deadline = time.monotonic() + WALL_TIMEOUT_S
    while "local_planner" not in node.alive_services() or clock.peek() is None:
        assert time.monotonic() < deadline, "stack did not come up"
        time.sleep(0.3)
    finals: list[m.GoalStatus] = []
    for index, (x_m, y_m) in enumerate(GOALS):
        goal = m.Goal(stamp=clock.peek().stamp, goal_id=f"swap-{index}", x_m=x_m, y_m=y_m,
                      tolerance_m=0.15, timeout_s=60.0)
        final, next_send, swapped = None, 0.0, False
        while final is None:
            assert time.monotonic() < deadline, f"goal {index} unfinished"
            if time.monotonic() >= next_send:
                pub.put(goal)  # the executive re-sends until it hears a terminal status
                next_send = time.monotonic() + 1.0
            reply = status.get(0.1)
            if reply is None or reply.goal_id != goal.goal_id:
                continue
            if reply.state == "active" and index == SWAP_DURING and not swapped:
                swapped = True  # the DWA accepted it and drives: replace it now
                _swap(stack, replacement)
            elif reply.state != "active":
                final = reply
        finals.append(final)
    return finals


def _swap(stack: Stack, replacement: Stack) -> None:
    """SIGTERM the running local planner, wait for it to exit, start the other planner."""
    old = stack.procs["local_planner"]
    stack.stopping = True  # an expected exit: the stack does not report it
    os.killpg(old.pid, signal.SIGTERM)
    old.wait(timeout=10.0)
    replacement.start()


def _ground_truth_collisions(node: Node) -> float:
    truth = node.subscribe("ground_truth", Latest())
    deadline = time.monotonic() + 5.0
    while truth.peek() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    sample = truth.peek()
    return sample.collisions if sample is not None else math.inf
