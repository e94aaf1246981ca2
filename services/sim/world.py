"""Worlds: the documented YAML description (see worlds/indoor_square.yaml for every field) and the
``from_map`` worlds extruded from a map_server YAML + image.

Every obstacle is a vertical prism standing on (or floating above) the ground: a yaw-rotated box
or an upright cylinder, between ``z_m`` and ``z_m + height``. The physics, both lidar casters and
the map rasteriser (services/sim/maps.py) read the same description. Pure: no pybullet, no bus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import yaml

from common.grid import FREE_PX, OCCUPIED_PX, UNKNOWN_PX, GridSpec, OccupancyMap, load_map_yaml

WORLDS_DIR = Path(__file__).parent / "worlds"
SHAPES = ("box", "cylinder")


class WorldError(ValueError):
    """A world that cannot be found or does not validate."""


@dataclass(frozen=True)
class Obstacle:
    shape: str  # box | cylinder
    x_m: float
    y_m: float
    yaw_rad: float = 0.0
    size_m: tuple[float, ...] = (0.6, 0.6, 0.6)  # box: sx, sy, sz; cylinder: radius, height
    mapped: bool = True
    z_m: float = 0.0  # elevation of the prism's bottom face above the ground

    @property
    def height_m(self) -> float:
        return self.size_m[2] if self.shape == "box" else self.size_m[1]

    @property
    def z_top_m(self) -> float:
        return self.z_m + self.height_m

    @property
    def bound_radius_m(self) -> float:
        """Radius of the smallest circle around (x, y) that holds the footprint."""
        if self.shape == "cylinder":
            return self.size_m[0]
        return math.hypot(self.size_m[0], self.size_m[1]) / 2

    def shown_in_map(self, scan_height_m: float) -> bool:
        """Whether the a-priori map shows it: mapped, and crossing the mapping lidar's plane."""
        return self.mapped and self.z_m <= scan_height_m <= self.z_top_m

    def contains_xy(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """bool mask: which map-frame points lie inside the ground footprint."""
        dx, dy = np.asarray(x_m) - self.x_m, np.asarray(y_m) - self.y_m
        if self.shape == "cylinder":
            return dx * dx + dy * dy <= self.size_m[0] ** 2
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        local_x, local_y = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(local_x) <= self.size_m[0] / 2) & (np.abs(local_y) <= self.size_m[1] / 2)


@dataclass(frozen=True)
class World:
    name: str
    resolution_m: float
    bounds_m: tuple[float, float, float, float]
    start: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    region: tuple[tuple[float, float], ...] = field(default_factory=tuple)
    map_scan_height_m: float = 0.55  # height of the 2D lidar that made the a-priori map
    source_map: OccupancyMap | None = None  # from_map worlds: the map the walls came from
    max_speed_mps: float = 1.0  # the place's speed limit (missions may set a lower one)

    @property
    def spec(self) -> GridSpec:
        xmin, ymin, xmax, ymax = self.bounds_m
        w = int(round((xmax - xmin) / self.resolution_m))
        h = int(round((ymax - ymin) / self.resolution_m))
        return GridSpec(self.resolution_m, xmin, ymin, w, h)


BASE_MAX_SPEED_MPS = 2.0  # the Panther's rated top speed


def load_world(name_or_path: str) -> World:
    """A world by name (``worlds/<name>.yaml``), by world-file path, or a map_server YAML path
    (extruded as a ``from_map`` world). WorldError says what is wrong."""
    path = Path(name_or_path)
    if not path.suffix:
        path = WORLDS_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(known_worlds()) or f"none, {WORLDS_DIR} holds no world files: is covnav " \
            "installed without its package data?"
        raise WorldError(f"unknown world {name_or_path!r} (known: {known}; or give a .yaml path)")
    try:
        raw = yaml.safe_load(path.read_text())
        if not isinstance(raw, dict):
            raise ValueError("a world file must be a YAML mapping")
        if "image" in raw:  # a bare map_server YAML
            raw = {"name": path.stem, "from_map": {"map": str(path)}}
        if "from_map" in raw:
            return _from_map(raw, path)
        return _parse(raw, path.stem)
    except (yaml.YAMLError, KeyError, TypeError, ValueError, IndexError) as exc:
        raise WorldError(f"world file {path}: {exc}") from exc


def known_worlds() -> list[str]:
    """The names of the bundled worlds (``worlds/*.yaml``), sorted."""
    return sorted(p.stem for p in WORLDS_DIR.glob("*.yaml"))


def _parse(raw: dict, default_name: str) -> World:
    obstacles = tuple(parse_obstacle(o) for o in raw.get("obstacles", []))
    bounds = tuple(float(v) for v in raw["bounds"])
    start = tuple(float(v) for v in raw["start"])
    resolution = float(raw.get("resolution", 0.05))
    scan_z = float(raw.get("map_scan_height", 0.55))
    if len(bounds) != 4 or len(start) != 3:
        raise ValueError("bounds needs 4 numbers and start 3")
    _require_finite("world", [*bounds, *start, resolution, scan_z])
    if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        raise ValueError("bounds must be [xmin, ymin, xmax, ymax] with max > min")
    if resolution <= 0:
        raise ValueError("resolution must be positive")
    if not (bounds[0] < start[0] < bounds[2] and bounds[1] < start[1] < bounds[3]):
        raise ValueError(f"start {start[:2]} is outside the bounds {bounds}")
    region = tuple((float(p[0]), float(p[1])) for p in raw.get("region", []))
    return World(str(raw.get("name", default_name)), resolution, bounds,  # type: ignore[arg-type]
                 start, obstacles, region, scan_z,  # type: ignore[arg-type]
                 max_speed_mps=_speed_limit(raw))


