"""What coverage missions need from the local planner, in the 6 m room at 20 Hz: full speed on a
straight run, 90° turns without overshoot, corners 0.57 m from two walls reached and left
(three-point escape), a blocked final turn counted as success, slow short goals not aborted, and
a forward-only runner that never commands v < 0, not even in recovery."""

import math

import numpy as np
from local_planner_sim import drive_dwa, move, room_points, to_base, true_clearance_m

from common import messages as m
from services.local_planner.dwa import DwaConfig
from services.local_planner.footprint import Footprint
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import (
    GoalPose,
    Reason,
    RobotState,
    goal_reached,
    to_base_frame,
)
from services.local_planner.progress import ProgressChecker, ProgressConfig
from services.local_planner.turn_room import TurnRoomConfig, with_turn_room

CFG = DwaConfig()
ROOM = room_points()


def _drive(start, goal, *, steps, prev=None):
    return drive_dwa(start, goal, ROOM, steps=steps, cfg=CFG, prev=prev)


def test_straight_run_reaches_full_speed():
    run = _drive(RobotState(1.0, 3.0, 0.0), GoalPose(5.0, 3.0, xy_tolerance_m=0.15), steps=200)
    assert goal_reached(run.states[-1], GoalPose(5.0, 3.0, xy_tolerance_m=0.15))
    assert max(c.v_mps for c in run.commands) > 0.95
    assert len(run.commands) * 0.05 < 6.0  # 4 m: ramp up, cruise at 1 m/s, brake


def test_a_90_degree_turn_does_not_overshoot():
    goal = GoalPose(3.0, 4.5, xy_tolerance_m=0.15)
    run = _drive(RobotState(3.0, 3.0, 0.0), goal, steps=200)
    yaws = np.array([s.yaw_rad for s in run.states])
    assert goal_reached(run.states[-1], goal)
    assert yaws.max() < math.pi / 2 + 0.25  # the turn brakes onto the heading
    turning = [c for c in run.commands if c.reason is Reason.ROTATE_TO_HEADING]
    assert 0 < len(turning) * 0.05 < 2.5  # 1.5 rad/s, 2 rad/s² (braking at 1.5)


def test_corner_goal_is_reached_and_left_by_a_three_point_escape():
    # Waypoints 0.57 m from two walls: the 0.58 m circumscribed radius cannot turn there.
    run_in = _drive(RobotState(0.57, 4.0, math.pi / 2), GoalPose(0.57, 5.43, 0.15), steps=200)
    assert goal_reached(run_in.states[-1], GoalPose(0.57, 5.43, 0.15))
    leave = GoalPose(1.12, 5.43, xy_tolerance_m=0.15)
    run_out = _drive(run_in.states[-1], leave, steps=400, prev=(0.57, 5.43))
    assert goal_reached(run_out.states[-1], leave)
    assert any(c.reason is Reason.BACK_OFF_TO_TURN for c in run_out.commands)
    assert min(run_in.min_clearance_m, run_out.min_clearance_m) > 0.0


def test_blocked_final_turn_succeeds_with_its_reason():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(3.0, 0.5, 0.0)  # wall 0.5 m to the right: the rectangle cannot turn
    goal = m.Goal(stamp=0.0, goal_id="g", x_m=3.0, y_m=0.5, yaw_rad=math.pi / 2,
                  tolerance_m=0.1, yaw_tolerance_rad=0.1)
    runner.offer(goal, 0.0, state)
    assert runner.heartbeat(0.01).state == "active"
    _, status = runner.step(0.05, state, to_base(ROOM, state))
    assert status is not None and status.state == "succeeded"
    assert status.reason == Reason.YAW_BLOCKED.value
    assert runner.heartbeat(0.1) is None
    assert runner.offer(goal, 0.2, state) == status  # a re-sent finished goal: same answer


def test_slow_short_goal_is_not_stuck_while_it_gets_closer():
    checker = ProgressChecker(ProgressConfig())
    checker.reset(stamp_s=0.0, x_m=0.0, y_m=0.0, goal_distance_m=0.1)
    stuck_at = None
    for k in range(1, 600):  # 2 cm/s toward a goal 0.1 m away, stopping 1 cm short at 4.5 s
        x = min(0.02 * 0.05 * k, 0.09)
        if checker.is_stuck(stamp_s=0.05 * k, x_m=x, y_m=0.0, goal_distance_m=0.1 - x):
            stuck_at = 0.05 * k
            break
    # Movement alone (0.09 m < 0.5 m) would fire at 10 s; getting closer counts as progress
    # until the robot stops, so it fires 10 s after that.
    assert stuck_at is not None and 14.0 < stuck_at < 15.0


def test_forward_only_runner_never_reverses_even_in_recovery():
    runner = GoalRunner("pure_pursuit", forward_only=True)
    # Nose 0.1 m from the east wall, goal straight through it: no progress, so recoveries run.
    state = RobotState(5.5, 3.0, 0.0)
    runner.offer(m.Goal(stamp=0.0, goal_id="g", x_m=6.5, y_m=3.0, timeout_s=200.0), 0.0, state)
    commands, final = [], None
    for k in range(1, 1200):
        command, status = runner.step(0.05 * k, state, to_base(ROOM, state))
        commands.append(command)
        if status is not None:
            final = status
            break
        state = move(state, command)
    assert final is not None and final.state == "aborted"
    assert final.failure is m.GoalFailure.NO_PROGRESS and "rotate, wait" in final.reason
    assert min(c.v_mps for c in commands) >= 0.0


