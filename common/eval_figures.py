"""Figures of ``covnav eval``, drawn with OpenCV (no plotting library):

- ``mission_figure``: one run in the style of the thesis' Fig. 5.12 — the map cropped to the area
  of interest with a 1 m margin, the area outlined, covered cells of the area green and uncovered
  free cells red, the ground-truth path coloured by time (viridis, dark = start), failed
  waypoints as crosses, and a title with algorithm, planner, coverage and time;
- ``coverage_plot``: ground-truth coverage against sim time, one colour per algorithm, one line
  per seed.

Images are BGR uint8; one map cell is ``scale`` pixels, image rows follow the map's (row 0 north).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from common.grid import GridSpec

FIDELITY = 0.001  # a figure's covered share of the area must match the run's coverage this well
MARGIN_M = 1.0
TARGET_PX = 640  # the longer side of a figure's map part, about
FONT = cv2.FONT_HERSHEY_SIMPLEX
BGR = {
    "obstacle": (70, 70, 70), "free": (255, 255, 255), "outside": (215, 215, 215),
    "covered": (150, 215, 150), "uncovered": (70, 70, 235), "area": (190, 90, 0),
    "failed": (200, 0, 200), "text": (20, 20, 20), "grid": (225, 225, 225),
}
# one colour per algorithm number 1..6 (and a spare), as distinct as BGR allows
PALETTE = ((180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148),
           (75, 86, 140), (127, 127, 127))


def mission_figure(path: Path, *, spec: GridSpec, free: np.ndarray, area: np.ndarray,
                   covered: np.ndarray, trajectory: Sequence[tuple[float, float, float]],
                   failed_xy: Sequence[tuple[float, float]], coverage: float, title: str) -> None:
    """Write the run's figure to ``path`` (PNG). ``free``, ``area`` (free cells of the area of
    interest) and ``covered`` are (H, W) masks of the map; ``trajectory`` (sim s, x_m, y_m).
    AssertionError when the green cells do not give ``coverage`` within FIDELITY."""
    shown = covered.astype(bool) & area
    drawn = float(shown.sum()) / max(1, int(area.sum()))
    assert abs(drawn - coverage) <= FIDELITY, f"figure coverage {drawn:.4f} != run's {coverage:.4f}"
    r0, r1, c0, c1 = _crop(spec, area)
    scale = max(1, math.ceil(TARGET_PX / max(r1 - r0, c1 - c0)))
    cells = np.empty((r1 - r0, c1 - c0, 3), np.uint8)
    cells[:] = BGR["obstacle"]
    sub = (slice(r0, r1), slice(c0, c1))
    cells[free[sub]] = BGR["outside"]
    cells[area[sub]] = BGR["uncovered"]
    cells[shown[sub]] = BGR["covered"]
    image = cv2.resize(cells, ((c1 - c0) * scale, (r1 - r0) * scale), interpolation=cv2.INTER_NEAREST)

    def px(x_m: float, y_m: float) -> tuple[int, int]:
        row, col = spec.world_to_cell(x_m, y_m)
        return int(round((float(col) - c0 + 0.5) * scale)), int(round((float(row) - r0 + 0.5) * scale))

    contours, _ = cv2.findContours(area[sub].astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, [c * scale + scale // 2 for c in contours], -1, BGR["area"],
                     max(2, scale // 2), cv2.LINE_AA)
    _draw_path(image, [px(x, y) for _, x, y in trajectory], max(1, scale // 2))
    for x, y in failed_xy:
        cv2.drawMarker(image, px(x, y), BGR["failed"], cv2.MARKER_TILTED_CROSS, 4 * scale + 6, 2)
    image = _with_title(image, title)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")


def coverage_plot(path: Path, series: Sequence[tuple[str, int, Sequence[Sequence[float]]]], *,
                  title: str) -> None:
    """Coverage [%] against sim time [min]; ``series``: (label, colour index, [(sim s, fraction)])
    — several series may share a label (seeds), the legend names each label once."""
    width, height, left, right, top, bottom = 760, 440, 60, 170, 40, 45
    image = np.full((height, width, 3), 255, np.uint8)
    t_max = max((s[-1][0] for _, _, s in series if s), default=60.0) / 60
    t_max = _nice_ceiling(max(t_max, 0.5))
    plot_w, plot_h = width - left - right, height - top - bottom

    def px(t_min: float, pct: float) -> tuple[int, int]:
        return (int(round(left + plot_w * t_min / t_max)),
                int(round(top + plot_h * (1 - pct / 100))))

    for pct in range(0, 101, 20):
        cv2.line(image, px(0, pct), px(t_max, pct), BGR["grid"], 1)
        cv2.putText(image, f"{pct}", (left - 32, px(0, pct)[1] + 5), FONT, 0.45, BGR["text"], 1,
                    cv2.LINE_AA)
    for i in range(6):
        t = t_max * i / 5
        cv2.line(image, px(t, 0), px(t, 100), BGR["grid"], 1)
        cv2.putText(image, f"{t:g}", (px(t, 0)[0] - 10, top + plot_h + 18), FONT, 0.45,
                    BGR["text"], 1, cv2.LINE_AA)
    cv2.rectangle(image, px(0, 100), px(t_max, 0), BGR["text"], 1)
    cv2.putText(image, "sim time [min]", (left + plot_w // 2 - 55, height - 8), FONT, 0.5,
                BGR["text"], 1, cv2.LINE_AA)
    cv2.putText(image, "%", (8, top + plot_h // 2), FONT, 0.5, BGR["text"], 1, cv2.LINE_AA)
    cv2.putText(image, title, (left, 25), FONT, 0.55, BGR["text"], 1, cv2.LINE_AA)
    labels: dict[str, int] = {}
    for label, colour, samples in series:
        points = np.array([px(t / 60, 100 * f) for t, f in samples], np.int32)
        if len(points) > 1:
            cv2.polylines(image, [points], False, PALETTE[colour % len(PALETTE)], 2, cv2.LINE_AA)
        labels.setdefault(label, colour)
    for i, (label, colour) in enumerate(labels.items()):
        y = top + 12 + 22 * i
        cv2.line(image, (width - right + 12, y), (width - right + 36, y),
                 PALETTE[colour % len(PALETTE)], 3)
        cv2.putText(image, label, (width - right + 42, y + 5), FONT, 0.45, BGR["text"], 1,
                    cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")


def _crop(spec: GridSpec, area: np.ndarray) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 of the area's bounding box plus MARGIN_M, inside the map."""
    rows, cols = np.nonzero(area)
    if len(rows) == 0:
        return 0, spec.height, 0, spec.width
    margin = int(round(MARGIN_M / spec.resolution_m))
    return (max(0, rows.min() - margin), min(spec.height, rows.max() + 1 + margin),
            max(0, cols.min() - margin), min(spec.width, cols.max() + 1 + margin))


