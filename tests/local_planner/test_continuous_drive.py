"""Continuous execution in the unicycle room, with the executive's goals (``goal_for`` +
``with_ahead``) read at its 10 Hz tick: a straight run of pass-through waypoints is driven at
speed, the last waypoint is a real stop that is reached and stopped at, and goal by goal the same
run slows at every waypoint."""

from __future__ import annotations

import math

import numpy as np
import pytest
from local_planner_sim import drive_plan, room_arc_room, room_points, to_base

from services.executive.config import ExecutiveConfig
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import Kinematics, RobotState

ROOM = room_points()
V_MAX = Kinematics().max_v_mps
START = RobotState(0.7, 3.0, 0.0)
PASS_X = np.linspace(1.2, 4.6, 10)  # ten pass-through waypoints, 0.38 m apart
STOP_X = 5.2  # the plan's end, the front 0.4 m from the east wall
# the start (the plan's first pose), the run, the end
PLAN = np.array([(START.x_m, 3.0, 0.0), *((x, 3.0, 0.0) for x in PASS_X), (STOP_X, 3.0, 0.0)])
CONTINUOUS = ExecutiveConfig(execution="continuous")


@pytest.mark.parametrize("planner", ["dwa", "pure_pursuit"])
def test_a_straight_run_of_pass_through_waypoints_is_driven_at_speed(planner):
    runner = GoalRunner(planner, forward_only=planner == "pure_pursuit")
    run = drive_plan(runner, PLAN, ROOM, start=START, cfg=CONTINUOUS, max_time_s=20.0)
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(PLAN)
    between = [s.v_mps for s in run.states if PASS_X[0] <= s.x_m <= PASS_X[-1]]
    assert len(between) > 50 and min(between) >= 0.8 * V_MAX
    assert run.min_clearance_m > 0.0


@pytest.mark.parametrize("planner", ["dwa", "pure_pursuit"])
def test_the_last_waypoint_is_a_real_stop_reached_and_stopped_at(planner):
    runner = GoalRunner(planner, forward_only=planner == "pure_pursuit")
    run = drive_plan(runner, PLAN, ROOM, start=START, cfg=CONTINUOUS, max_time_s=20.0)
    last = run.results[len(PLAN) - 1]
    assert last.state == "succeeded" and last.reason == "reached"
    state = run.states[-1]
    for k in range(20):  # the plan is over: nothing more comes
        command, _ = runner.step(run.time_s + 0.05 * k, state, to_base(ROOM, state))
        assert (command.v_mps, command.w_radps) == (0.0, 0.0)
    assert math.hypot(state.x_m - STOP_X, state.y_m - 3.0) <= CONTINUOUS.goal_tolerance_m
    assert max(s.x_m for s in run.states) <= STOP_X + 0.02  # no overshoot past the stop
    assert abs(state.v_mps) < 0.2  # the arrival speed, then the zero command


def test_goal_by_goal_the_same_run_slows_at_every_waypoint():
    runner = GoalRunner("dwa", forward_only=False)
    run = drive_plan(runner, PLAN, ROOM, start=START, cfg=ExecutiveConfig(execution="waypoints"),
                     max_time_s=40.0)
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(PLAN)
    between = [s.v_mps for s in run.states if PASS_X[0] <= s.x_m <= PASS_X[-1]]
    assert min(between) < 0.5 * V_MAX


def test_a_forward_only_base_leaves_a_corner_stop_of_a_route():
    # the north-west lane end of indoor_square's boustrophedon, 0.57 m from two walls: the
    # forward-only base stops short of it where it can turn, then turns east along the wall
    plan = np.array([(0.57, 4.48, 1.57), (0.57, 5.43, 1.57), (1.12, 5.43, 0.0),
                     (1.38, 5.43, 0.0), (2.4, 5.43, 0.0)])
    runner = GoalRunner("pure_pursuit", forward_only=True)
    run = drive_plan(runner, plan, ROOM, start=RobotState(0.62, 4.48, 1.57), cfg=CONTINUOUS,
                     max_time_s=30.0)
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(plan)
    assert run.min_clearance_m > 0.0 and min(c.v_mps for c in run.commands) >= 0.0


