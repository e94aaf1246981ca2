"""Continuous execution in the ticked tree: each goal carries the window of waypoints after it,
the executive advances as the local planner reports them passed (several in one tick, none of
them re-sent), and failed waypoints ahead are counted by their reason."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from test_tree import NO_PLAN, FakePorts, plan, run

from common import messages as m
from services.executive.config import ExecutiveConfig
from services.executive.tree import Mission, create_root, outcome, with_ahead

CONTINUOUS = ExecutiveConfig(execution="continuous", window_waypoints=5)


class DrivingPorts(FakePorts):
    """A local planner that drives through its newest window: every tick it passes the next
    ``per_tick`` waypoints of it, each reported under its own id (``failures``: id -> how it
    ends instead)."""

    def __init__(self, plans, *, per_tick: int = 2,
                 failures: dict[str, tuple[m.GoalState, m.GoalFailure]] | None = None) -> None:
        super().__init__(plans)
        self.per_tick = per_tick
        self.fail_by_id = failures or {}
        self.window: list[str] = []

    def send_goal(self, goal: m.Goal) -> None:
        self.sent.append(goal)
        if not goal.cancel:
            self.window = [goal.goal_id] + [a.goal_id for a in goal.ahead]

    def drive(self) -> None:
        pending = [i for i in self.window if i not in self.status][:self.per_tick]
        for goal_id in pending:
            state, failure = self.fail_by_id.get(goal_id, (m.GoalState.SUCCEEDED,
                                                           m.GoalFailure.NONE))
            self.status[goal_id] = m.GoalStatus(stamp=self.t, goal_id=goal_id, state=state.value,
                                                failure=failure)


def tick_until_done(ports: DrivingPorts, mission: Mission, cfg: ExecutiveConfig) -> Status:
    root = create_root(cfg, mission, ports)
    for _ in range(200):
        ports.t += 0.1
        root.tick_once()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            return root.status
        ports.drive()
    return root.status


def test_continuous_mode_sends_the_window_and_advances_as_waypoints_are_passed():
    ports = DrivingPorts([plan(12), NO_PLAN])
    mission = Mission("c1", "boustrophedon", 1)
    assert tick_until_done(ports, mission, CONTINUOUS) == Status.SUCCESS
    first = ports.sent[0]
    assert first.goal_id == "c1-1" and [a.goal_id for a in first.ahead] == ["c1-2", "c1-3",
                                                                          "c1-4", "c1-5"]
    # a straight plan: its first pose (where the robot turns onto it) and its end are stops
    assert not first.pass_through and [a.stop for a in first.ahead] == [False] * 4
    last = ports.sent[-1].ahead[-1]
    assert last.goal_id == "c1-12" and last.stop  # the plan's end, a stop
    assert all(a.tolerance_m == CONTINUOUS.pass_through_tolerance_m for a in first.ahead)
    # two waypoints pass per tick: every other one is taken without being sent
    assert len({g.goal_id for g in ports.sent}) < 12
    assert mission.waypoints_reached == 12 and mission.waypoints_failed == 0
    assert outcome(mission) is m.MissionState.SUCCEEDED


def test_waypoints_that_fail_ahead_are_counted_by_their_reason():
    failures = {"c2-4": (m.GoalState.TIMED_OUT, m.GoalFailure.TIMED_OUT),
                "c2-8": (m.GoalState.ABORTED, m.GoalFailure.NO_PROGRESS)}
    ports = DrivingPorts([plan(12), NO_PLAN], per_tick=3, failures=failures)
    mission = Mission("c2", "boustrophedon", 1)
    assert tick_until_done(ports, mission, CONTINUOUS) == Status.SUCCESS
    assert mission.waypoints_reached == 10 and mission.waypoints_failed == 2
    assert mission.waypoints_failed_by_reason == {m.GoalFailure.TIMED_OUT: 1,
                                                  m.GoalFailure.NO_PROGRESS: 1}
    assert mission.waypoints_total == 12 and outcome(mission) is m.MissionState.SUCCEEDED


def test_goal_by_goal_sends_every_waypoint_alone():
    ports = FakePorts([plan(5), NO_PLAN])
    mission = Mission("c3", "boustrophedon", 1)
    assert run(ports, mission, ExecutiveConfig(execution="waypoints")) == Status.SUCCESS
    assert [g.goal_id for g in ports.sent] == [f"c3-{i}" for i in range(1, 6)]
    assert all(g.ahead == [] for g in ports.sent)


def test_sharp_turns_are_stops_and_reverse_steps_end_the_window():
    cfg = ExecutiveConfig(execution="continuous")
    # east 1 m, a 30° bend, 1 m, then a 90° turn north, then a reverse step back south
    poses = np.array([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.87, 0.5, 0.52), (2.74, 1.0, 0.52),
                      (2.74, 2.0, 1.57), (2.74, 1.6, 1.57)])
    goal = with_ahead(m.Goal(stamp=0.0, goal_id="w1", x_m=1.0), poses, 1, cfg, lambda k: f"w{k}")
    assert goal.pass_through  # the 30° bend is driven through
    assert [(a.goal_id, a.stop) for a in goal.ahead] == [("w2", False), ("w3", True), ("w4", True)]
    assert goal.ahead[1].tolerance_m == cfg.goal_tolerance_m  # a stop: the tight tolerance
