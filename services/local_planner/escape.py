"""Escape moves for a blocked in-place turn: the shortest straight or arced move (a three-point
turn when needed) after which the rectangle can turn on the spot toward the goal.

A skid-steer at a lane end or in a corner 0.57 m from two walls cannot spin (its 0.58 m
circumscribed radius would sweep through a wall), and backing straight off does not help when
a wall runs alongside. Like a driver, it then backs off and/or arcs out: candidates are an
optional straight back-off (``lead_back_m``) followed by a straight or arced move of
``steps_m`` (curvatures ``curvatures_radpm``, backward and forward), ordered by total length,
backward before forward; the first whose whole path keeps the collision margin and from whose
end the in-place turn toward the goal is free is driven, one control period at a time (the
search runs again every cycle, so it follows the robot). A forward-only planner uses forward
candidates only. Nav2 has no such behaviour (its BackUp recovery is straight, and only after the
progress checker fires); the candidate set is our own.

Everything in the robot base frame at the current pose; obstacles are float32 (M, 2) points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.local_planner.footprint import Footprint, motion_is_free, pose_clearances_m
from services.local_planner.motion import (
    Command,
    Kinematics,
    Reason,
    RobotState,
    arc_poses,
    limited_command,
    wrap_angle_rad,
)


@dataclass(frozen=True)
class EscapeConfig:
    """Escape-move parameters; the defaults are the only defaults."""

    kinematics: Kinematics = Kinematics()
    footprint: Footprint = Footprint()
    allow_reversing: bool = True
    collision_margin_m: float = 0.03
    collision_tolerance_m: float = 0.005
    clearance_cap_m: float = 0.30
    decel_mps2: float = 0.8  # speed along the move √(2·a·remaining) + creep
    creep_mps: float = 0.05
    steps_m: tuple[float, ...] = (0.1, 0.2, 0.3, 0.45, 0.6, 0.8)
    curvatures_radpm: tuple[float, ...] = (0.0, 0.8, -0.8, 1.6, -1.6)  # yaw per metre
    lead_back_m: tuple[float, ...] = (0.0, 0.2, 0.4)  # straight back-off before the move
    path_samples: int = 16
    corner_step_m: float = 0.03  # corner travel between samples of the final turn


def escape_to_turn(
    state: RobotState,
    goal_x_m: float,
    goal_y_m: float,
    points: np.ndarray,
    *,
    cfg: EscapeConfig,
) -> Command | None:
    """The first control period of the preferred escape toward the base-frame goal, or None."""
    lead_m, distance_m, sign, curvature = _candidates(cfg)
    paths = _paths(lead_m, distance_m, sign, curvature, samples=cfg.path_samples)
    clear = pose_clearances_m(points, paths, footprint=cfg.footprint, cap_m=cfg.clearance_cap_m)
    path_ok = motion_is_free(
        clear[:, 1:],
        current_clearance_m=float(clear[0, 0]),
        margin_m=cfg.collision_margin_m,
        tolerance_m=cfg.collision_tolerance_m,
    )
    candidates = np.flatnonzero(path_ok)
    if len(candidates) == 0:
        return None
    turn_ok = _turns_are_free(paths[candidates, -1], goal_x_m, goal_y_m, points, cfg)
    if not turn_ok.any():
        return None
    best = int(candidates[np.argmax(turn_ok)])
    if lead_m[best] > 0.0:
        first_m, first_sign, first_curvature = float(lead_m[best]), -1.0, 0.0
    else:
        first_m, first_sign = float(distance_m[best]), float(sign[best])
        first_curvature = float(curvature[best])
    kin = cfg.kinematics
    top_mps = kin.max_reverse_v_mps if first_sign < 0 else kin.max_v_mps
    speed = min(top_mps, math.sqrt(2.0 * cfg.decel_mps2 * first_m) + cfg.creep_mps)
    v = first_sign * speed
    return limited_command(state, v, v * first_curvature, reason=Reason.BACK_OFF_TO_TURN, kin=kin)


def _candidates(cfg: EscapeConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lead_back_m, distance_m, sign, curvature_radpm) of every escape, most preferred first."""
    signs = (-1.0, 1.0) if cfg.allow_reversing else (1.0,)
    leads = cfg.lead_back_m if cfg.allow_reversing else (0.0,)
    rows = [
        (lead, d, sg, k)
        for lead in leads
        for d in cfg.steps_m
        for k in sorted(cfg.curvatures_radpm, key=abs)
        for sg in signs
    ]
    rows.sort(key=lambda row: row[0] + row[1])
    table = np.array(rows, dtype=np.float64)
    return table[:, 0], table[:, 1], table[:, 2], table[:, 3]


def _paths(
    lead_m: np.ndarray,
    distance_m: np.ndarray,
    sign: np.ndarray,
    curvature: np.ndarray,
    *,
    samples: int,
) -> np.ndarray:
    """Poses (C, 2·samples + 1, 3): the straight back-off, then the arc from its end."""
    fractions = np.linspace(0.0, 1.0, samples + 1)
    arcs = arc_poses(sign * distance_m, sign * distance_m * curvature, fractions)
    arcs[..., 0] -= lead_m[:, None]
    lead = np.zeros((len(lead_m), samples, 3))
    lead[..., 0] = -np.outer(lead_m, fractions[:-1])
    return np.concatenate([lead, arcs], axis=1)


def _turns_are_free(
    end_poses: np.ndarray, goal_x_m: float, goal_y_m: float, points: np.ndarray, cfg: EscapeConfig
) -> np.ndarray:
    """For end poses (C, 3) in the base frame: is the in-place turn toward the goal free there?"""
    to_goal_rad = np.asarray(
        wrap_angle_rad(
            np.arctan2(goal_y_m - end_poses[:, 1], goal_x_m - end_poses[:, 0]) - end_poses[:, 2]
        )
    )
    sweep_m = float(np.abs(to_goal_rad).max()) * cfg.footprint.circumscribed_radius_m
    steps = max(1, math.ceil(sweep_m / cfg.corner_step_m))
    fractions = np.linspace(0.0, 1.0, steps + 1)
    sweeps = np.repeat(end_poses[:, None, :], steps + 1, axis=1)
    sweeps[..., 2] += to_goal_rad[:, None] * fractions[None, :]
    clear = pose_clearances_m(points, sweeps, footprint=cfg.footprint, cap_m=cfg.clearance_cap_m)
    free = [
        bool(
            motion_is_free(
                row[1:],
                current_clearance_m=float(row[0]),
                margin_m=cfg.collision_margin_m,
                tolerance_m=cfg.collision_tolerance_m,
            )
        )
        for row in clear
    ]
    return np.array(free, dtype=bool)
