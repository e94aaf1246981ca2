"""DWA scenarios in a 6 m × 6 m room stepped at 20 Hz (see local_planner_sim)."""

import math

import numpy as np
import pytest
from local_planner_sim import box_points, drive_dwa, room_points

from services.local_planner.dwa import DwaConfig, dwa_control
from services.local_planner.motion import (
    GoalPose,
    InvalidInputError,
    Reason,
    RobotState,
    goal_reached,
)

CFG = DwaConfig()
ROOM = room_points()


def _drive(start, goal, world, *, steps, prev=None):
    return drive_dwa(start, goal, world, steps=steps, cfg=CFG, prev=prev)


def test_reaches_a_goal_in_free_space_within_limits():
    goal = GoalPose(5.0, 4.5, xy_tolerance_m=0.15)
    run = _drive(RobotState(1.0, 1.0, 0.0), goal, ROOM, steps=400)
    assert goal_reached(run.states[-1], goal)
    assert run.min_clearance_m > 0.0
    v = np.array([c.v_mps for c in run.commands])
    w = np.array([c.w_radps for c in run.commands])
    assert v.max() <= CFG.kinematics.max_v_mps + 1e-9 and v.max() > 0.7
    assert np.abs(w).max() <= CFG.kinematics.max_w_radps + 1e-9
    accel = np.abs(np.diff(np.concatenate([[0.0], v]))) / 0.05
    assert accel.max() <= CFG.kinematics.accel_mps2 + 1e-6


def test_box_in_the_way_is_never_touched():
    world = np.concatenate([ROOM, box_points(3.0, 3.0, 0.6, 0.6)])
    goal = GoalPose(5.0, 3.0, xy_tolerance_m=0.15)
    run = _drive(RobotState(1.0, 3.0, 0.0), goal, world, steps=600)
    assert run.min_clearance_m > 0.0
    end = run.states[-1]
    reached = goal_reached(end, goal)
    stopped_short = end.x_m < 3.0 - 0.3 - 0.4 and abs(end.v_mps) < 0.05
    assert reached or stopped_short


def test_reverses_to_a_goal_straight_behind_keeping_heading():
    start = RobotState(3.0, 3.0, 0.0)
    goal = GoalPose(2.4, 3.0, xy_tolerance_m=0.05, yaw_rad=0.0)
    run = _drive(start, goal, ROOM, steps=200)
    assert goal_reached(run.states[-1], goal)
    assert all(c.v_mps <= 1e-9 for c in run.commands)
    assert any(c.reason is Reason.REVERSE_TO_GOAL for c in run.commands)
    assert max(abs(s.yaw_rad) for s in run.states) < 0.05
    assert max(abs(s.y_m - 3.0) for s in run.states) < 0.02


def test_reverse_flag_backs_toward_a_wall_excursion():
    # Lane end: waypoint 0.6 m behind, 0.1 m from the wall behind the robot.
    start = RobotState(1.2, 3.0, 0.0)
    goal = GoalPose(0.6, 3.0, xy_tolerance_m=0.05, yaw_rad=0.0, reverse=True)
    run = _drive(start, goal, ROOM, steps=200)
    assert goal_reached(run.states[-1], goal)
    assert run.min_clearance_m > 0.0


def test_rotates_in_place_when_free():
    start = RobotState(3.0, 3.0, 0.0)
    goal = GoalPose(3.0, 3.0, xy_tolerance_m=0.1, yaw_rad=math.pi / 2, yaw_tolerance_rad=0.05)
    run = _drive(start, goal, ROOM, steps=100)
    end = run.states[-1]
    assert goal_reached(end, goal)
    assert math.hypot(end.x_m - 3.0, end.y_m - 3.0) < 1e-6
    assert any(c.reason is Reason.ROTATE_TO_GOAL_YAW for c in run.commands)


def test_refuses_to_rotate_with_a_wall_half_a_metre_to_the_side():
    start = RobotState(3.0, 0.5, 0.0)
    goal = GoalPose(3.0, 0.5, xy_tolerance_m=0.1, yaw_rad=math.pi / 2)
    run = _drive(start, goal, ROOM, steps=40)
    assert all(c.reason is Reason.YAW_BLOCKED for c in run.commands)
    assert all(abs(c.w_radps) < 1e-9 for c in run.commands)
    assert run.min_clearance_m > 0.0


def test_turns_on_the_spot_toward_a_goal_behind_when_free():
    start = RobotState(3.0, 3.0, 0.0)
    goal = GoalPose(3.0, 5.0, xy_tolerance_m=0.15)
    command = dwa_control(start, goal, np.zeros((0, 2), np.float32), prev_waypoint=None, cfg=CFG)
    assert command.reason is Reason.ROTATE_TO_HEADING
    assert command.v_mps == 0.0 and command.w_radps > 0.0


@pytest.mark.parametrize(
    "goal, cloud",
    [
        (GoalPose(math.nan, 1.0, xy_tolerance_m=0.1), np.zeros((0, 2), np.float32)),
        (GoalPose(1.0, 1.0, xy_tolerance_m=0.1, yaw_rad=math.inf), np.zeros((0, 2), np.float32)),
        (GoalPose(1.0, 1.0, xy_tolerance_m=0.1), np.zeros((5, 3), np.float32)),
    ],
)
def test_bad_input_raises_a_typed_error(goal, cloud):
    with pytest.raises(InvalidInputError):
        dwa_control(RobotState(0.0, 0.0, 0.0), goal, cloud, prev_waypoint=None, cfg=CFG)


def test_lane_end_against_a_wall_backs_off_then_turns_to_the_next_lane():
    # Front 0.1 m from the end wall: the corners (0.58 m) cannot sweep, so it backs off first.
    start = RobotState(5.5, 3.0, 0.0)
    goal = GoalPose(5.0, 3.8, xy_tolerance_m=0.15, yaw_rad=math.pi)
    run = _drive(start, goal, ROOM, steps=400, prev=(5.5, 3.0))
    assert goal_reached(run.states[-1], goal)
    assert any(c.reason is Reason.BACK_OFF_TO_TURN for c in run.commands)
    assert run.min_clearance_m > 0.0


def test_lanes_hugging_the_walls_never_touch_them():
    # A boustrophedon whose lanes and lane ends keep 0.08-0.1 m from the walls.
    lanes = [(0.5, 0.0), (1.3, math.pi), (2.1, 0.0)]
    state, prev, min_clearance = RobotState(0.5, 0.5, 0.0), None, math.inf
    for y, yaw in lanes:
        xs = np.arange(0.5, 5.51, 1.0)
        for x in xs if yaw == 0.0 else xs[::-1]:
            goal = GoalPose(float(x), y, xy_tolerance_m=0.15, yaw_rad=yaw)
            run = _drive(state, goal, ROOM, steps=300, prev=prev)
            state, prev = run.states[-1], (float(x), y)
            min_clearance = min(min_clearance, run.min_clearance_m)
    assert min_clearance > 0.0
