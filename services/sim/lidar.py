"""An Ouster-OS0-like spinning lidar made of pybullet rays.

Channels are spread evenly over the vertical field of view (−45° … +45° for an OS0), columns over
360°. Each revolution is cast at once with ``rayTestBatch`` in batches of at most ``MAX_BATCH``
rays (pybullet refuses more than 16,383 per call). Returned points are in the sensor frame
(x forward, y left, z up); rays that hit nothing within range are left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

MAX_BATCH = 8192


@dataclass(frozen=True)
class LidarModel:
    channels: int = 16
    columns: int = 512
    vertical_fov_rad: tuple[float, float] = (-math.pi / 4, math.pi / 4)
    max_range_m: float = 35.0
    min_range_m: float = 0.05
    noise_m: float = 0.015

    def directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit ray directions (channels·columns, 3) in the sensor frame, and each ray's ring."""
        elev = np.linspace(self.vertical_fov_rad[0], self.vertical_fov_rad[1], self.channels)
        azim = np.linspace(-math.pi, math.pi, self.columns, endpoint=False)
        el, az = np.meshgrid(elev, azim, indexing="ij")
        dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
        ring = np.repeat(np.arange(self.channels, dtype=np.uint16), self.columns)
        return dirs.reshape(-1, 3), ring


class Lidar:
    def __init__(self, model: LidarModel, client: int, rng: np.random.Generator) -> None:
        self.model = model
        self.client = client
        self.rng = rng
        self.dirs, self.ring = model.directions()

    def scan(self, sensor_xyz: np.ndarray, sensor_yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Cast one revolution from a world-frame sensor pose; (N, 3) float32 points, (N,) rings."""
        c, s = math.cos(sensor_yaw), math.sin(sensor_yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        world_dirs = self.dirs @ rot.T
        starts = sensor_xyz + world_dirs * self.model.min_range_m
        ends = sensor_xyz + world_dirs * self.model.max_range_m
        fractions = np.empty(len(self.dirs))
        for lo in range(0, len(self.dirs), MAX_BATCH):
            hits = pb.rayTestBatch(starts[lo:lo + MAX_BATCH], ends[lo:lo + MAX_BATCH],
                                   numThreads=1, physicsClientId=self.client)
            fractions[lo:lo + len(hits)] = [h[2] if h[0] >= 0 else 2.0 for h in hits]
        hit = fractions <= 1.0
        span = self.model.max_range_m - self.model.min_range_m
        ranges = self.model.min_range_m + fractions[hit] * span
        ranges = ranges + self.rng.normal(0.0, self.model.noise_m, ranges.shape)
        points = self.dirs[hit] * ranges[:, None]
        return points.astype(np.float32), self.ring[hit]