def _draw_path(image: np.ndarray, points: Sequence[tuple[int, int]], thickness: int) -> None:
    """The path as segments coloured by their order (viridis: dark purple first, yellow last)."""
    if len(points) < 2:
        return
    ramp = cv2.applyColorMap(np.linspace(0, 255, len(points) - 1).astype(np.uint8).reshape(-1, 1),
                             cv2.COLORMAP_VIRIDIS).reshape(-1, 3)
    for (a, b), colour in zip(zip(points[:-1], points[1:], strict=True), ramp, strict=True):
        cv2.line(image, a, b, tuple(int(v) for v in colour), thickness, cv2.LINE_AA)


def _with_title(image: np.ndarray, title: str) -> np.ndarray:
    """The image under a white band holding ``title`` (one line per ``\\n``)."""
    lines = title.split("\n")
    band = np.full((12 + 22 * len(lines), max(image.shape[1], 420), 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(band, line, (8, 24 + 22 * i), FONT, 0.55, BGR["text"], 1, cv2.LINE_AA)
    body = np.full((image.shape[0], band.shape[1], 3), 255, np.uint8)
    body[:, :image.shape[1]] = image
    return np.vstack([band, body])


def _nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 2.5, 5 × 10^k at or above ``value``."""
    exp = 10 ** math.floor(math.log10(value))
    return next(step * exp for step in (1, 2, 2.5, 5, 10) if step * exp >= value)
