"""Worlds: a documented YAML description (see worlds/indoor_square.yaml), and the a-priori map
(occupancy PNG + YAML, map_server conventions) and area-of-interest mask derived from it.

Pure: no pybullet, no bus. The physics module builds bodies from the same description.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from common.grid import FREE_PX, OCCUPIED_PX, UNKNOWN_PX, GridSpec, OccupancyMap

WORLDS_DIR = Path(__file__).parent / "worlds"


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

    def outline(self) -> np.ndarray:
        """(K, 2) map-frame polygon of the obstacle's ground footprint."""
        if self.shape == "cylinder":
            angles = np.linspace(0, 2 * math.pi, 32, endpoint=False)
            r = self.size_m[0]
            return np.stack([self.x_m + r * np.cos(angles), self.y_m + r * np.sin(angles)], 1)
        hx, hy = self.size_m[0] / 2, self.size_m[1] / 2
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        return local @ np.array([[c, s], [-s, c]]) + (self.x_m, self.y_m)


@dataclass(frozen=True)
class World:
    name: str
    resolution_m: float
    bounds_m: tuple[float, float, float, float]
    start: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    region: tuple[tuple[float, float], ...] = field(default_factory=tuple)

    @property
    def spec(self) -> GridSpec:
        xmin, ymin, xmax, ymax = self.bounds_m
        w = int(round((xmax - xmin) / self.resolution_m))
        h = int(round((ymax - ymin) / self.resolution_m))
        return GridSpec(self.resolution_m, xmin, ymin, w, h)


def load_world(name_or_path: str) -> World:
    """A world by name (``worlds/<name>.yaml``) or by path; WorldError says what is wrong."""
    path = Path(name_or_path)
    if not path.suffix:
        path = WORLDS_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in WORLDS_DIR.glob("*.yaml")))
        raise WorldError(f"unknown world {name_or_path!r} (known: {known}; or give a .yaml path)")
    try:
        raw = yaml.safe_load(path.read_text())
        return _parse(raw, path.stem)
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise WorldError(f"world file {path}: {exc}") from exc


def _parse(raw: dict, default_name: str) -> World:
    obstacles = tuple(_parse_obstacle(o) for o in raw.get("obstacles", []))
    bounds = tuple(float(v) for v in raw["bounds"])
    start = tuple(float(v) for v in raw["start"])
    values = [*bounds, *start, float(raw.get("resolution", 0.05))]
    if len(bounds) != 4 or len(start) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError("bounds needs 4 finite numbers and start 3")
    if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        raise ValueError("bounds must be [xmin, ymin, xmax, ymax] with max > min")
    region = tuple((float(p[0]), float(p[1])) for p in raw.get("region", []))
    world = World(str(raw.get("name", default_name)), float(raw.get("resolution", 0.05)),
                  bounds, start, obstacles, region)  # type: ignore[arg-type]
    if world.resolution_m <= 0:
        raise ValueError("resolution must be positive")
    return world


def _parse_obstacle(o: dict) -> Obstacle:
    shape = o["shape"]
    if shape == "box":
        size = tuple(float(v) for v in o["size"])
    elif shape == "cylinder":
        size = (float(o["radius"]), float(o["height"]))
    else:
        raise ValueError(f"unknown obstacle shape {shape!r} (box | cylinder)")
    if not all(math.isfinite(v) and v > 0 for v in size):
        raise ValueError(f"obstacle sizes must be positive: {o}")
    return Obstacle(shape, float(o["x"]), float(o["y"]), float(o.get("yaw", 0.0)), size,
                    bool(o.get("mapped", True)))


def build_map(world: World) -> OccupancyMap:
    """The a-priori map as a mapper would give it: mapped obstacles occupied, the free space the
    robot can reach from its start free, everything else unknown."""
    spec = world.spec
    occupied = np.zeros((spec.height, spec.width), np.uint8)
    for obstacle in world.obstacles:
        if obstacle.mapped:
            cv2.fillPoly(occupied, [_to_pixels(spec, obstacle.outline())], 1)
    n, labels = cv2.connectedComponents((occupied == 0).astype(np.uint8), connectivity=4)
    start_rc = spec.world_to_index(world.start[0], world.start[1])
    reachable = labels == labels[start_rc] if n > 1 else occupied == 0
    image = np.full(occupied.shape, UNKNOWN_PX, np.uint8)
    image[reachable] = FREE_PX
    image[occupied > 0] = OCCUPIED_PX
    return OccupancyMap(image, spec, world.name)


def build_region(world: World, occ: OccupancyMap) -> np.ndarray:
    """bool (H, W) area of interest (the polygon, or all free space when the world has none)."""
    if not world.region:
        return occ.free.copy()
    mask = np.zeros(occ.image.shape, np.uint8)
    cv2.fillPoly(mask, [_to_pixels(occ.spec, np.array(world.region))], 1)
    return mask > 0


def _to_pixels(spec: GridSpec, polygon_m: np.ndarray) -> np.ndarray:
    """Map-frame polygon → OpenCV (col, row) int32 vertices."""
    rows, cols = spec.world_to_cell(polygon_m[:, 0], polygon_m[:, 1])
    return np.round(np.stack([cols, rows], axis=1)).astype(np.int32)
