"""The executive's core ticked through ``common.runner.Loop`` with a fake clock, fake planner and
tracker replies and a fake local planner: start, pause, resume, cancel, status, the refusals, and
a mission ticked to SUCCEEDED."""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from common import messages as m
from common.bus import RequestError
from common.grid import FREE_PX, GridSpec, OccupancyMap, encode_png
from common.mapclient import KnownMap
from common.runner import Loop
from services.executive.config import ExecutiveConfig
from services.executive.core import ExecutiveCore

SHAPE = (40, 60)
DT_S = 0.125  # clock period: every sample is a tick at the default 10 Hz (exact in binary)


def known_map() -> KnownMap:
    image = np.full(SHAPE, FREE_PX, np.uint8)
    return KnownMap(OccupancyMap(image, GridSpec(0.1, 0.0, 0.0, SHAPE[1], SHAPE[0])),
                    np.ones(SHAPE, bool))


def plan(n: int) -> m.CoveragePlanReply:
    poses = np.stack([np.linspace(1, 5, n), np.full(n, 1.0), np.zeros(n)], axis=1)
    return m.CoveragePlanReply(stamp=0.0, poses=poses)


NO_PLAN = m.CoveragePlanReply(stamp=0.0, code="NO_COVERABLE_AREA", poses=np.zeros((0, 3)))


class FakeRequests:
    """The runner's ``Ports``: the tracker and the planner answer at once, on the caller's thread."""

    service, robot = "executive", "r1"

    def __init__(self, plans: list[m.CoveragePlanReply], *,
                 reset_code: m.CoverageCode = m.CoverageCode.OK, tracker_up: bool = True) -> None:
        self.plans = list(plans)
        self.reset_code, self.tracker_up = reset_code, tracker_up
        self.sent: list[tuple[str, m.Message]] = []

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        self.sent.append((name, msg))
        if name == "coverage_plan":
            return self.plans.pop(0)
        assert isinstance(msg, m.CoverageCommand)
        if not self.tracker_up:
            raise RequestError(f"{name}: no reply within {timeout_s:.1f} s")
        if msg.action == m.CoverageAction.RESET:
            return m.CoverageStatus(stamp=msg.stamp, code=self.reset_code, mission_id=msg.mission_id)
        return m.CoverageStatus(stamp=msg.stamp, covered_png=msg.region_png)  # all still uncovered

    def submit(self, fn, *args) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:  # as the worker thread would hand it over
            future.set_exception(exc)
        return future

    def asked(self, name: str) -> list[m.Message]:
        return [msg for n, msg in self.sent if n == name]


class Robot:
    """The clock, the pose and a local planner that reaches each goal by the next tick."""

    def __init__(self, plans: list[m.CoveragePlanReply], cfg: ExecutiveConfig | None = None, *,
                 checkpoint_path: Path | None = None, t0: float = 0.0, **kw) -> None:
        self.requests = FakeRequests(plans, **kw)
        self.loop = Loop(ExecutiveCore(cfg or ExecutiveConfig(), known_map(), self.requests,
                                       checkpoint_path=checkpoint_path))
        self.core = self.loop.core
        assert isinstance(self.core, ExecutiveCore)
        self.t = t0
        self.reach_goals = True
        self.reverses = False  # of the fake local planner (True: wall lanes are asked for)
        self.out: list[tuple[str, m.Message]] = []

    def tick(self, n: int = 1) -> list[tuple[str, m.Message]]:
        """``n`` clock samples, each a step; the outputs of these steps."""
        start = len(self.out)
        for _ in range(n):
            self.t += DT_S
            self.loop.offer("pose", m.PoseEstimate(stamp=self.t, x_m=1.0, y_m=1.0,
                                                   covariance=np.eye(3)))
            self.loop.offer("clock", m.Clock(stamp=self.t))
            out = self.loop.tick()
            assert out is not None, "every clock sample is a tick"
            self.out.extend(out)
            for name, goal in out:
                if name == "goal" and self.reach_goals and isinstance(goal, m.Goal) \
                        and not goal.cancel:
                    self.loop.offer("goal_status", m.GoalStatus(
                        stamp=self.t, goal_id=goal.goal_id, state=m.GoalState.SUCCEEDED.value,
                        reverses=self.reverses))
        return self.out[start:]

    def command(self, command: str, **kw) -> m.ExecutiveState:
        reply = self.loop.answer("mission", m.MissionCommand(stamp=0.0, command=command, **kw))
        assert isinstance(reply, m.ExecutiveState)
        return reply

    def run_until_finished(self, ticks: int = 200) -> m.ExecutiveState:
        for _ in range(ticks):
            self.tick()
            state = self.command("status")
            if state.mission_state.finished:
                return state
        raise AssertionError(f"not finished after {ticks} ticks: {self.command('status')}")


