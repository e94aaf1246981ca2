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
    collision_margin_m: float = 0.015  # as the DWA's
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
    best = _first_escape(paths, goal_x_m, goal_y_m, points, cfg)
    if best is None:
        return None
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


def _first_escape(
    paths: np.ndarray, goal_x_m: float, goal_y_m: float, points: np.ndarray, cfg: EscapeConfig,
    *, chunk: int = 16,
) -> int | None:
    """Index of the first path (C, S, 3), base frame, that keeps the margin and from whose end the
    in-place turn toward the goal is free; None if none does.

    Checked a chunk of paths at a time in preference order, so that a robot stuck at a wall,
    where this runs every control cycle, does not test all ~180 candidates when an early one will
    do. Every turn is sampled as finely as the largest turn among all candidates, so the answer
    does not depend on the chunking."""
    ends = paths[:, -1]
    to_goal_rad = np.asarray(
        wrap_angle_rad(np.arctan2(goal_y_m - ends[:, 1], goal_x_m - ends[:, 0]) - ends[:, 2])
    )
    sweep_m = float(np.abs(to_goal_rad).max()) * cfg.footprint.circumscribed_radius_m
    fractions = np.linspace(0.0, 1.0, max(1, math.ceil(sweep_m / cfg.corner_step_m)) + 1)
    current_m = float(
        pose_clearances_m(points, paths[:1, 0], footprint=cfg.footprint, cap_m=cfg.clearance_cap_m)[0]
    )
    for start in range(0, len(paths), chunk):
        clear = pose_clearances_m(
            points, paths[start:start + chunk], footprint=cfg.footprint, cap_m=cfg.clearance_cap_m
        )
        path_ok = motion_is_free(
            clear[:, 1:], current_clearance_m=current_m, margin_m=cfg.collision_margin_m,
            tolerance_m=cfg.collision_tolerance_m,
        )  # fmt: skip
        for index in start + np.flatnonzero(path_ok):
            sweep = np.repeat(ends[index][None, :], len(fractions), axis=0)
            sweep[:, 2] += to_goal_rad[index] * fractions
            turn = pose_clearances_m(points, sweep, footprint=cfg.footprint, cap_m=cfg.clearance_cap_m)
            if motion_is_free(
                turn[1:], current_clearance_m=float(turn[0]), margin_m=cfg.collision_margin_m,
                tolerance_m=cfg.collision_tolerance_m,
            ):  # fmt: skip
                return int(index)
    return None
