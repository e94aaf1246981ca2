"""Map loaders for the coverage-planner benchmark and CLI: every format becomes a bool free mask.

Formats (chosen by file suffix):
- ``.yaml``: a ROS map_server YAML + its image, read by ``common.grid.load_map_yaml``; free = the
  cells map_server calls free (image value 254 after its thresholds).
- ``.png`` / ``.pgm``: a plain 8-bit image at a given resolution, origin (0, 0). Read as grayscale
  (an alpha channel is dropped, as ipa's ``imread(..., 0)`` does); pixels > 250 are free, like ipa.
- ``.jpg`` / ``.jpeg``: lossy, so ringing puts free pixels near walls at 200–250 and wall pixels at
  10–60. Grayscale > 127 (the midpoint, the least biased cut for black-on-white plans) is free. The
  HouseExpo JPEGs sit on a white canvas that is not floor, so free regions touching the image border
  are dropped for JPEGs (8-connected flood from the border).
- ``.json``: a HouseExpo plan (``verts`` = one outer polygon in metres; the free space is the filled
  polygon), rasterised at ``resolution_m`` (default 0.015 m/px). Convention: a vertex goes to cell
  ``rint((v − v_min) / res)``, so the polygon spans ``ceil(extent / res) + 1`` cells per axis (the
  convention of ``houseexpo/index.csv``); a 1-cell wall border is added on every side; rows
  are flipped so that +y is up (image row 0 = top, as ``common.grid``); the map frame keeps
  HouseExpo's metres (a vertex lands on the centre of its cell). ``cv2.fillPoly`` fills the
  polygon including its boundary cells.

``fits_max_px`` is the thesis' size filter (≤ 700 × 700 px): for a HouseExpo JSON it uses the
unpadded polygon raster ``ceil(extent / res) + 1``, so it agrees with ``index.csv``; for images the
image size.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from common.grid import GridSpec, load_map_yaml

MAP_SUFFIXES = (".yaml", ".yml", ".png", ".pgm", ".jpg", ".jpeg", ".json")
IMAGE_FREE_ABOVE = 250  # ipa: pixels > 250 are free
JPEG_FREE_ABOVE = 127
HOUSEEXPO_BORDER_PX = 1


class MapLoadError(ValueError):
    """The file is missing, unreadable, or not a map this module understands."""


@dataclass(frozen=True)
class MapGrid:
    """A loaded map: bool free mask (H, W), image convention, and its geometry in the map frame."""

    name: str
    free: np.ndarray
    spec: GridSpec
    source: Path

    @property
    def resolution_m(self) -> float:
        return self.spec.resolution_m

    @property
    def free_area_m2(self) -> float:
        return float(np.count_nonzero(self.free)) * self.spec.cell_area_m2


def load_map(path: str | Path, *, resolution_m: float = 0.015) -> MapGrid:
    """Load any supported map; ``resolution_m`` applies to plain images and HouseExpo JSON."""
    path = Path(path)
    if not path.is_file():
        raise MapLoadError(f"map file {path} does not exist")
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise MapLoadError(f"resolution must be a positive number, got {resolution_m}")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return _load_ros_yaml(path)
    if suffix in (".png", ".pgm"):
        return _load_image(path, resolution_m=resolution_m, is_lossy=False)
    if suffix in (".jpg", ".jpeg"):
        return _load_image(path, resolution_m=resolution_m, is_lossy=True)
    if suffix == ".json":
        return rasterise_houseexpo(read_houseexpo_verts(path), resolution_m=resolution_m,
                                   name=path.stem, source=path)
    raise MapLoadError(f"unsupported map format {path.suffix!r} ({path})")


def find_map_files(paths: list[str | Path]) -> list[Path]:
    """Files as given, and every map file (sorted) inside given folders; duplicates dropped."""
    found: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found.extend(sorted(p for p in path.iterdir()
                                if p.is_file() and p.suffix.lower() in MAP_SUFFIXES))
        elif path.is_file():
            found.append(path)
        else:
            raise MapLoadError(f"map path {path} does not exist")
    unique: dict[Path, Path] = {}
    for path in found:
        unique.setdefault(path.resolve(), path)
    return list(unique.values())


def fits_max_px(path: str | Path, *, max_px: int, resolution_m: float = 0.015) -> bool:
    """The thesis' size filter: both raster sides ≤ ``max_px`` (see the module docstring)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        height_px, width_px = houseexpo_raster_shape(read_houseexpo_verts(path),
                                                     resolution_m=resolution_m)
    else:
        free = load_map(path, resolution_m=resolution_m).free
        height_px, width_px = free.shape
    return max(height_px, width_px) <= max_px


