"""Odometry motion model for a differential / skid-steer base, sampled for many particles.

Thrun, Burgard, Fox, Probabilistic Robotics, Table 5.6 (sample_motion_model_odometry): the
odometry step is split into rot1, trans, rot2, each perturbed by zero-mean Gaussian noise with
    var(rot1)  = α1·rot1² + α2·trans²
    var(trans) = α3·trans² + α4·(rot1² + rot2²)
    var(rot2)  = α1·rot2² + α2·trans²
As in Nav2's DifferentialMotionModel, a step shorter than 1 cm has rot1 = 0 (a turn on the spot),
and the rotation that enters the noise is the smaller of the angle and its complement to π, so
driving backwards is not mistaken for two half turns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.localizer.amcl.pose2d import wrap_rad

MIN_TRANSLATION_FOR_HEADING_M = 0.01


@dataclass(frozen=True)
class OdometryNoise:
    alpha1: float
    alpha2: float
    alpha3: float
    alpha4: float


def sample_odometry_motion(
    particles: np.ndarray,
    *,
    odom_from: np.ndarray,
    odom_to: np.ndarray,
    noise: OdometryNoise,
    rng: np.random.Generator,
) -> np.ndarray:
    """(P, 3) particles moved by the odometry step odom_from → odom_to, each with its own noise."""
    rot1, trans, rot2 = decompose_odometry_step(odom_from, odom_to)
    rot1_n, rot2_n = _noise_angle(rot1), _noise_angle(rot2)
    sd_rot1 = np.sqrt(noise.alpha1 * rot1_n**2 + noise.alpha2 * trans**2)
    sd_trans = np.sqrt(noise.alpha3 * trans**2 + noise.alpha4 * (rot1_n**2 + rot2_n**2))
    sd_rot2 = np.sqrt(noise.alpha1 * rot2_n**2 + noise.alpha2 * trans**2)
    n = particles.shape[0]
    hat_rot1 = rot1 - rng.normal(0.0, 1.0, n) * sd_rot1
    hat_trans = trans - rng.normal(0.0, 1.0, n) * sd_trans
    hat_rot2 = rot2 - rng.normal(0.0, 1.0, n) * sd_rot2
    heading = particles[:, 2] + hat_rot1
    moved = np.empty_like(particles)
    moved[:, 0] = particles[:, 0] + hat_trans * np.cos(heading)
    moved[:, 1] = particles[:, 1] + hat_trans * np.sin(heading)
    moved[:, 2] = wrap_rad(heading + hat_rot2)
    return moved


def decompose_odometry_step(
    odom_from: np.ndarray, odom_to: np.ndarray
) -> tuple[float, float, float]:
    """(rot1_rad, trans_m, rot2_rad) of one odometry step."""
    dx, dy = odom_to[0] - odom_from[0], odom_to[1] - odom_from[1]
    trans = float(np.hypot(dx, dy))
    rot1 = 0.0
    if trans >= MIN_TRANSLATION_FOR_HEADING_M:
        rot1 = float(wrap_rad(np.arctan2(dy, dx) - odom_from[2]))
    rot2 = float(wrap_rad(odom_to[2] - odom_from[2] - rot1))
    return rot1, trans, rot2


def _noise_angle(angle_rad: float) -> float:
    return float(min(abs(wrap_rad(angle_rad)), abs(wrap_rad(angle_rad - np.pi))))
