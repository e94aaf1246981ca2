"""Coverage tracking: the robot's footprint swept onto the map grid along a pose stream.

Pure: no bus. One ``CoverageTrack`` per pose source (the localizer's belief, ground truth).
A pose that jumps farther than ``max_jump_m`` from the previous one (a relocalisation, a kidnap)
is not swept across; painting restarts from the new pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.footprint import paint_sweep
from common.grid import GridSpec
from common.robot import RobotGeometry


@dataclass
class CoverageTrack:
    spec: GridSpec
    robot: RobotGeometry
    max_jump_m: float = 1.0
    covered: np.ndarray = field(init=False)
    last_pose: tuple[float, float, float] | None = field(default=None, init=False)
    jumps: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.covered = np.zeros((self.spec.height, self.spec.width), np.uint8)

    def add_pose(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        pose = (x_m, y_m, yaw_rad)
        prev = self.last_pose
        if prev is not None and math.hypot(x_m - prev[0], y_m - prev[1]) > self.max_jump_m:
            self.jumps += 1
            prev = None
        paint_sweep(self.covered, self.spec, self.robot, prev or pose, pose)
        self.last_pose = pose

    def reset(self) -> None:
        self.covered[:] = 0
        self.last_pose = None


def covered_fraction(covered: np.ndarray, region: np.ndarray) -> float:
    """Covered share of the ``region`` cells (0 when the region is empty)."""
    total = int(region.sum())
    return float((covered.astype(bool) & region).sum()) / total if total else 0.0