def read_houseexpo_verts(path: Path) -> np.ndarray:
    """The (N, 2) polygon of a HouseExpo JSON, in metres."""
    try:
        doc = json.loads(path.read_text())
        verts_m = np.asarray(doc["verts"], dtype=float)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MapLoadError(f"{path} is not a HouseExpo JSON with 'verts': {exc}") from exc
    if verts_m.ndim != 2 or verts_m.shape[1] != 2 or len(verts_m) < 3:
        raise MapLoadError(f"{path}: 'verts' must be a list of at least 3 [x, y] pairs")
    if not np.all(np.isfinite(verts_m)):
        raise MapLoadError(f"{path}: 'verts' holds a non-finite number")
    return verts_m


def houseexpo_raster_shape(verts_m: np.ndarray, *, resolution_m: float) -> tuple[int, int]:
    """(H, W) of the unpadded polygon raster: ``ceil(extent / res) + 1`` per axis."""
    extent_m = verts_m.max(axis=0) - verts_m.min(axis=0)
    # Round first so that 10.47 m / 0.015 is not pushed over an integer by float noise.
    cells = np.ceil(np.round(extent_m / resolution_m, 6)).astype(int) + 1
    return int(cells[1]), int(cells[0])


def rasterise_houseexpo(verts_m: np.ndarray, *, resolution_m: float, name: str = "houseexpo",
                        source: Path | None = None) -> MapGrid:
    """Fill the HouseExpo polygon into a grid with a 1-cell wall border (module docstring)."""
    border = HOUSEEXPO_BORDER_PX
    inner_h, inner_w = houseexpo_raster_shape(verts_m, resolution_m=resolution_m)
    height, width = inner_h + 2 * border, inner_w + 2 * border
    min_m = verts_m.min(axis=0)
    cells = np.rint((verts_m - min_m) / resolution_m).astype(np.int32)
    cols = cells[:, 0] + border
    rows = height - 1 - (cells[:, 1] + border)
    canvas = np.zeros((height, width), np.uint8)
    cv2.fillPoly(canvas, [np.stack([cols, rows], axis=1).reshape(-1, 1, 2)], 255)
    origin_x_m = float(min_m[0]) - (border + 0.5) * resolution_m
    origin_y_m = float(min_m[1]) - (border + 0.5) * resolution_m
    spec = GridSpec(resolution_m, origin_x_m, origin_y_m, width, height)
    return MapGrid(name, canvas > 0, spec, source or Path(f"{name}.json"))


def _load_ros_yaml(path: Path) -> MapGrid:
    try:
        occ = load_map_yaml(path)
    except ValueError as exc:
        raise MapLoadError(str(exc)) from exc
    return MapGrid(path.stem, occ.free, occ.spec, path)


def _load_image(path: Path, *, resolution_m: float, is_lossy: bool) -> MapGrid:
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if gray is None or gray.size == 0:
        raise MapLoadError(f"{path} is not a readable image")
    if is_lossy:
        free = _drop_border_regions(gray > JPEG_FREE_ABOVE)
    else:
        free = gray > IMAGE_FREE_ABOVE
    spec = GridSpec(resolution_m, 0.0, 0.0, gray.shape[1], gray.shape[0])
    return MapGrid(path.stem, free, spec, path)


def _drop_border_regions(free: np.ndarray) -> np.ndarray:
    """Free mask without the 8-connected free regions that touch the image border."""
    n_labels, found = cv2.connectedComponents(free.astype(np.uint8), connectivity=8)
    labels = np.asarray(found, dtype=np.int32)
    border_labels = np.unique(np.concatenate(
        [labels[0, :], labels[-1, :], labels[:, 0], labels[:, -1]]))
    keep = np.ones(n_labels, bool)
    keep[border_labels] = False
    keep[0] = False
    return keep[labels]
