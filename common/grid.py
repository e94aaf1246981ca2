"""Occupancy grids: the one place where grid cells and map-frame metres are converted.

Conventions (ROS map_server semantics):
- An image array has shape (H, W); row 0 is the *top* row of the PNG.
- ``origin_xy_m`` is the map-frame position of the bottom-left corner of the bottom-left cell.
- Cell (row, col) has its centre at x = origin_x + (col + 0.5)·res, y = origin_y + (H − row − 0.5)·res.
- Yaw is counter-clockwise from +x in the map frame. +x is +col, +y is −row, so a heading
  expressed in image terms is ``atan2(-d_row, d_col)``.
- Occupancy PNG values: 254 free, 0 occupied, 205 unknown (map_saver's trinary output);
  when reading, > 250 is free and < 50 occupied (ipa and map_server thresholds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import yaml

from common.messages import PNG_SIGNATURE

FREE_PX = 254
OCCUPIED_PX = 0
UNKNOWN_PX = 205


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a (H, W) grid in the map frame."""

    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    width: int
    height: int

    def cell_to_world(self, rows: np.ndarray | float, cols: np.ndarray | float):
        """Cell centre(s) → map-frame (x, y) in metres. Fractional cells are allowed."""
        x = self.origin_x_m + (np.asarray(cols, dtype=float) + 0.5) * self.resolution_m
        y = self.origin_y_m + (self.height - np.asarray(rows, dtype=float) - 0.5) * self.resolution_m
        return x, y

    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float):
        """Map-frame (x, y) → fractional (row, col); round or floor as the caller needs."""
        col = (np.asarray(x, dtype=float) - self.origin_x_m) / self.resolution_m - 0.5
        row = self.height - (np.asarray(y, dtype=float) - self.origin_y_m) / self.resolution_m - 0.5
        return row, col

    def world_to_index(self, x: float, y: float) -> tuple[int, int]:
        """Map-frame point → the integer (row, col) of the cell that contains it."""
        row, col = self.world_to_cell(x, y)
        return int(math.floor(float(row) + 0.5)), int(math.floor(float(col) + 0.5))

    def contains(self, x: float, y: float) -> bool:
        row, col = self.world_to_index(x, y)
        return 0 <= row < self.height and 0 <= col < self.width

    @property
    def cell_area_m2(self) -> float:
        return self.resolution_m**2


def image_yaw_to_world(d_row: np.ndarray | float, d_col: np.ndarray | float):
    """Heading (rad, map frame) of a step of (d_row, d_col) cells."""
    return np.arctan2(-np.asarray(d_row, dtype=float), np.asarray(d_col, dtype=float))


@dataclass(frozen=True)
class OccupancyMap:
    """An a-priori occupancy map: trinary image plus its geometry."""

    image: np.ndarray  # uint8 (H, W), map_saver values
    spec: GridSpec
    name: str = "map"

    @property
    def free(self) -> np.ndarray:
        return self.image > 250

    @property
    def occupied(self) -> np.ndarray:
        return self.image < 50


def load_map_yaml(path: str | Path) -> OccupancyMap:
    """Read a ROS map_server YAML (+ its image). Raises ValueError with the reason."""
    path = Path(path)
    try:
        meta = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read map yaml {path}: {exc}") from exc
    if not isinstance(meta, dict) or "image" not in meta or "resolution" not in meta:
        raise ValueError(f"map yaml {path} needs 'image' and 'resolution'")
    image_path = (path.parent / str(meta["image"])).resolve()
    raw = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
    if raw is None:
        raise ValueError(f"map image {image_path} does not exist or is not an image")
    resolution = float(meta["resolution"])
    origin = meta.get("origin", [0.0, 0.0, 0.0])
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"map yaml {path}: resolution must be a positive number")
    if int(meta.get("negate", 0)):
        raw = 255 - raw
    free_thresh = float(meta.get("free_thresh", 0.196))
    occ_thresh = float(meta.get("occupied_thresh", 0.65))
    p_occ = (255.0 - raw.astype(np.float32)) / 255.0
    image = np.full(raw.shape, UNKNOWN_PX, np.uint8)
    image[p_occ > occ_thresh] = OCCUPIED_PX
    image[p_occ < free_thresh] = FREE_PX
    spec = GridSpec(resolution, float(origin[0]), float(origin[1]), raw.shape[1], raw.shape[0])
    return OccupancyMap(image, spec, path.stem)


def save_map_yaml(occ: OccupancyMap, path: str | Path) -> Path:
    """Write ``<path>.yaml`` + ``<path>.png`` as map_saver does; returns the yaml path."""
    path = Path(path).with_suffix(".yaml")
    path.parent.mkdir(parents=True, exist_ok=True)
    png = path.with_suffix(".png")
    cv2.imwrite(str(png), occ.image)
    meta = {
        "image": png.name,
        "resolution": occ.spec.resolution_m,
        "origin": [occ.spec.origin_x_m, occ.spec.origin_y_m, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }
    path.write_text(yaml.safe_dump(meta, sort_keys=False))
    return path


def polygon_mask(spec: GridSpec, vertices: npt.ArrayLike) -> np.ndarray:
    """bool (H, W): the cells whose centres fall inside the map-frame polygon ``vertices`` (N, 2)."""
    poly = np.asarray(vertices, dtype=float)
    if poly.ndim != 2 or poly.shape[0] < 3 or poly.shape[1] != 2 or not np.isfinite(poly).all():
        raise ValueError(f"a polygon needs >= 3 finite (x, y) vertices, got {poly.tolist()}")
    mask = np.zeros((spec.height, spec.width), np.uint8)
    rows, cols = spec.world_to_cell(poly[:, 0], poly[:, 1])
    cv2.fillPoly(mask, [np.round(np.stack([cols, rows], axis=1)).astype(np.int32)], 1)
    return mask > 0


def encode_png(mask_or_image: np.ndarray) -> bytes:
    """Lossless PNG bytes of a uint8 image or a bool mask (True → 255)."""
    img = mask_or_image.astype(np.uint8) * 255 if mask_or_image.dtype == bool else mask_or_image
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()


class PngError(ValueError):
    """Bytes that are not a decodable PNG image (a bad input, never a crash)."""


def decode_png(data: bytes) -> np.ndarray:
    """uint8 (H, W) image from PNG bytes; PngError if they are not a decodable PNG.

    Only PNG is read (OpenCV would take any format it knows), and OpenCV's own errors (empty or
    oversized input) become PngError, so every caller handles bad input with ``except ValueError``;
    OpenCV's own log lines about a broken image are silenced, the caller logs the error once.
    """
    if not data.startswith(PNG_SIGNATURE):
        raise PngError(f"not a PNG image ({len(data)} bytes, starting {bytes(data[:8])!r})")
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    except cv2.error as exc:
        raise PngError(f"undecodable PNG: {str(exc).strip().splitlines()[-1]}") from None
    finally:
        cv2.utils.logging.setLogLevel(level)
    if img is None or img.ndim != 2 or img.size == 0:
        raise PngError(f"undecodable PNG ({len(data)} bytes)")
    return img
