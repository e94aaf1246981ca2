"""Tiny map helpers for the planner tests: synthetic rooms and one HouseExpo rasteriser."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

HOUSEEXPO_JSON = Path(__file__).resolve().parents[1] / "data" / "houseexpo" / "json_original"


def houseexpo_free(map_id: str, *, resolution_m: float, pad_px: int = 4) -> np.ndarray:
    """Free-space mask of a HouseExpo plan: the filled outer polygon ``verts`` (no y flip)."""
    verts = np.asarray(json.loads((HOUSEEXPO_JSON / f"{map_id}.json").read_text())["verts"], float)
    px = np.rint((verts - verts.min(axis=0)) / resolution_m).astype(np.int32) + pad_px
    img = np.zeros((px[:, 1].max() + pad_px + 1, px[:, 0].max() + pad_px + 1), np.uint8)
    cv2.fillPoly(img, [px], 1)
    return img > 0


def room(h: int = 120, w: int = 160) -> np.ndarray:
    free = np.zeros((h, w), bool)
    free[2:-2, 2:-2] = True
    return free


def l_shape() -> np.ndarray:
    free = room(200, 200)
    free[:110, 100:] = False
    return free


def pillar_room() -> np.ndarray:
    free = room(160, 200)
    free[60:100, 80:120] = False
    return free


def swept_coverage(poses: np.ndarray, shape: tuple[int, int], *, radius_px: float) -> np.ndarray:
    """Cells swept by a disc of ``radius_px`` moving along the pose sequence."""
    swept = np.zeros(shape, np.uint8)
    pts = np.rint(poses[:, 1::-1]).astype(np.int32)  # (col, row) for OpenCV
    thickness = max(1, int(round(2 * radius_px)))
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        cv2.line(swept, tuple(map(int, a)), tuple(map(int, b)), 1, thickness)
    for p in pts:
        cv2.circle(swept, tuple(map(int, p)), int(radius_px), 1, -1)
    return swept > 0
