"""Forward-only, position-only planner: never reverses, reaches positions, never touches walls."""

import math

import numpy as np
from local_planner_sim import box_points, room_points, simulate

from services.local_planner.motion import GoalPose, Reason, RobotState
from services.local_planner.pure_pursuit import PurePursuitConfig, pure_pursuit_control

CFG = PurePursuitConfig()
ROOM = room_points()


def _drive(start, goal, world, *, steps, prev=None):
    def planner(state, points):
        return pure_pursuit_control(state, goal, points, prev_waypoint=prev, cfg=CFG)

    def done(state, command):
        return command.reason is Reason.GOAL_REACHED and abs(state.v_mps) < 0.05

    return simulate(planner, start, world, steps=steps, footprint=CFG.footprint, stop=done)


def _reached(state, goal):
    return math.hypot(state.x_m - goal.x_m, state.y_m - goal.y_m) <= goal.xy_tolerance_m


def test_reaches_positions_forward_only_and_ignores_yaw():
    goals = [
        GoalPose(5.0, 5.0, xy_tolerance_m=0.15, yaw_rad=math.pi),
        GoalPose(1.0, 5.0, xy_tolerance_m=0.15),
        GoalPose(3.0, 1.0, xy_tolerance_m=0.15),  # behind: spins in place, then drives
    ]
    state, prev = RobotState(1.0, 1.0, 0.0), None
    for goal in goals:
        run = _drive(state, goal, ROOM, steps=500, prev=prev)
        assert _reached(run.states[-1], goal), (goal, run.states[-1])
        assert min(c.v_mps for c in run.commands) >= 0.0
        assert run.min_clearance_m > 0.0
        state, prev = run.states[-1], (goal.x_m, goal.y_m)


def test_goal_behind_never_reverses_even_when_asked_to():
    goal = GoalPose(2.4, 3.0, xy_tolerance_m=0.1, yaw_rad=0.0, reverse=True)
    run = _drive(RobotState(3.0, 3.0, 0.0), goal, ROOM, steps=400)
    assert min(c.v_mps for c in run.commands) >= 0.0
    assert any(c.reason is Reason.ROTATE_TO_HEADING for c in run.commands)
    assert _reached(run.states[-1], goal)


def test_box_in_the_way_stops_short_without_touching():
    world = np.concatenate([ROOM, box_points(3.0, 3.0, 0.6, 0.6)])
    goal = GoalPose(5.0, 3.0, xy_tolerance_m=0.15)
    run = _drive(RobotState(1.0, 3.0, 0.0), goal, world, steps=300)
    assert min(c.v_mps for c in run.commands) >= 0.0
    assert run.min_clearance_m > 0.0
    assert run.states[-1].x_m < 3.0 - 0.3 - 0.4
    assert run.commands[-1].reason is Reason.BLOCKED