def test_a_forward_only_base_drives_a_lane_along_a_wall_where_it_can_turn_at_its_end():
    # indoor_square's boustrophedon (smoothed) along the south wall: a lane 0.57 m from it, a
    # pass-through waypoint, the lane's end in the south-east corner and a reverse excursion
    # back from it, then north. The carrot ran on toward the lane's points as sent, so the
    # robot drove 2 cm off the wall's no-turn band, reached the end where it could not turn,
    # and every later waypoint failed with no progress
    plan = np.array([(4.32, 1.52, -1.57), (4.08, 0.57, -1.83), (4.62, 0.57, 0.0),
                     (5.18, 0.57, 0.0), (5.52, 0.57, 0.0), (5.18, 0.57, 0.0),
                     (4.88, 1.52, 1.88), (4.84, 2.5, 1.61), (4.8, 3.48, 1.61)])
    runner = GoalRunner("pure_pursuit", forward_only=True)
    run = drive_plan(runner, plan, ROOM, start=RobotState(4.32, 1.6, -1.57), cfg=CONTINUOUS,
                     max_time_s=60.0)
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(plan), run.results
    assert run.min_clearance_m > 0.0 and min(c.v_mps for c in run.commands) >= 0.0
    assert min(s.y_m for s in run.states if s.x_m > 4.6) >= 0.59  # out of the band (was 0.566)


def u_turn(end_y_m: float) -> np.ndarray:
    """Up a lane at x = 2.0 to ``end_y_m``, 0.55 m across, down the next lane (boustrophedon)."""
    up = [(2.0, y, 1.57) for y in np.linspace(1.5, end_y_m, 4)]
    down = [(2.55, y, -1.57) for y in np.linspace(end_y_m, 1.5, 4)]
    return np.array([*up, *down])


def pivots_s(run) -> float:
    """Time spent turning on the spot (nearly no speed, some turn rate)."""
    return sum(0.05 for c in run.commands if abs(c.v_mps) < 0.05 and abs(c.w_radps) > 0.2)


@pytest.mark.parametrize("planner", ["dwa", "pure_pursuit"])
def test_a_lane_end_with_room_for_an_arc_is_driven_as_an_arc(planner):
    # the lane ends 1.5 m from the north wall: room for both quarter turns as arcs
    plan = u_turn(4.5)
    runner = GoalRunner(planner, forward_only=planner == "pure_pursuit")
    run = drive_plan(runner, plan, ROOM, start=RobotState(2.0, 1.5, 1.57), cfg=CONTINUOUS,
                     max_time_s=30.0, turning=room_arc_room())
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(plan)
    turn = [s for s in run.states if s.y_m > 4.0]
    assert pivots_s(run) == 0.0 and min(s.v_mps for s in turn) >= 0.2  # never stops to turn
    assert max(s.y_m for s in run.states) < 4.5  # inside the corners: the arcs cut them
    sharp = drive_plan(GoalRunner(planner, forward_only=planner == "pure_pursuit"), plan, ROOM,
                       start=RobotState(2.0, 1.5, 1.57), cfg=CONTINUOUS, max_time_s=30.0)
    assert pivots_s(sharp) > 1.0 and run.time_s < sharp.time_s - 2.0  # without: two pivots


def test_a_lane_end_without_room_for_an_arc_is_driven_as_a_pivot():
    # a lane end 0.45 m from the north wall: the rectangle heading east on the way across
    # would come within 3 cm of the wall; the robot stops at each corner and turns on the spot
    plan = u_turn(5.55)
    runner = GoalRunner("dwa", forward_only=False)
    run = drive_plan(runner, plan, ROOM, start=RobotState(2.0, 1.5, 1.57), cfg=CONTINUOUS,
                     max_time_s=40.0, turning=room_arc_room())
    assert [s.state for s in run.results.values()] == ["succeeded"] * len(plan)
    assert pivots_s(run) > 1.0 and run.min_clearance_m > 0.0
