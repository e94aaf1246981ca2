"""An Ouster-OS0-like spinning lidar: channels over −45° … +45°, columns over 360°, Gaussian range
noise, points in the sensor frame (x forward, y left, z up); rays without a return are left out.

Two casters give the same range image (tests/sim/test_lidar.py: < 0.1 mm median on boxes):
- ``analytic`` (services/sim/raycast.py): exact ray–prism intersection in numpy, for worlds of
  boxes and upright cylinders on flat ground — about 10–50× cheaper per ray than pybullet for
  tens of prisms (docs/results_sim.md); for hundreds of prisms pybullet's mesh BVH wins;
- ``pybullet``: ``rayTestBatch`` against the physics world, in batches of ``MAX_BATCH`` numpy rays
  (pybullet silently returns nothing for 16,384 rays and refuses more).
The robot's own body and mount are rigid in the sensor frame, so the rays that hit them are found
once at start (with pybullet, against the real collision shapes) and their ranges reused: those
rays are never cast again. That is the self-view perception has to filter (thesis Fig. 5.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from services.sim.raycast import PrismScene, cast_prisms

MAX_BATCH = 8192
BACKENDS = ("analytic", "pybullet")
SELF_REACH_M = 1.5  # the robot's own shapes are all within this of the sensor


@dataclass(frozen=True)
class LidarModel:
    channels: int = 32
    columns: int = 512
    vertical_fov_rad: tuple[float, float] = (-math.pi / 4, math.pi / 4)
    max_range_m: float = 35.0
    min_range_m: float = 0.05
    noise_m: float = 0.015

    @property
    def elevations_rad(self) -> np.ndarray:
        return np.linspace(self.vertical_fov_rad[0], self.vertical_fov_rad[1], self.channels)

    @property
    def azimuths_rad(self) -> np.ndarray:
        return np.linspace(-math.pi, math.pi, self.columns, endpoint=False)

    def directions(self) -> np.ndarray:
        """(C, W, 3) unit ray directions in the sensor frame."""
        el, az = np.meshgrid(self.elevations_rad, self.azimuths_rad, indexing="ij")
        return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


@dataclass(frozen=True)
class RayMasks:
    """pybullet collision-filter groups: which bodies the world rays may hit."""

    world: int = 1  # obstacles
    ground: int = 2
    robot: int = 4


class Lidar:
    """Casts revolutions for one robot; ``scene`` mirrors the physics obstacles (analytic)."""

    def __init__(self, model: LidarModel, *, client: int, sensor_pose: tuple[np.ndarray, float],
                 scene: PrismScene, rng: np.random.Generator, backend: str = "analytic",
                 masks: RayMasks = RayMasks()) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown lidar backend {backend!r} ({' | '.join(BACKENDS)})")
        self.model = model
        self.client = client
        self.scene = scene
        self.rng = rng
        self.backend = backend
        self.masks = masks
        self.dirs = model.directions()
        self.ring = np.repeat(np.arange(model.channels, dtype=np.uint16), model.columns)
        self.self_ranges = self._self_view(*sensor_pose)
        self.world_rays = ~np.isfinite(self.self_ranges)

    def scan(self, sensor_xyz_m: np.ndarray,
             sensor_yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """One revolution from a level, map-frame sensor pose: (N, 3) float32 points, (N,) rings."""
        ranges = self.ranges(sensor_xyz_m, sensor_yaw_rad).reshape(-1)
        hit = np.isfinite(ranges)
        noisy = ranges[hit] + self.rng.normal(0.0, self.model.noise_m, int(hit.sum()))
        points = self.dirs.reshape(-1, 3)[hit] * noisy[:, None]
        return points.astype(np.float32), self.ring[hit]

    def ranges(self, sensor_xyz_m: np.ndarray, sensor_yaw_rad: float) -> np.ndarray:
        """(C, W) noise-free ranges [m], inf = no return."""
        if self.backend == "analytic":
            world = cast_prisms(self.scene, sensor_xyz_m, sensor_yaw_rad,
                                elevations_rad=self.model.elevations_rad,
                                azimuths_rad=self.model.azimuths_rad,
                                min_range_m=self.model.min_range_m,
                                max_range_m=self.model.max_range_m)
        else:
            world = self._cast_pybullet(sensor_xyz_m, sensor_yaw_rad)
        return np.where(self.world_rays, world, self.self_ranges)

    def _cast_pybullet(self, sensor_xyz_m: np.ndarray, sensor_yaw_rad: float) -> np.ndarray:
        mask = self.masks.world | self.masks.ground
        out = np.full(self.self_ranges.shape, np.inf)
        out[self.world_rays] = self.cast_rays(self.dirs[self.world_rays], sensor_xyz_m, sensor_yaw_rad,
                                          mask, reach_m=self.model.max_range_m)
        return out

    def _self_view(self, sensor_xyz_m: np.ndarray, sensor_yaw_rad: float) -> np.ndarray:
        """(C, W) ranges of the rays that hit the robot itself, cast once from the sensor's
        current map-frame pose against the robot's collision shapes only."""
        ranges = self.cast_rays(self.dirs.reshape(-1, 3), sensor_xyz_m, sensor_yaw_rad,
                            self.masks.robot, reach_m=min(SELF_REACH_M, self.model.max_range_m))
        return ranges.reshape(self.dirs.shape[:2])

    def cast_rays(self, dirs_sensor: np.ndarray, sensor_xyz_m: np.ndarray, yaw_rad: float,
              mask: int, *, reach_m: float) -> np.ndarray:
        """Ranges of (N, 3) sensor-frame rays through pybullet, inf = no return within range."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        world_dirs = dirs_sensor @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
        lo, hi = self.model.min_range_m, reach_m
        starts = sensor_xyz_m + world_dirs * lo
        ends = sensor_xyz_m + world_dirs * hi
        fractions = np.full(len(world_dirs), np.inf)
        for a in range(0, len(world_dirs), MAX_BATCH):
            hits = pb.rayTestBatch(starts[a:a + MAX_BATCH], ends[a:a + MAX_BATCH], numThreads=1,
                                   collisionFilterMask=mask, physicsClientId=self.client)
            fractions[a:a + len(hits)] = [h[2] if h[0] >= 0 else np.inf for h in hits]
        return lo + fractions * (hi - lo)
