"""Where a corner of the plan may be driven as an arc: room for the footprint along it.

Continuous execution stops at a waypoint where the path turns by more than ``stop_turn_rad`` and
turns on the spot there. A corner up to ``arc_turn_rad`` may instead be driven as an arc
(``common.fillet``, drawn by the local planner's route) where the robot's rectangle, heading
along the arc, stays ``margin_m`` clear of everything the a-priori map does not show as free
(and inside the area, when the virtual boundary keeps the robot there) all along it. Lane ends
of the coverage planners sit at the in-place turning radius from the walls (0.575-0.58 m), and
the arc bends inward from there, so the rectangle clears the wall by its half-width (0.42 m) at
the arc's ends and by more in between. What the map does not show, the local planner's checks on
the live cloud still see.

Pure: no bus.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.grid import GridSpec
from common.mapclient import KnownMap
from common.robot import PANTHER, RobotGeometry

PERIMETER_STEP_M = 0.05  # the rectangle's outline is checked at this spacing


@dataclass(frozen=True)
class ArcRoom:
    """The distance [m] from each cell of the map grid to the nearest cell that is not free."""

    clearance_m: np.ndarray
    spec: GridSpec
    outline_base: np.ndarray  # (K, 2) points on the footprint's outline, base frame
    margin_m: float

    @classmethod
    def of(cls, known: KnownMap, region: np.ndarray | None, *,
           robot: RobotGeometry = PANTHER, margin_m: float = 0.02) -> ArcRoom:
        """From the map's free cells (within ``region`` when given: the virtual boundary)."""
        free = known.occupancy.free if region is None else known.occupancy.free & region
        padded = np.pad(free.astype(np.uint8), 1)  # beyond the map: not free
        # from each cell's centre to the nearest face of a cell that is not free
        distance_px = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1] \
            - 0.5
        return cls(distance_px * known.spec.resolution_m, known.spec, _outline(robot), margin_m)

    def fits(self, poses: np.ndarray) -> bool:
        """Whether the rectangle at every pose of ``poses`` ((N, 3) [x, y, yaw], map frame:
        ``common.fillet.fillet_poses``) keeps the margin; False for no pose."""
        if len(poses) == 0:
            return False
        arc_xy, headings = poses[:, :2], poses[:, 2]
        c, s = np.cos(headings)[:, None], np.sin(headings)[:, None]
        bx, by = self.outline_base[:, 0][None, :], self.outline_base[:, 1][None, :]
        x = arc_xy[:, :1] + c * bx - s * by
        y = arc_xy[:, 1:2] + s * bx + c * by
        row_f, col_f = (np.asarray(v, float) for v in self.spec.world_to_cell(x.ravel(), y.ravel()))
        h, w = self.clearance_m.shape
        if not ((row_f >= 0) & (row_f <= h - 1) & (col_f >= 0) & (col_f <= w - 1)).all():
            return False
        # between cell centres, bilinear: exact for the distance to a straight wall
        r0 = np.minimum(np.floor(row_f).astype(int), h - 2)
        c0 = np.minimum(np.floor(col_f).astype(int), w - 2)
        fr, fc = row_f - r0, col_f - c0
        d = self.clearance_m
        clearance = (d[r0, c0] * (1 - fr) * (1 - fc) + d[r0 + 1, c0] * fr * (1 - fc)
                     + d[r0, c0 + 1] * (1 - fr) * fc + d[r0 + 1, c0 + 1] * fr * fc)
        return bool((clearance >= self.margin_m).all())


def _outline(robot: RobotGeometry) -> np.ndarray:
    """Points along the footprint's four sides, ``PERIMETER_STEP_M`` apart, corners included."""
    corners = robot.corners_base()
    sides = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / PERIMETER_STEP_M)))
        sides.append(a + (b - a) * np.linspace(0.0, 1.0, n, endpoint=False)[:, None])
    return np.concatenate(sides)
