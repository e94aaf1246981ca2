"""Where a corner of the plan may be driven as an arc: the map's turning space.

Continuous execution stops at a waypoint where the path turns by more than ``stop_turn_rad`` and
turns on the spot there. A corner up to ``arc_turn_rad`` may instead be driven as an arc
(``common.fillet``, drawn by the local planner's route) where the whole arc lies in the turning
space: robot centres from which the rectangle can take any heading without touching what the
a-priori map shows (a disc of the circumscribed radius, plus a margin, is free), inside the
area when the virtual boundary keeps the robot there. Along the arc the heading sweeps between
the two segments', so only there is every pose of it certainly free; elsewhere the corner stays
a stop and a pivot. What the map does not show, the local planner's checks on the live cloud
still see.

Pure: no bus.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.grid import GridSpec
from common.mapclient import KnownMap


@dataclass(frozen=True)
class TurningSpace:
    """A bool mask on the map grid: robot centres that can turn on the spot."""

    mask: np.ndarray
    spec: GridSpec

    @classmethod
    def of(cls, known: KnownMap, region: np.ndarray | None, *, robot_radius_m: float,
           margin_m: float = 0.03) -> TurningSpace:
        """From the map's free cells (within ``region`` when given: the virtual boundary)."""
        free = known.occupancy.free if region is None else known.occupancy.free & region
        # the distance from each cell centre to the nearest cell that is not free, to its face
        padded = np.pad(free.astype(np.uint8), 1)  # beyond the map: not free
        distance_px = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1] - 0.5
        reach_px = (robot_radius_m + margin_m) / known.spec.resolution_m
        return cls(distance_px >= reach_px, known.spec)

    def holds(self, points_xy: np.ndarray) -> bool:
        """Whether every (x, y) of ``points_xy`` ((N, 2), map frame) lies in the turning space."""
        if len(points_xy) == 0:
            return False
        row_f, col_f = self.spec.world_to_cell(points_xy[:, 0], points_xy[:, 1])
        rows = np.floor(np.asarray(row_f) + 0.5).astype(int)
        cols = np.floor(np.asarray(col_f) + 0.5).astype(int)
        h, w = self.mask.shape
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        return bool(inside.all() and self.mask[rows, cols].all())