def test_a_forward_only_base_nose_into_a_corner_arcs_out_and_goes_on():
    # seen in a Table 5.5 mission: 0.59 m and 0.65 m from the south and west walls, facing the
    # corner with 1.6 cm of clearance; no spin, back-up or escape arc was free, and every later
    # waypoint failed with no progress (99 in a row)
    runner = GoalRunner("pure_pursuit", forward_only=True)
    state = RobotState(0.587, 0.646, -0.924)
    assert true_clearance_m(ROOM, state, Footprint()) < 0.02
    runner.offer(m.Goal(stamp=0.0, goal_id="g", x_m=2.53, y_m=0.53, tolerance_m=0.08,
                        timeout_s=60.0), 0.0, state)
    final, commands, clearance = None, [], math.inf
    for k in range(1, 1200):
        command, final = runner.step(0.05 * k, state, to_base(ROOM, state))
        commands.append(command)
        if final is not None:
            break
        state = move(state, command)
        clearance = min(clearance, true_clearance_m(ROOM, state, Footprint()))
    assert final is not None and final.state == "succeeded", final
    assert clearance > 0.0 and min(c.v_mps for c in commands) >= 0.0
    assert 0.05 * len(commands) < 10.0  # out at once, no recovery needed


def test_corner_waypoint_moves_out_of_the_no_turn_band():
    cfg = TurnRoomConfig()
    state = RobotState(3.0, 3.0, 0.0)
    points = to_base(ROOM, state)
    corner_x, corner_y = to_base_frame(state, 5.43, 0.57)
    x, y = with_turn_room(corner_x, corner_y, points, cfg=cfg)
    distances = np.hypot(points[:, 0] - x, points[:, 1] - y)
    assert distances.min() >= cfg.required_m - 1e-3  # the rectangle can turn there
    assert math.hypot(x - corner_x, y - corner_y) < 0.1  # …and it is only a few centimetres
    centre_x, centre_y = to_base_frame(state, 3.5, 3.0)
    assert with_turn_room(centre_x, centre_y, points, cfg=cfg) == (centre_x, centre_y)


def test_forward_only_runner_leaves_a_corner_waypoint():
    runner = GoalRunner("pure_pursuit", forward_only=True)
    state, finals = RobotState(3.0, 0.57, 0.0), []  # a lane hugging the wall
    for index, (x, y) in enumerate([(5.43, 0.57), (5.43, 2.0)]):
        runner.offer(m.Goal(stamp=0.0, goal_id=f"g{index}", x_m=x, y_m=y, tolerance_m=0.15,
                            timeout_s=60.0), 0.0, state)
        for k in range(1, 600):
            command, status = runner.step(0.05 * k, state, to_base(ROOM, state))
            assert command.v_mps >= 0.0
            if status is not None:
                finals.append(status.state)
                break
            state = move(state, command)
    assert finals == ["succeeded", "succeeded"]


def test_a_pass_through_goal_is_crossed_at_speed():
    start = RobotState(1.0, 3.0, 0.0, 0.8, 0.0)

    def speed_entering_tolerance(goal: GoalPose) -> float:
        run = _drive(start, goal, steps=100)
        return next(s.v_mps for s in run.states if math.hypot(s.x_m - 2.0, s.y_m - 3.0) < 0.15)

    stopping = speed_entering_tolerance(GoalPose(2.0, 3.0, xy_tolerance_m=0.1))
    crossing = speed_entering_tolerance(GoalPose(2.0, 3.0, xy_tolerance_m=0.1, pass_through=True))
    assert stopping < 0.45 and crossing > stopping + 0.15


def _gap_left_to_a_wall(collision_margin_m: float) -> float:
    """Drive a GoalRunner head-on at a goal inside the south wall; the front's final gap."""
    runner = GoalRunner("dwa", forward_only=False, collision_margin_m=collision_margin_m)
    state, stamp_s, status = RobotState(3.0, 1.2, -math.pi / 2), 0.0, None
    goal = m.Goal(stamp=0.0, goal_id="wall", x_m=3.0, y_m=0.40, tolerance_m=0.005, timeout_s=8.0)
    runner.offer(goal, 0.0, state)
    while status is None:
        command, status = runner.step(stamp_s, state, to_base(ROOM, state))
        state, stamp_s = move(state, command), stamp_s + 0.05
    return true_clearance_m(ROOM, state, CFG.footprint)


def test_the_collision_margin_option_sets_how_close_the_robot_gets():
    # LocalPlannerConfig.collision_margin_m reaches the planner: a smaller margin, a closer stop.
    tight, wide = _gap_left_to_a_wall(0.015), _gap_left_to_a_wall(0.06)
    assert 0.015 <= tight < wide - 0.03
