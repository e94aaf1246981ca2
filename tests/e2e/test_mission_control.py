"""``covnav mission`` against one small running stack, shared by the cases to keep the e2e tier
short: tiny_room, a 2 m x 1.5 m box of it, the ground-truth localizer, no recorder.

- pause, resume, cancel through ``covnav mission``: the pause stops the robot (a zero command
  within 0.5 s of sim time, standing still once the base has braked), the resume goes on with
  the same plan from the goal it was driving to, the cancel ends the mission;
- an executive SIGKILL mid-mission (started with ``--resume``: the tracker keeps the coverage of
  the canceled one): the restarted executive resumes the mission from its checkpoint (same
  mission, plan and section, at the checkpointed waypoint or later) and drives on, the tracker's
  coverage kept;
- against no stack, ``covnav mission`` says so within 5 s (its own wait, in this process).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from e2e_harness import REPO, running, wait_alive

from common import messages as m
from common.bus import Fifo, Latest, Node
from common.demo import private_group
from common.launcher import Stack, load_compose

pytestmark = pytest.mark.e2e

SERVICES = ["sim", "perception", "localizer", "cpp_planner", "local_planner", "coverage_tracker",
            "executive"]
# at twice real time, not as fast as it goes: the kill test's resumed mission has 3 waypoints
# left, and at --speed max they were driven (the mission done) before the kill landed
ENV = {"COVNAV_SIM_WORLD": "tiny_room", "COVNAV_LOCALIZER_METHOD": "ground_truth",
       "COVNAV_SIM_SPEED": "2"}
REGION = "1.5,1.5 3.5,3.0"
STOP_S = 0.5  # the pause's zero command comes within this much sim time
MAX_DECEL_MPS2 = 1.5  # the sim's linear braking limit (services/sim/config.py)
STILL_MPS, STILL_RADPS = 0.01, 0.02


@dataclass
class Ctx:
    stack: Stack
    node: Node
    tmp: Path
    state: Latest[m.ExecutiveState]

    def mission(self, *args: str) -> tuple[int, dict]:
        """``covnav mission ARGS --json`` on this stack: exit code, the JSON state."""
        code, doc, _took = covnav_mission(self.stack.extra_env["COVNAV_ZENOH_GROUP"], *args)
        return code, doc

    def status(self) -> m.ExecutiveState:
        reply = self.node.request("mission", m.MissionCommand(stamp=0.0), timeout_s=10.0)
        assert isinstance(reply, m.ExecutiveState)
        return reply

    def wait(self, what: str, cond: Callable[[m.ExecutiveState], bool],
             timeout_s: float = 60.0) -> m.ExecutiveState:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st = self.state.take_new(0.5) or self.state.peek()
            if st is not None and cond(st):
                return st
        raise AssertionError(f"{what}: not within {timeout_s} s; last state {self.state.peek()}")

    def coverage(self) -> m.CoverageStatus:
        reply = self.node.request("coverage_cmd", m.CoverageCommand(stamp=0.0), timeout_s=10.0)
        assert isinstance(reply, m.CoverageStatus)
        return reply


def covnav_mission(group: str, *args: str) -> tuple[int, dict, float]:
    """``covnav mission ARGS --json`` on the stack of ``group``: exit code, the JSON state (or
    the stderr when none came), wall seconds."""
    env = {**os.environ, "COVNAV_ZENOH_GROUP": group}
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "common.cli", "mission", *args, "--json"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    took = time.monotonic() - t0
    lines = proc.stdout.strip().splitlines()
    return proc.returncode, json.loads(lines[-1]) if lines else {"stderr": proc.stderr}, took


@pytest.fixture(scope="module")
def ctx(tmp_path_factory) -> Iterator[Ctx]:
    tmp = tmp_path_factory.mktemp("mission_control")
    with running(SERVICES, tmp / "stack.log", env=ENV) as (stack, node):
        yield Ctx(stack, node, tmp, node.subscribe("executive_state", Latest[m.ExecutiveState]()))


def test_no_stack_is_said_within_5_s(capsys):
    """In this process: the command's own wait (opening the session, the probe); starting an
    interpreter adds 1-2 s on a quiet machine (``covnav mission status`` took 2.9 s in all)."""
    from common.mission_cli import main
    t0 = time.monotonic()
    code = main(["status", "--group", private_group()])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert code == 1 and took < 5.0, (code, took)
    assert "no executive answered" in err and "covnav up" in err


def test_pause_stops_the_robot_resume_goes_on_with_the_same_plan_and_cancel_ends_it(ctx):
    node = ctx.node
    odom = node.subscribe("odom", Fifo[m.Odometry](50_000))
    cmds = node.subscribe("cmd_vel", Fifo[m.CmdVel](50_000))
    goals = node.subscribe("goal", Fifo[m.Goal](1_000))
    plans = node.subscribe("plan", Fifo[m.Path](100))
    code, started = ctx.mission("start", "--region", REGION, "--mission-id", "prc")
    assert code == 0 and started["mission_state"] == "running", started
    ctx.wait("the robot drives its first plan", lambda st: st.mission_id == "prc" and st.plans >= 1
             and st.waypoints_reached >= 1 and st.waypoint_index >= 1)

    code, paused = ctx.mission("pause")
    assert code == 0 and paused["mission_state"] == "paused", paused
    t_pause = paused["stamp"]
    plan = plans.drain()[-1].poses  # the plan being executed
    time.sleep(2.0)  # a few seconds of sim time paused
    odom_after = [o for o in odom.drain() if o.stamp >= t_pause]
    moving_at_pause = max(abs(o.v_mps) for o in odom_after[:5])
    zero = next((c.stamp for c in cmds.drain() if c.stamp >= t_pause and c.v_mps == c.w_radps == 0),
                None)
    assert zero is not None and zero - t_pause <= STOP_S, (t_pause, zero)
    still_by = t_pause + STOP_S + moving_at_pause / MAX_DECEL_MPS2
    late = [o for o in odom_after if o.stamp >= still_by]
    assert late and all(abs(o.v_mps) < STILL_MPS and abs(o.w_radps) < STILL_RADPS for o in late), \
        (t_pause, moving_at_pause, [(o.stamp, o.v_mps, o.w_radps) for o in late[:5]])
    moving = [o.stamp for o in odom_after if abs(o.v_mps) >= STILL_MPS or abs(o.w_radps) >= STILL_RADPS]
    print(f"pause at t={t_pause:.2f} s sim, {moving_at_pause:.2f} m/s: zero command after "
          f"{zero - t_pause:.2f} s, still after {(moving[-1] if moving else t_pause) - t_pause:.2f} s")
    during = ctx.wait("paused", lambda st: st.mission_state is m.MissionState.PAUSED)
    goals.drain()

    code, resumed = ctx.mission("resume")
    assert code == 0 and resumed["mission_state"] == "running", resumed
    ctx.wait("a waypoint reached after the resume",
             lambda st: st.waypoints_reached > during.waypoints_reached)
    first = next(g for g in goals.drain() if not g.cancel)
    # the same plan, from the waypoint it was driving to, under a new goal id; no replan first
    assert (first.x_m, first.y_m) == tuple(plan[during.waypoint_index][:2]), first
    assert first.goal_id.endswith("r1") and all(p.stamp > first.stamp for p in plans.drain())

    code, canceled = ctx.mission("cancel")
    assert code == 0 and canceled["mission_state"] == "canceled", canceled
    status = ctx.status()
    assert status.mission_state is m.MissionState.CANCELED and status.mission_id == "prc"


def test_an_executive_sigkill_resumes_the_mission_from_its_checkpoint(ctx):
    before_start = ctx.coverage()
    # goal by goal: continuous execution can finish this small area's last waypoints before the
    # kill lands (seen on a loaded fresh clone: the restarted executive found the mission done)
    code, started = ctx.mission("start", "--region", REGION, "--resume", "--mission-id", "kill",
                                "--execution", "waypoints")
    assert code == 0 and started["mission_state"] == "running", started
    kept = ctx.coverage()  # --resume: the coverage of the canceled mission stays
    assert kept.mission_id == "kill" and before_start.fraction > 0.1
    assert kept.fraction >= before_start.fraction - 0.01
    checkpoint = ctx.tmp / "executive_checkpoint.json"
    st = ctx.wait("the robot drives its plan", lambda st: st.mission_id == "kill"
                  and st.plans >= 1 and st.waypoints_reached >= 1)
    deadline = time.monotonic() + 30.0
    while (doc := json.loads(checkpoint.read_text()))["counts"]["waypoints_reached"] < 1:
        assert time.monotonic() < deadline, "no checkpoint after the first waypoint"
        time.sleep(0.2)
    covered = ctx.coverage().fraction

    proc = ctx.stack.procs["executive"]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    spec = next(s for s in load_compose(REPO / "compose.yaml") if s.name == "executive")
    again = Stack([spec], env=ctx.stack.extra_env,
                  log_stream=(ctx.tmp / "executive_again.log").open("w"))
    again.start()
    try:
        wait_alive(ctx.node, ["executive"])
        resumed = ctx.wait("the restarted executive's state", lambda s: s.stamp > st.stamp
                           and "resumed from the checkpoint" in s.message, timeout_s=30.0)
        assert resumed.mission_id == "kill" and resumed.mission_state is m.MissionState.RUNNING
        assert (resumed.section, resumed.plans) == (doc["sections"]["current"], doc["counts"]["plans"])
        assert resumed.waypoint_index >= doc["plan"]["waypoint"]
        # it drives on: a waypoint past the checkpoint's (or the end, when that one was the last)
        ctx.wait("a waypoint reached by the resumed executive", lambda s: s.mission_state.finished
                 or s.waypoints_reached > max(resumed.waypoints_reached, doc["counts"]
                                              ["waypoints_reached"]))
        after = ctx.coverage()
        assert after.mission_id == "kill" and after.fraction >= covered
    finally:
        again.stop()
