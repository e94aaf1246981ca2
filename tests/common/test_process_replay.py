"""Process replay on a pure core (``common.process_replay``): a replay of a replay is exact, a
changed core makes the diff fail and says where, served queries and the core's own requests are
answered from the log, and submitted work completes at the logged reply's time."""

from __future__ import annotations

from concurrent.futures import Future

import numpy as np
import pytest

from common import messages as m
from common.process_replay import Exchange, LogPorts, ReplayError, Sample, diff, replay
from common.runner import Input, Inputs, Out, Spec
from services.local_planner.config import LocalPlannerConfig
from services.local_planner.core import LocalPlannerCore

NS = 1_000_000_000


def drive_log(seconds: float = 4.0) -> list[Sample]:
    """A robot driving along +x at 0.4 m/s, an empty cloud, one goal 3 m ahead at t = 0.2 s."""
    records = []
    for i in range(int(seconds * 50)):
        t = i * 0.02
        records.append(Sample("pose", int(t * NS) + 1, m.PoseEstimate(
            stamp=t, x_m=0.4 * t, covariance=np.eye(3) * 1e-4)))
        records.append(Sample("odom", int(t * NS), m.Odometry(stamp=t, x_m=0.4 * t, v_mps=0.4)))
        if i % 5 == 0:
            records.append(Sample("cloud2d", int(t * NS) + 2, m.Cloud2D(
                stamp=t, points=np.zeros((0, 2), np.float32))))
    records.append(Sample("goal", int(0.2 * NS) + 3, m.Goal(stamp=0.2, goal_id="g1", x_m=3.0)))
    return records


def planner(**overrides):
    cfg = LocalPlannerConfig(virtual_boundary=False, **overrides)
    return lambda _ports: LocalPlannerCore(cfg)


def test_a_replay_of_the_same_log_is_exact():
    log = drive_log()
    first = replay(planner(), log, service="local_planner")
    second = replay(planner(), log, service="local_planner")
    assert first.steps > 60 and first.inputs_fed > 200
    names = {s.name for s in first.outputs}
    assert {"cmd_vel", "goal_status"} <= names
    result = diff(first.outputs, second.outputs)
    assert result.ok, result.report()
    assert "replay matches the reference" in result.report()


def test_a_changed_core_makes_the_diff_fail_and_says_where():
    log = drive_log()
    reference = replay(planner(), log, service="local_planner").outputs
    changed = replay(planner(planner="pure_pursuit"), log, service="local_planner").outputs
    result = diff(reference, changed)
    assert not result.ok
    cmd = next(k for k in result.keys if k.name == "cmd_vel")
    assert not cmd.ok and "CmdVel." in cmd.first
    assert "DIFFERS" in result.report()


def test_tolerances_are_per_key():
    a = [Sample("pose", 0, m.PoseEstimate(stamp=1.0, x_m=1.0, covariance=np.eye(3)))]
    b = [Sample("pose", 0, m.PoseEstimate(stamp=1.0, x_m=1.005, covariance=np.eye(3)))]
    assert not diff(a, b).ok
    assert diff(a, b, tolerances={"pose": 0.01}).ok
    assert not diff(a, b + b, tolerances={"pose": 0.01}).ok  # one sample too many


class Asker:
    """A core that serves obstacles queries and asks the planner once, off the loop."""

    spec = Spec(inputs=(Input("clock"),), trigger="clock", outputs=("plan",),
                serves=("obstacles",))

    def __init__(self, ports) -> None:
        self.ports = ports
        self.future: Future | None = None

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        if self.future is None:
            self.future = self.ports.submit(self.ports.request, "coverage_plan",
                                            m.CoveragePlanRequest(stamp=now_s))
        if self.future.done():
            reply = self.future.result()
            self.future = Future()  # ask once
            return [("plan", m.Path(stamp=now_s, poses=np.zeros((0, 3)), label=reply.message))]
        return []

    def handle(self, name, request, now_s):
        return m.Reply(stamp=now_s, code="OK", message=request.action)

    def invalid(self, name, reason):
        return m.Reply(stamp=0.0, code="INVALID_REQUEST", message=reason)


def test_requests_are_answered_from_the_log_at_the_logged_time():
    log: list = [Sample("clock", i * NS // 10, m.Clock(stamp=i / 10)) for i in range(30)]
    log.append(Exchange("coverage_plan", int(1.25 * NS), m.CoveragePlanRequest(stamp=0.0),
                        m.CoveragePlanReply(stamp=1.25, message="plan-from-log",
                                              poses=np.zeros((0, 3)))))
    log.append(Exchange("obstacles", int(2.0 * NS), m.ObstacleRequest(stamp=2.0, action="list"),
                        m.Reply(stamp=2.0, code="OK", message="list")))
    result = replay(Asker, log, service="asker")
    plans = [s for s in result.outputs if s.name == "plan"]
    assert len(plans) == 1 and plans[0].msg.label == "plan-from-log"
    assert plans[0].msg.stamp == 1.3  # the first tick after the reply's log time
    replies = [s for s in result.outputs if s.name == "obstacles"]
    assert [r.reply.message for r in replies] == ["list"]


def test_a_request_the_log_cannot_answer_is_named():
    ports = LogPorts("svc", [])
    with pytest.raises(ReplayError, match="svc asked map"):
        ports.request("map", m.MapRequest(stamp=0.0))
    assert ports.unanswered == ["map"]


def test_cores_built_offline_neither_restore_nor_write_the_stack_files(monkeypatch):
    """``covnav replay`` and the replay tier build the tracker and the executive with no state
    path, whatever the environment says: nothing restored (the replay is deterministic) and no
    file of a running stack overwritten."""
    from common import cores
    from common.service import parse_config
    from services.coverage_tracker.config import TrackerConfig
    from services.executive.config import ExecutiveConfig
    monkeypatch.setenv("COVNAV_EXECUTIVE_CHECKPOINT_PATH", "/tmp/live_stack_checkpoint.json")
    monkeypatch.setenv("COVNAV_COVERAGE_TRACKER_STATE_PATH", "/tmp/live_stack_state.npz")
    executive, _, _ = parse_config("executive", ExecutiveConfig, "",
                                   list(cores.OFFLINE_OPTIONS["executive"]))
    tracker, _, _ = parse_config("coverage_tracker", TrackerConfig, "",
                                 list(cores.OFFLINE_OPTIONS["coverage_tracker"]))
    assert executive.checkpoint_path == "" and tracker.state_path == ""
