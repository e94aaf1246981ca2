"""The robot's geometry (Husarion Panther class), defined once.

Base frame: x forward, y left, z up, origin at the footprint centre on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RobotGeometry:
    length_m: float = 0.80  # along x
    width_m: float = 0.84  # along y
    body_height_m: float = 0.35
    lidar_xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.55)  # sensor origin in the base frame

    @property
    def coverage_radius_m(self) -> float:
        """Radius of the largest circle inside the footprint."""
        return min(self.length_m, self.width_m) / 2

    @property
    def robot_radius_m(self) -> float:
        """Radius of the smallest circle containing the footprint."""
        return math.hypot(self.length_m / 2, self.width_m / 2)

    def corners_base(self) -> np.ndarray:
        """(4, 2) footprint corners in the base frame, counter-clockwise."""
        hx, hy = self.length_m / 2, self.width_m / 2
        return np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])


PANTHER = RobotGeometry()
