"""Wheel odometry of a skid-steer robot as its driver computes it, with turn slip and encoder noise.

Model (differential-drive kinematics with an effective track, Mandow et al. 2007, "Experimental
kinematics for wheeled skid-steer mobile robots", IROS): a skid-steer base turning at ω needs its
wheel sides to run at v ± ω·B_eff/2, where the effective track B_eff is larger than the geometric
one because the wheels skid sideways. A driver calibrated with B_eff still mis-estimates the turn
by the part of the skid that varies with the surface: the wheels run ``(1 + yaw_slip)`` times the
calibrated amount, so the odometry over-reports every rotation by ``yaw_slip`` (0.01 → 3.6° per
full turn in place, the default band). Each side's travel also gets multiplicative Gaussian
encoder noise ``wheel_noise`` per step. Pure: no pybullet, no clock; the caller injects the rng.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OdometryParams:
    effective_track_m: float = 0.85  # calibrated skid-steer track (geometric ≈ 0.72 m)
    yaw_slip: float = 0.01  # extra relative wheel travel while turning
    wheel_noise: float = 0.01  # relative std-dev of each side's travel per step


@dataclass
class OdomState:
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    v_mps: float = 0.0
    w_radps: float = 0.0


def integrate_wheels(state: OdomState, *, ds_m: float, dyaw_rad: float, dt_s: float,
                     params: OdometryParams, rng: np.random.Generator) -> OdomState:
    """Advance odometry by one step in which the wheels drove ``ds_m`` forward and ``dyaw_rad``
    of (calibrated) rotation; returns the new state."""
    left_m, right_m = _wheel_travel(ds_m, dyaw_rad, params)
    noise = rng.normal(0.0, params.wheel_noise, 2)
    left_m, right_m = left_m * (1 + noise[0]), right_m * (1 + noise[1])
    ds = (left_m + right_m) / 2
    dyaw = (right_m - left_m) / params.effective_track_m
    heading = state.yaw_rad + dyaw / 2
    yaw = math.atan2(math.sin(state.yaw_rad + dyaw), math.cos(state.yaw_rad + dyaw))
    x = float(state.x_m + ds * math.cos(heading))
    y = float(state.y_m + ds * math.sin(heading))
    return OdomState(x, y, yaw, float(ds / dt_s), float(dyaw / dt_s))


def _wheel_travel(ds_m: float, dyaw_rad: float, params: OdometryParams) -> tuple[float, float]:
    """(left, right) side travel of a skid-steer that moved ds and turned dyaw, slip included."""
    turn_m = dyaw_rad * params.effective_track_m / 2 * (1 + params.yaw_slip)
    return ds_m - turn_m, ds_m + turn_m
