"""Crop filters of the thesis' perception pipeline (§5.2.1, Fig. 5.4): box, z band, radius.

Each filter returns a boolean *keep* mask over the points, so that the pipeline can combine them
and compact the cloud once. Points are float32 (N, 3) in the robot BASE frame: x forward, y left,
z up, origin on the ground under the base centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorMount:
    """Pose of the lidar in the base frame (the sensor is level: no roll or pitch)."""

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.55
    yaw_rad: float = 0.0


def sensor_to_base(points_sensor: np.ndarray, *, sensor_in_base: SensorMount) -> np.ndarray:
    """float32 (N, 3) sensor-frame points → float32 (N, 3) base-frame points.

    The result is a transposed view of a (3, N) array, so each coordinate column is contiguous
    and the masks below run at memory speed. NaN points stay NaN.
    """
    c = np.float32(np.cos(sensor_in_base.yaw_rad))
    s = np.float32(np.sin(sensor_in_base.yaw_rad))
    cols = np.ascontiguousarray(points_sensor.T)
    out = np.empty_like(cols)
    np.multiply(c, cols[0], out=out[0])
    out[0] -= s * cols[1]
    out[0] += np.float32(sensor_in_base.x_m)
    np.multiply(s, cols[0], out=out[1])
    out[1] += c * cols[1]
    out[1] += np.float32(sensor_in_base.y_m)
    np.add(cols[2], np.float32(sensor_in_base.z_m), out=out[2])
    return out.T


def finite_mask(points_base: np.ndarray) -> np.ndarray:
    """True for points whose three coordinates are finite (lidar no-return slots are not)."""
    keep = np.isfinite(points_base[:, 0])
    keep &= np.isfinite(points_base[:, 1])
    keep &= np.isfinite(points_base[:, 2])
    return keep


def outside_box_mask(
    points_base: np.ndarray,
    *,
    box_min_m: tuple[float, float, float],
    box_max_m: tuple[float, float, float],
) -> np.ndarray:
    """True for points outside the axis-aligned box [box_min, box_max] (the robot and its mount)."""
    inside = np.ones(points_base.shape[0], dtype=bool)
    for axis in range(3):
        coord = points_base[:, axis]
        inside &= (coord >= box_min_m[axis]) & (coord <= box_max_m[axis])
    return ~inside


def z_band_mask(points_base: np.ndarray, *, z_min_m: float, z_max_m: float) -> np.ndarray:
    """True for points with z_min ≤ z ≤ z_max: drops the ground and what is above the robot."""
    z = points_base[:, 2]
    return (z >= z_min_m) & (z <= z_max_m)


def radial_mask(points_base: np.ndarray, *, max_range_m: float) -> np.ndarray:
    """True for points whose horizontal distance from the base origin is ≤ max_range_m."""
    x, y = points_base[:, 0], points_base[:, 1]
    return x * x + y * y <= np.float32(max_range_m) ** 2