def of(out: list[tuple[str, m.Message]], name: str) -> list:
    return [msg for n, msg in out if n == name]


def test_a_mission_is_ticked_to_success_with_fake_planner_replies_and_goal_statuses():
    robot = Robot([plan(3), NO_PLAN])
    robot.tick(2)  # idle: the state goes out at its rate, nothing else
    assert {n for n, _ in robot.out} == {"executive_state"}
    started = robot.command("start", mission_id="m1", algorithm="grid_tsp")
    assert started.mission_state is m.MissionState.RUNNING and started.mission_id == "m1"
    reset = robot.requests.asked("coverage_cmd")[0]
    assert reset.action == m.CoverageAction.RESET and reset.mission_id == "m1"
    first = robot.tick()
    assert first[0][0] == "area" and first[0][1].mission_id == "m1"  # the area before any goal
    final = robot.run_until_finished()
    assert final.mission_state is m.MissionState.SUCCEEDED
    assert final.plans == 1 and final.waypoints_reached == 3 and final.waypoints_failed == 0
    assert [g.goal_id for g in of(robot.out, "goal")] == ["m1-1", "m1-2", "m1-3"]
    assert [p.label for p in of(robot.out, "plan")] == ["m1/s0"]
    assert robot.requests.asked("coverage_plan")[0].algorithm == "grid_tsp"
    ended = [s for s in of(robot.out, "executive_state") if s.mission_state.finished]
    assert ended and ended[0].mission_state is m.MissionState.SUCCEEDED  # at once, not at the rate
    after = robot.tick(10)  # a finished mission: its state still goes out, no goals and no area
    assert {n for n, _ in after} == {"executive_state"}


def test_pause_cancels_the_current_goal_and_resume_goes_on_with_the_same_plan():
    robot = Robot([plan(4), plan(2), NO_PLAN])
    robot.reach_goals = False
    robot.command("start", mission_id="p")
    robot.tick(3)
    goal = of(robot.out, "goal")[-1]
    paused = robot.command("pause")
    assert paused.mission_state is m.MissionState.PAUSED
    out = robot.tick()
    cancels = [g for g in of(out, "goal") if g.cancel]
    assert [g.goal_id for g in cancels] == [goal.goal_id]  # sent with the next step
    out = robot.tick(20)  # 2.5 s paused: no goal, the state and the area at the state rate
    assert of(out, "goal") == [] and len(of(out, "area")) == len(of(out, "executive_state")) >= 4
    assert all(s.mission_state is m.MissionState.PAUSED for s in of(out, "executive_state"))
    assert robot.command("pause").message == "cannot 'pause' while paused"
    assert robot.command("resume").mission_state is m.MissionState.RUNNING
    robot.reach_goals = True
    plans_before = len(robot.requests.asked("coverage_plan"))
    out = robot.tick()
    resent = of(out, "goal")
    # the goal it was driving to, again, under a new id (the old one's answer is "canceled")
    assert [(g.x_m, g.y_m, g.goal_id) for g in resent] == [(goal.x_m, goal.y_m, f"{goal.goal_id}r1")]
    assert len(robot.requests.asked("coverage_plan")) == plans_before  # no new plan
    assert robot.command("status").waypoint_index == int(goal.goal_id.split("-")[1]) - 1
    final = robot.run_until_finished()
    assert final.mission_state is m.MissionState.SUCCEEDED and final.plans == 2
    assert final.waypoints_total == 6 and final.waypoints_reached == 6 - final.waypoints_failed


def test_cancel_stops_the_mission_for_good_and_a_new_one_may_start():
    robot = Robot([plan(4), plan(4)])
    robot.reach_goals = False
    robot.command("start", mission_id="c1")
    robot.tick(3)
    goal = of(robot.out, "goal")[-1]
    assert robot.command("cancel").mission_state is m.MissionState.CANCELED
    out = robot.tick(10)
    assert [(g.goal_id, g.cancel) for g in of(out, "goal")] == [(goal.goal_id, True)]
    assert of(out, "area") == []
    assert robot.command("resume").message == "cannot 'resume' while canceled"
    again = robot.command("start", mission_id="c2")
    assert again.mission_state is m.MissionState.RUNNING and again.mission_id == "c2"