def parse_obstacle(o: dict) -> Obstacle:
    shape = o["shape"]
    if shape == "box":
        size = tuple(float(v) for v in o["size"])
        if len(size) != 3:
            raise ValueError(f"a box needs size: [sx, sy, sz], got {o}")
    elif shape == "cylinder":
        size = (float(o["radius"]), float(o["height"]))
    else:
        raise ValueError(f"unknown obstacle shape {shape!r} (box | cylinder)")
    if not all(math.isfinite(v) and v > 0 for v in size):
        raise ValueError(f"obstacle sizes must be positive: {o}")
    values = [float(o["x"]), float(o["y"]), float(o.get("yaw", 0.0)), float(o.get("z", 0.0))]
    _require_finite(f"obstacle {o}", values)
    return Obstacle(shape, values[0], values[1], values[2], size, bool(o.get("mapped", True)),
                    values[3])


def _require_finite(where: str, values: list[float]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{where}: every number must be finite")


def _from_map(raw: dict, world_path: Path) -> World:
    """Extrude the occupied cells of a map_server map into wall boxes of ``wall_height``."""
    spec_raw = raw["from_map"]
    map_path = Path(str(spec_raw["map"]))
    if not map_path.is_absolute():
        map_path = world_path.parent / map_path
    source = load_map_yaml(map_path) if map_path.suffix in (".yaml", ".yml") else \
        _load_image_map(map_path, float(spec_raw.get("resolution", 0.05)),
                        tuple(float(v) for v in spec_raw.get("origin", (0.0, 0.0))[:2]))
    wall_h = float(spec_raw.get("wall_height", 1.2))
    if not (math.isfinite(wall_h) and wall_h > 0):
        raise ValueError("from_map.wall_height must be positive")
    spec = source.spec
    walls = tuple(_cell_box(spec, r0, c0, r1, c1, wall_h)
                  for r0, c0, r1, c1 in occupied_rectangles(source.occupied))
    if not walls:
        raise ValueError(f"map {map_path} has no occupied cells to extrude")
    bounds = (spec.origin_x_m, spec.origin_y_m, spec.origin_x_m + spec.width * spec.resolution_m,
              spec.origin_y_m + spec.height * spec.resolution_m)
    start = raw.get("start") or spec_raw.get("start") or _deepest_free_pose(source)
    base = World(str(raw.get("name", map_path.stem)), spec.resolution_m, bounds,
                 tuple(float(v) for v in start), walls, source_map=source)  # type: ignore[arg-type]
    extra = tuple(parse_obstacle(o) for o in raw.get("obstacles", []))
    return replace(base, obstacles=walls + extra, max_speed_mps=_speed_limit(raw))


def _speed_limit(raw: dict) -> float:
    """The world's ``max_speed`` [m/s]: 1.0 unless given, at most the base's 2.0."""
    speed = float(raw.get("max_speed", 1.0))
    if not (math.isfinite(speed) and 0.0 < speed <= BASE_MAX_SPEED_MPS):
        raise ValueError(f"max_speed must be in (0, {BASE_MAX_SPEED_MPS}] m/s, got {speed}")
    return speed


def _load_image_map(path: Path, resolution_m: float, origin_m: tuple[float, ...]) -> OccupancyMap:
    """A bare map image read with the map_server / ipa thresholds: > 250 free, < 50 occupied."""
    raw = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if raw is None:
        raise ValueError(f"map image {path} does not exist or is not an image")
    _require_finite("from_map", [resolution_m, *origin_m])
    if resolution_m <= 0 or len(origin_m) != 2:
        raise ValueError("from_map needs a positive resolution and origin: [x, y]")
    image = np.full(raw.shape, UNKNOWN_PX, np.uint8)
    image[raw > 250] = FREE_PX
    image[raw < 50] = OCCUPIED_PX
    spec = GridSpec(resolution_m, origin_m[0], origin_m[1], raw.shape[1], raw.shape[0])
    return OccupancyMap(image, spec, path.stem)


def occupied_rectangles(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover a bool (H, W) mask exactly with axis-aligned cell rectangles (r0, c0, r1, c1),
    inclusive: row runs, merged downwards while the next row has the identical run."""
    open_runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> first row
    rects: list[tuple[int, int, int, int]] = []
    for row in range(occupied.shape[0] + 1):
        runs = set(_row_runs(occupied[row])) if row < occupied.shape[0] else set()
        for run in [r for r in open_runs if r not in runs]:
            rects.append((open_runs.pop(run), run[0], row - 1, run[1]))
        for run in runs:
            open_runs.setdefault(run, row)
    return sorted(rects)


def _row_runs(row: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], row, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _cell_box(spec: GridSpec, r0: int, c0: int, r1: int, c1: int, height_m: float) -> Obstacle:
    x0, y1 = spec.cell_to_world(r0 - 0.5, c0 - 0.5)  # top-left corner of the rectangle
    x1, y0 = spec.cell_to_world(r1 + 0.5, c1 + 0.5)  # bottom-right corner
    return Obstacle("box", float(x0 + x1) / 2, float(y0 + y1) / 2, 0.0,
                    (float(x1 - x0), float(y1 - y0), height_m))


def _deepest_free_pose(source: OccupancyMap) -> tuple[float, float, float]:
    """The free cell farthest from any non-free cell: a start pose with the most room."""
    free = source.free.astype(np.uint8)
    dist = cv2.distanceTransform(free, cv2.DIST_L2, 5)
    row, col = np.unravel_index(int(np.argmax(dist)), dist.shape)
    x, y = source.spec.cell_to_world(float(row), float(col))
    return float(x), float(y), 0.0
