"""Stamps that go back in time (the sim restarted) restart a goal's timeout and a recovery
behaviour's clock instead of leaving them waiting for the old time to come round again."""

from __future__ import annotations

import numpy as np

from common import messages as m
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.local_planner.progress import ProgressConfig, _Behaviour

NO_POINTS = np.zeros((0, 2), np.float32)


def test_a_goal_accepted_before_a_restart_still_times_out_in_the_new_time():
    runner = GoalRunner("dwa", forward_only=False)
    at = RobotState(1.0, 1.0, 0.0, 0.0, 0.0)
    goal = m.Goal(stamp=500.0, goal_id="g", x_m=30.0, y_m=1.0, timeout_s=5.0)
    assert runner.offer(goal, 500.0, at) is not None
    status = None
    for k in range(200):  # 10 s of the new run at 20 Hz, the robot held in place
        _, status = runner.step(0.05 * (k + 1), at, NO_POINTS)
        if status is not None:
            break
    assert status is not None and status.state == m.GoalState.TIMED_OUT.value, status
    assert 5.0 <= status.stamp <= 5.2


def test_a_wait_behaviour_started_before_a_restart_ends_in_the_new_time():
    cfg = ProgressConfig()
    state = RobotState(1.0, 1.0, 0.0, 0.0, 0.0)
    wait = _Behaviour("wait", stamp_s=500.0, state=state, cfg=cfg)
    assert wait.step(500.1, state, NO_POINTS) is not None
    ended = [t for t in np.arange(0.05, 2 * cfg.wait_s, 0.05)
             if wait.step(float(t), state, NO_POINTS) is None]
    assert ended and ended[0] <= cfg.wait_s + 0.1