def test_status_reports_the_mission_without_changing_it():
    robot = Robot([plan(4)])
    assert robot.command("status").mission_state is m.MissionState.IDLE
    robot.reach_goals = False
    robot.command("start", mission_id="s", sections=2)
    robot.tick(3)
    status = robot.command("status")
    assert status.mission_state is m.MissionState.RUNNING and status.mission_id == "s"
    assert status.sections_total == 2 and status.plans == 1 and status.waypoints_total == 4
    assert status.tree and status.tree[0][0] == "Mission"
    assert status.stamp == pytest.approx(robot.t)


@pytest.mark.parametrize("command", ["pause", "resume", "cancel"])
def test_without_a_mission_there_is_nothing_to_control(command):
    reply = Robot([]).command(command)
    assert reply.mission_state is m.MissionState.IDLE and reply.message == f"no mission to {command}"


def test_a_second_start_and_a_resume_while_running_are_refused():
    robot = Robot([plan(4)])
    robot.command("start", mission_id="first")
    assert robot.command("start", mission_id="second").message == \
        "mission first is running; cancel first"
    assert robot.command("resume").message == "cannot 'resume' while running"
    assert robot.command("status").mission_id == "first"


@pytest.mark.parametrize("kw, match", [
    ({"region_png": b"\x89PNG\r\n\x1a\nnot an image"}, "region:"),
    ({"region_png": encode_png(np.ones((10, 10), bool))}, "region is (10, 10), map is (40, 60)"),
    ({"sections": 0}, "sections must be >= 1"),
])
def test_a_start_the_executive_cannot_carry_out_is_refused(kw, match):
    robot = Robot([plan(4)])
    reply = robot.command("start", mission_id="bad", **kw)
    assert reply.mission_state is m.MissionState.IDLE and match in reply.message
    assert robot.requests.sent == []  # refused before the tracker is reset
    assert of(robot.tick(5), "goal") == []


@pytest.mark.parametrize("kw, match", [
    ({"reset_code": m.CoverageCode.INVALID_REQUEST}, "coverage tracker refused the reset"),
    ({"tracker_up": False}, "coverage tracker: coverage_cmd: no reply"),
])
def test_a_start_the_tracker_does_not_take_is_refused(kw, match):
    robot = Robot([plan(4)], **kw)
    reply = robot.command("start", mission_id="t")
    assert reply.mission_state is m.MissionState.IDLE and match in reply.message
    assert of(robot.tick(5), "area") == []


def test_a_command_that_does_not_decode_is_answered_with_the_state():
    robot = Robot([])
    reply = robot.loop.invalid("mission", "not msgpack")
    assert isinstance(reply, m.ExecutiveState)
    assert reply.message == "invalid mission command: not msgpack"
    assert reply.mission_state is m.MissionState.IDLE


def test_goal_statuses_that_arrive_while_paused_are_not_lost():
    robot = Robot([plan(2), NO_PLAN])
    robot.reach_goals = False
    robot.command("start", mission_id="q")
    robot.tick(2)
    goal = of(robot.out, "goal")[-1]
    robot.command("pause")
    robot.loop.offer("goal_status", m.GoalStatus(stamp=robot.t, goal_id=goal.goal_id,
                                                 state=m.GoalState.CANCELED.value, reverses=False))
    robot.tick(3)
    assert robot.loop.core.ports.goal_status(goal.goal_id).state == "canceled"  # type: ignore[attr-defined]


def test_a_service_seen_alive_then_gone_is_reported_down_until_it_is_back():
    robot = Robot([plan(3)])
    for alive, down in ((frozenset({"sim", "local_planner", "executive"}), []),
                        (frozenset({"sim", "executive"}), ["local_planner"]),
                        (frozenset({"sim", "local_planner", "executive"}), [])):
        robot.loop.alive = alive
        robot.tick()
        assert robot.command("status").services_down == down


def test_a_preempted_plan_is_asked_again_not_counted_as_a_planner_failure():
    preempted = m.CoveragePlanReply(stamp=0.0, code=m.PlanCode.PREEMPTED, poses=np.zeros((0, 3)))
    robot = Robot([preempted] * 5 + [plan(3), NO_PLAN])  # more than planner_retries (2) in a row
    robot.command("start", mission_id="m1")
    final = robot.run_until_finished()
    assert final.mission_state is m.MissionState.SUCCEEDED and final.waypoints_reached == 3
    assert not final.sections_given_up


@pytest.mark.parametrize(("asked", "limit"), [(0.0, 1.0), (0.5, 0.5), (3.0, 1.0)])
def test_the_area_carries_the_mission_s_speed_limit_never_above_the_map_s(asked, limit):
    robot = Robot([plan(3), NO_PLAN])  # the map's limit: 1.0, the default
    robot.command("start", mission_id="m1", max_speed_mps=asked)
    area = of(robot.tick(), "area")[0]
    assert area.max_speed_mps == limit
