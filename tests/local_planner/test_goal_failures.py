"""Every way a goal ends without being reached carries its code (``GoalStatus.failure``), which
the executive counts by: timed out, preempted, canceled, refused outside the area."""

import numpy as np

from common import messages as m
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState

FAR = np.array([[50.0, 50.0]], np.float32)  # one obstacle point, far away


def goal(goal_id: str, **kwargs) -> m.Goal:
    return m.Goal(stamp=0.0, goal_id=goal_id, x_m=3.0, y_m=0.0, **kwargs)


def test_a_goal_not_reached_in_time_times_out():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(0.0, 0.0, 0.0)
    runner.offer(goal("g", timeout_s=1.0), 0.0, state)
    _, status = runner.step(1.5, state, FAR)
    assert status is not None and status.state == m.GoalState.TIMED_OUT.value
    assert status.failure is m.GoalFailure.TIMED_OUT


def test_preempted_and_canceled_goals_say_which():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(0.0, 0.0, 0.0)
    runner.offer(goal("a"), 0.0, state)
    runner.offer(goal("b"), 0.1, state)
    assert runner.finished["a"].failure is m.GoalFailure.PREEMPTED
    canceled = runner.offer(m.Goal(stamp=0.2, goal_id="b", cancel=True), 0.2, state)
    assert canceled is not None and canceled.failure is m.GoalFailure.CANCELED


def test_a_refused_goal_keeps_its_code_when_re_sent():
    runner = GoalRunner("dwa", forward_only=False)
    first = runner.reject(goal("g"), 0.0, "outside", failure=m.GoalFailure.OUTSIDE_AREA)
    again = runner.reject(goal("g"), 1.0, "outside", failure=m.GoalFailure.OUTSIDE_AREA)
    assert first.failure is again.failure is m.GoalFailure.OUTSIDE_AREA
    assert first.state == m.GoalState.ABORTED.value


def test_a_reached_goal_has_no_failure():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(3.0, 0.0, 0.0)
    runner.offer(goal("g"), 0.0, state)
    _, status = runner.step(0.05, state, FAR)
    assert status is not None and status.state == m.GoalState.SUCCEEDED.value
    assert status.failure is m.GoalFailure.NONE
