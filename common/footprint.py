"""Painting the robot footprint onto a grid: at a pose, and swept between consecutive poses.

The swept area between two poses is approximated by the convex hull of the two rectangles plus
intermediate rectangles every ``max_step`` of translation or rotation, so a fast or turning robot
leaves no gaps. All painting happens in pixel space with ``cv2.fillConvexPoly`` on corners rounded
to cell centres: a cell counts as covered when its centre lies within about half a cell of the
footprint, i.e. when the footprint touches it (at most one cell more per side than the exact area).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from common.grid import GridSpec
from common.robot import RobotGeometry


def footprint_pixels(spec: GridSpec, robot: RobotGeometry, x_m: float, y_m: float,
                     yaw_rad: float) -> np.ndarray:
    """(4, 2) int32 footprint corners as (col, row) pixel coordinates for OpenCV."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    corners = robot.corners_base() @ np.array([[c, s], [-s, c]]) + (x_m, y_m)
    rows, cols = spec.world_to_cell(corners[:, 0], corners[:, 1])
    return np.round(np.stack([cols, rows], axis=1)).astype(np.int32)


def paint_sweep(canvas: np.ndarray, spec: GridSpec, robot: RobotGeometry,
                a: tuple[float, float, float], b: tuple[float, float, float], *,
                max_step_m: float = 0.2, max_step_rad: float = 0.35) -> None:
    """Set to 1 every cell of ``canvas`` (uint8, H×W) that the footprint touches from pose a to b."""
    dist = math.hypot(b[0] - a[0], b[1] - a[1])
    dyaw = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
    n = max(1, math.ceil(max(dist / max_step_m, abs(dyaw) / max_step_rad)))
    prev = footprint_pixels(spec, robot, *a)
    for i in range(1, n + 1):
        t = i / n
        pose = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * dyaw)
        cur = footprint_pixels(spec, robot, *pose)
        hull = cv2.convexHull(np.concatenate([prev, cur]))
        cv2.fillConvexPoly(canvas, hull, 1)
        prev = cur


def reachable_band_mask(free: np.ndarray, spec: GridSpec, robot: RobotGeometry,
                        clearance_m: float = 0.05) -> np.ndarray:
    """Free cells a footprint can touch while keeping ``clearance_m`` from every obstacle.

    Computed with axis-aligned and rotated rectangle erosions: a centre is admissible for a
    heading if the footprint grown by the clearance fits; the union over 8 headings of the
    footprints at admissible centres is the reachable set.
    """
    reach = np.zeros(free.shape, np.uint8)
    blocked = (~free).astype(np.uint8)
    for yaw in np.linspace(0, math.pi, 8, endpoint=False):
        kernel = _rect_kernel(spec, robot, yaw, clearance_m)
        centres = cv2.dilate(blocked, kernel) == 0
        reach |= cv2.dilate(centres.astype(np.uint8), _rect_kernel(spec, robot, yaw, 0.0)).astype(np.uint8)
    return (reach > 0) & free


def _rect_kernel(spec: GridSpec, robot: RobotGeometry, yaw: float, grow_m: float) -> np.ndarray:
    hx = robot.length_m / 2 + grow_m
    hy = robot.width_m / 2 + grow_m
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ np.array([[c, s], [-s, c]])
    px = corners / spec.resolution_m
    half = int(math.ceil(np.abs(px).max()))
    kernel = np.zeros((2 * half + 1, 2 * half + 1), np.uint8)
    pts = np.round(np.stack([px[:, 0] + half, -px[:, 1] + half], axis=1)).astype(np.int32)
    cv2.fillConvexPoly(kernel, pts, 1)
    return kernel
