"""Rectangular footprint checks against a 2D obstacle cloud, vectorised over poses × points.

The clearance of a pose is measured with the body-frame box distance
``max(|x_b| − L/2, |y_b| − W/2)`` of each obstacle point (x_b, y_b) expressed in the pose's frame:
negative inside the rectangle, 0 on its edge, and equal to the margin at which a rectangle
inflated by that margin on every side would touch the point (the L∞ distance in the body frame;
it under-estimates the Euclidean gap near the corners by at most √2). A pose collides with a
margin m when its clearance is below m. Because ``x_b = [cos θ, sin θ]·p − (cos θ·x + sin θ·y)``,
the transforms of all points into all poses are two broadcast (N, 1) × (1, M) products (plain
numpy broadcasting rather than BLAS: a k = 2 matrix product gains nothing and OpenBLAS threads
spin badly on a loaded 2-core machine).

A coarse pre-filter drops points that no pose can reach: further than (largest pose distance +
circumscribed radius + clearance cap) from the base origin.

Poses and points are in the robot base frame at the current pose (x forward, y left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.robot import PANTHER


@dataclass(frozen=True)
class Footprint:
    """A rectangle centred on the base origin: ``length_m`` along x, ``width_m`` along y."""

    length_m: float = PANTHER.length_m
    width_m: float = PANTHER.width_m

    @property
    def half_length_m(self) -> float:
        return 0.5 * self.length_m

    @property
    def half_width_m(self) -> float:
        return 0.5 * self.width_m

    @property
    def inscribed_radius_m(self) -> float:
        return min(self.half_length_m, self.half_width_m)

    @property
    def circumscribed_radius_m(self) -> float:
        return math.hypot(self.half_length_m, self.half_width_m)


def pose_clearances_m(
    points_base: np.ndarray, poses: np.ndarray, *, footprint: Footprint, cap_m: float
) -> np.ndarray:
    """Box clearance (m, signed, capped at ``cap_m``) of each pose in ``poses`` (..., 3).

    Returns an array of shape ``poses.shape[:-1]``; ``cap_m`` where no point is that close.
    """
    poses = np.asarray(poses, dtype=np.float32)
    shape = poses.shape[:-1]
    flat = poses.reshape(-1, 3)
    reach_m = float(np.hypot(flat[:, 0], flat[:, 1]).max(initial=0.0))
    points = nearby_points(points_base, reach_m=reach_m + footprint.circumscribed_radius_m + cap_m)
    if len(points) == 0 or len(flat) == 0:
        return np.full(shape, cap_m, dtype=np.float32)
    cos_yaw, sin_yaw = np.cos(flat[:, 2]), np.sin(flat[:, 2])
    x, y = flat[:, 0], flat[:, 1]
    px, py = points[None, :, 0], points[None, :, 1]
    local_x = cos_yaw[:, None] * px
    local_x += sin_yaw[:, None] * py
    local_x -= (cos_yaw * x + sin_yaw * y)[:, None]
    local_y = cos_yaw[:, None] * py
    local_y -= sin_yaw[:, None] * px
    local_y -= (cos_yaw * y - sin_yaw * x)[:, None]
    np.abs(local_x, out=local_x)
    local_x -= footprint.half_length_m
    np.abs(local_y, out=local_y)
    local_y -= footprint.half_width_m
    np.maximum(local_x, local_y, out=local_x)
    clearance = local_x.min(axis=1)
    return np.minimum(clearance, cap_m).reshape(shape)


def nearby_points(points_base: np.ndarray, *, reach_m: float) -> np.ndarray:
    """The float32 (K, 2) subset of the cloud within ``reach_m`` of the base origin."""
    points = np.asarray(points_base, dtype=np.float32).reshape(-1, 2)
    keep = np.einsum("ij,ij->i", points, points) <= reach_m * reach_m
    return points[keep]


def motion_is_free(
    clearances_m: np.ndarray, *, current_clearance_m: float, margin_m: float, tolerance_m: float
) -> np.ndarray:
    """Which trajectories (rows of ``clearances_m`` (..., S)) never come closer than allowed."""
    threshold_m = clearance_threshold_m(
        current_clearance_m, margin_m=margin_m, tolerance_m=tolerance_m
    )
    return np.all(clearances_m >= threshold_m, axis=-1)


def beyond_reach_ignored(
    clearances_m: np.ndarray, poses: np.ndarray, *, reach_m: float, cap_m: float
) -> np.ndarray:
    """``clearances_m`` (..., S) of trajectories ``poses`` (..., S, 3) from the base origin, with
    every pose farther along its trajectory than ``reach_m`` counted free (``cap_m``): the robot
    stops before it (a route's stop), so what lies there does not count."""
    steps = np.diff(poses[..., :2], axis=-2, prepend=np.zeros_like(poses[..., :1, :2]))
    travelled_m = np.cumsum(np.hypot(steps[..., 0], steps[..., 1]), axis=-1)
    return np.where(travelled_m <= reach_m, clearances_m, cap_m)


def clearance_threshold_m(
    current_clearance_m: float, *, margin_m: float, tolerance_m: float
) -> float:
    """The clearance a motion must keep, given the clearance the robot has now.

    Normally ``margin_m``. When the robot already is inside the margin (coverage drives close to
    walls), it may come closer by ``tolerance_m`` per cycle but never below half the margin; below
    that it may only keep or increase its clearance, so that it can still leave or slide along the
    obstacle but cannot ratchet into it cycle after cycle.
    """
    floor_m = 0.5 * margin_m
    if current_clearance_m < floor_m:
        return current_clearance_m - 1e-4
    return max(min(margin_m, current_clearance_m - tolerance_m), floor_m)


def rotation_is_free(
    points_base: np.ndarray,
    from_yaw_rad: float,
    to_yaw_rad: float,
    *,
    footprint: Footprint,
    margin_m: float,
    tolerance_m: float = 0.005,
    max_corner_step_m: float = 0.02,
) -> bool:
    """Whether turning in place from ``from_yaw_rad`` to ``to_yaw_rad`` is collision-free.

    Yaws are relative to the base frame of ``points_base`` (the current pose is yaw 0); the
    robot sweeps every angle between them, in the direction of ``to − from``, sampled so that a
    corner moves at most ``max_corner_step_m`` between samples.
    """
    sweep_rad = to_yaw_rad - from_yaw_rad
    steps = max(1, math.ceil(abs(sweep_rad) * footprint.circumscribed_radius_m / max_corner_step_m))
    yaws = from_yaw_rad + np.linspace(0.0, sweep_rad, steps + 1)
    poses = np.stack([np.zeros_like(yaws), np.zeros_like(yaws), yaws], axis=1)
    clearances = pose_clearances_m(points_base, poses, footprint=footprint, cap_m=margin_m + 1.0)
    free = motion_is_free(
        clearances[1:],
        current_clearance_m=float(clearances[0]),
        margin_m=margin_m,
        tolerance_m=tolerance_m,
    )
    return bool(free)
