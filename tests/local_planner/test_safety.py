"""Collision monitor: commands that would collide within 1 s are slowed, then stopped."""

import numpy as np
from local_planner_sim import room_points, simulate

from services.local_planner.footprint import Footprint
from services.local_planner.motion import Command, Reason, RobotState
from services.local_planner.safety import SafetyConfig, limit_command

CFG = SafetyConfig()
ROOM = room_points()


def test_command_toward_a_wall_is_scaled_to_zero_without_touching():
    def planner(state, points):
        return limit_command(Command(0.8, 0.0, Reason.TRACKING), points, cfg=CFG).command

    run = simulate(
        planner,
        RobotState(3.0, 3.0, 0.0),
        ROOM,
        steps=400,
        footprint=Footprint(),
        stop=lambda state, command: False,
    )
    scales = [c.v_mps / 0.8 for c in run.commands]
    assert scales[0] == 1.0  # 2.6 m of free space: untouched at first
    assert run.commands[-1].v_mps == 0.0
    assert run.min_clearance_m > 0.0
    front_gap_m = 6.0 - run.states[-1].x_m - 0.4
    assert CFG.margin_m <= front_gap_m < 0.12


def test_free_command_passes_unchanged_and_one_toward_a_wall_is_scaled():
    points = (ROOM - np.array([3.0, 3.0], np.float32)).astype(np.float32)
    result = limit_command(Command(0.5, 0.3, Reason.TRACKING), points, cfg=CFG)
    assert result.scale == 1.0 and result.time_to_collision_s is None
    wall = np.stack([np.full(50, 0.9), np.linspace(-1, 1, 50)], axis=1).astype(np.float32)
    slowed = limit_command(Command(1.0, 0.0, Reason.TRACKING), wall, cfg=CFG)
    assert 0.0 < slowed.scale < 1.0
    assert slowed.time_to_collision_s is not None and slowed.time_to_collision_s <= 0.5


def test_moving_away_from_a_wall_closer_than_the_margin_is_allowed():
    wall = np.stack([np.full(50, 0.405), np.linspace(-1, 1, 50)], axis=1).astype(np.float32)
    away = limit_command(Command(-0.2, 0.0, Reason.TRACKING), wall, cfg=CFG)
    toward = limit_command(Command(0.2, 0.0, Reason.TRACKING), wall, cfg=CFG)
    assert away.scale == 1.0
    assert toward.command.v_mps == 0.0
