"""A wall lane driven by the DWA in the unicycle room, goal by goal as the executive sends them:
the robot joins the lane, runs to one end, reverses to the other and leaves, with its side a few
centimetres from the wall and without touching it."""

from __future__ import annotations

import math

import numpy as np
from local_planner_sim import move, room_points, to_base, true_clearance_m

from common import messages as m
from common.grid import GridSpec, encode_png
from common.robot import PANTHER
from services.coverage_tracker.tracker import CoverageTrack
from services.cpp_planner.handler import HandlerConfig, handle
from services.executive.config import ExecutiveConfig
from services.executive.tree import goal_for
from services.local_planner.footprint import Footprint
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState

SPEC = GridSpec(0.05, -0.5, -0.5, 140, 140)  # the room's walls at 0 and 6 m, as indoor_square


def first_lane_plan(**params: float) -> np.ndarray:
    """The planner's wall-lane pass for the room from (3, 3), up to the first lane's exit (the
    east wall's)."""
    free = np.zeros((140, 140), bool)
    free[10:130, 10:130] = True
    req = m.CoveragePlanRequest(
        stamp=0.0, free_png=encode_png(free), resolution_m=SPEC.resolution_m,
        origin_x_m=SPEC.origin_x_m, origin_y_m=SPEC.origin_y_m,
        robot_radius_m=PANTHER.robot_radius_m, coverage_radius_m=PANTHER.coverage_radius_m,
        footprint_length_m=PANTHER.length_m, footprint_width_m=PANTHER.width_m,
        start_x_m=3.0, start_y_m=3.0, algorithm="wall_lanes", params=params)
    reply = handle(req, HandlerConfig())
    assert reply.ok, reply.message
    return reply.poses[:7]  # the start, then E, M, A, B, M2, X


def test_the_dwa_drives_a_wall_lane_end_to_end_beside_the_wall():
    poses = first_lane_plan()
    room = room_points()
    runner = GoalRunner("dwa", forward_only=False)
    track = CoverageTrack(SPEC, PANTHER)
    state, t = RobotState(3.0, 3.0, 0.0), 0.0
    min_clearance, reasons = math.inf, set()
    for i in range(len(poses)):
        goal = goal_for(poses, i, ExecutiveConfig(), stamp=t, goal_id=f"g{i}", wall_lanes=True)
        runner.offer(goal, t, state)
        status = None
        while status is None:
            command, status = runner.step(t, state, to_base(room, state))
            reasons.add(command.reason.value)
            state = move(state, command)
            t += 0.05
            track.add_pose(state.x_m, state.y_m, state.yaw_rad)
            min_clearance = min(min_clearance, true_clearance_m(room, state, Footprint()))
            assert t < 200.0, f"goal {i} never finished"
        assert status.state == "succeeded", (i, status.reason)
    assert "follow_line" in reasons
    assert min_clearance > 0.01  # the DWA's margin is 1.5 cm; it never touched the wall
    # the east wall: every cell of the first two 5 cm rows along it, but the corners, is swept
    assert poses[2, 0] > 5.0
    ys = np.arange(0.025, 6.0, 0.05)
    for depth in (0.025, 0.075):
        row = np.array([track.covered[SPEC.world_to_index(6.0 - depth, y)] for y in ys])
        assert row[1:-1].all(), (depth, int(row.sum()))
