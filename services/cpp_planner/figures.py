"""Plan figures in the style of the thesis' Fig. 5.1: map, ordered waypoints, links.

OpenCV drawing only (matplotlib is not a dependency). Colours: obstacles dark grey, free space
not to be covered light grey, target cells pale blue, and target cells that the swept footprint
misses salmon (when ``covered`` is given). Waypoints are stars coloured by visiting order with
the reversed viridis colormap (first pose lightest/yellow, last darkest/purple, as in the
thesis); consecutive waypoints are joined by dashed lines. The map is cropped to its free space,
then upscaled (nearest neighbour) to ≥ 700 px; a title goes in a white band above it. Input poses
are (N, 3) ``[row, col, yaw_rad]`` pixels; the output is a BGR uint8 image.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

OBSTACLE_BGR = (60, 60, 60)
FREE_BGR = (225, 225, 225)
TARGET_BGR = (245, 225, 190)
MISSED_BGR = (140, 160, 250)
LINK_BGR = (90, 90, 90)
MIN_SIDE_PX = 700
TITLE_BAND_PX = 30
CROP_MARGIN_PX = 8


def draw_plan(free: np.ndarray, poses: np.ndarray, *, target: np.ndarray | None = None,
              covered: np.ndarray | None = None, title: str = "") -> np.ndarray:
    """BGR figure of a plan over its map (see the module docstring for the colours)."""
    r0, r1, c0, c1 = _crop_box(free, margin_px=CROP_MARGIN_PX)
    canvas = _background(free, target=target, covered=covered)[r0:r1, c0:c1]
    scale = max(1, math.ceil(MIN_SIDE_PX / max(canvas.shape[:2])))
    canvas = cv2.resize(canvas, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    points_rc = np.asarray(poses, float).reshape(-1, 3)[:, :2] - (r0, c0)
    points_xy = (points_rc[:, ::-1] + 0.5) * scale
    _dashed_polyline(canvas, points_xy, dash_px=max(4, 3 * scale))
    _stars(canvas, points_xy, size_px=_star_size_px(points_xy, largest_px=max(7, 4 * scale)))
    if title:
        band = np.full((TITLE_BAND_PX, canvas.shape[1], 3), 255, np.uint8)
        cv2.putText(band, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1,
                    cv2.LINE_AA)
        canvas = np.vstack([band, canvas])
    return canvas


def save_plan_figure(path: str | Path, free: np.ndarray, poses: np.ndarray, **kwargs) -> Path:
    """``draw_plan`` written as a PNG (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), draw_plan(free, poses, **kwargs)):
        raise OSError(f"could not write figure {path}")
    return path


def _crop_box(free: np.ndarray, *, margin_px: int) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 around the free space, with a margin (all if none is free)."""
    rows, cols = np.nonzero(free)
    if len(rows) == 0:
        return 0, free.shape[0], 0, free.shape[1]
    return (max(rows.min() - margin_px, 0), min(rows.max() + margin_px + 1, free.shape[0]),
            max(cols.min() - margin_px, 0), min(cols.max() + margin_px + 1, free.shape[1]))


def _background(free: np.ndarray, *, target: np.ndarray | None,
                covered: np.ndarray | None) -> np.ndarray:
    canvas = np.empty(free.shape + (3,), np.uint8)
    canvas[:] = OBSTACLE_BGR
    canvas[free] = FREE_BGR
    if target is not None:
        canvas[target & free] = TARGET_BGR
        if covered is not None:
            canvas[target & free & ~covered] = MISSED_BGR
    return canvas


def _order_colours(n: int) -> np.ndarray:
    """(n, 3) BGR: reversed viridis, light (first) to dark (last)."""
    ramp = np.linspace(255, 0, max(n, 1)).astype(np.uint8).reshape(-1, 1)
    return cv2.applyColorMap(ramp, cv2.COLORMAP_VIRIDIS).reshape(-1, 3)[:n]


def _dashed_polyline(canvas: np.ndarray, points_xy: np.ndarray, *, dash_px: int) -> None:
    for a, b in zip(points_xy[:-1], points_xy[1:], strict=True):
        length = float(np.hypot(*(b - a)))
        n_dashes = max(1, int(length // (2 * dash_px)))
        for k in range(n_dashes):
            t0, t1 = (2 * k) / (2 * n_dashes), (2 * k + 1) / (2 * n_dashes)
            p0, p1 = a + t0 * (b - a), a + t1 * (b - a)
            cv2.line(canvas, _pt(p0), _pt(p1), LINK_BGR, 1, cv2.LINE_AA)


def _stars(canvas: np.ndarray, points_xy: np.ndarray, *, size_px: int) -> None:
    for point, colour in zip(points_xy, _order_colours(len(points_xy)), strict=True):
        bgr = tuple(int(v) for v in colour)
        cv2.drawMarker(canvas, _pt(point), bgr, cv2.MARKER_STAR, size_px, 1 if size_px < 7 else 2,
                       cv2.LINE_AA)


def _star_size_px(points_xy: np.ndarray, *, largest_px: int) -> int:
    """Stars no wider than ~the median gap between consecutive waypoints (dense plans stay legible)."""
    if len(points_xy) < 2:
        return largest_px
    median_gap_px = float(np.median(np.linalg.norm(np.diff(points_xy, axis=0), axis=1)))
    return int(np.clip(0.9 * median_gap_px, 3, largest_px))


def _pt(xy: np.ndarray) -> tuple[int, int]:
    return int(round(float(xy[0]))), int(round(float(xy[1])))
