"""The escape search checks candidates a chunk at a time; it must pick what checking every
candidate at once picks (same turn sampling), and find nothing where nothing is free."""

import math

import numpy as np
from local_planner_sim import room_points, to_base, true_clearance_m

from services.local_planner.escape import EscapeConfig, _candidates, _first_escape, _paths
from services.local_planner.footprint import Footprint, motion_is_free, pose_clearances_m
from services.local_planner.motion import RobotState, wrap_angle_rad

CFG = EscapeConfig()
ROOM = room_points()


def _exhaustive(paths, goal_x_m, goal_y_m, points):
    """Every candidate's path and turn checked, the first that passes both (None if none)."""
    ends = paths[:, -1]
    bearing = np.arctan2(goal_y_m - ends[:, 1], goal_x_m - ends[:, 0])
    to_goal = np.asarray(wrap_angle_rad(bearing - ends[:, 2]))
    sweep_m = float(np.abs(to_goal).max()) * CFG.footprint.circumscribed_radius_m
    steps = max(1, math.ceil(sweep_m / CFG.corner_step_m))
    fractions = np.linspace(0.0, 1.0, steps + 1)
    clear = pose_clearances_m(points, paths, footprint=CFG.footprint, cap_m=CFG.clearance_cap_m)
    path_ok = motion_is_free(clear[:, 1:], current_clearance_m=float(clear[0, 0]),
                             margin_m=CFG.collision_margin_m, tolerance_m=CFG.collision_tolerance_m)
    sweeps = np.repeat(ends[:, None, :], steps + 1, axis=1)
    sweeps[..., 2] += to_goal[:, None] * fractions[None, :]
    turn = pose_clearances_m(points, sweeps, footprint=CFG.footprint, cap_m=CFG.clearance_cap_m)
    turn_ok = np.array([motion_is_free(row[1:], current_clearance_m=float(row[0]),
                                       margin_m=CFG.collision_margin_m,
                                       tolerance_m=CFG.collision_tolerance_m) for row in turn])
    both = np.flatnonzero(path_ok & turn_ok)
    return int(both[0]) if len(both) else None


def test_chunked_search_picks_the_first_candidate_an_exhaustive_check_picks():
    rng = np.random.default_rng(11)
    paths = _paths(*_candidates(CFG), samples=CFG.path_samples)
    found = checked = 0
    while checked < 40:
        x, y = rng.uniform(0.47, 0.75, 2)
        state = RobotState(float(x if rng.random() < 0.5 else 6.0 - x), float(y),
                           float(rng.uniform(-math.pi, math.pi)))
        if true_clearance_m(ROOM, state, Footprint()) < 0.02:
            continue
        points = to_base(ROOM, state)
        goal_x, goal_y = (float(v) for v in rng.uniform(-3.0, 3.0, 2))
        expected = _exhaustive(paths, goal_x, goal_y, points)
        assert _first_escape(paths, goal_x, goal_y, points, CFG) == expected
        found += expected is not None
        checked += 1
    assert found > checked // 2  # corner scenes: most have an escape, so the order matters


def test_no_escape_in_a_box_the_robot_fills():
    # Walls 2 cm from every side: no path keeps the margin, so there is nothing to drive.
    half_x, half_y = 0.42, 0.44
    ticks = np.linspace(-1.0, 1.0, 81)
    box = np.concatenate([
        np.stack([np.full_like(ticks, half_x), ticks * half_y], 1),
        np.stack([np.full_like(ticks, -half_x), ticks * half_y], 1),
        np.stack([ticks * half_x, np.full_like(ticks, half_y)], 1),
        np.stack([ticks * half_x, np.full_like(ticks, -half_y)], 1),
    ]).astype(np.float32)
    paths = _paths(*_candidates(CFG), samples=CFG.path_samples)
    assert _first_escape(paths, 0.0, 2.0, box, CFG) is None
