"""Move a waypoint out of the band along walls where the rectangle cannot turn on the spot.

A forward-only base (the thesis' RL planner) leaves a pose only by driving ahead or turning on
the spot; a coverage waypoint 0.57 m from two walls is inside the circle its 0.58 m
circumscribed radius sweeps, so once there it can neither turn nor back out. The forward-only
planner therefore aims at the nearest point from which the turn is free: each of a few
iterations pushes the point away from the obstacle points closer than ``required_m`` (the
circumscribed radius plus a margin and an allowance for range noise), by the largest deficit,
along the mean direction away from them; the total shift is capped (a waypoint deep in a
narrow passage stays where it is). Our own construction; no source.

Points and the waypoint are in the robot base frame; obstacles are float32 (M, 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.local_planner.footprint import Footprint


@dataclass(frozen=True)
class TurnRoomConfig:
    """Parameters of the shift; the defaults are the only defaults."""

    footprint: Footprint = Footprint()
    margin_m: float = 0.01
    noise_allowance_m: float = 0.03  # lidar range noise (1.5 cm σ) seen through the voxel filter
    max_shift_m: float = 0.15
    iterations: int = 4

    @property
    def required_m(self) -> float:
        return self.footprint.circumscribed_radius_m + self.margin_m + self.noise_allowance_m


def with_turn_room(
    x_m: float, y_m: float, points: np.ndarray, *, cfg: TurnRoomConfig
) -> tuple[float, float]:
    """The point nearest (x, y) (within ``max_shift_m``) whose distance to every obstacle point
    is at least ``required_m``, or the best found; (x, y) itself when it already is."""
    cloud = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    start = np.array([x_m, y_m])
    point = start.copy()
    for _ in range(cfg.iterations):
        away = point[None, :] - cloud
        distance = np.hypot(away[:, 0], away[:, 1])
        close = distance < cfg.required_m
        if not close.any():
            break
        direction = (away[close] / np.maximum(distance[close], 1e-6)[:, None]).mean(axis=0)
        norm = math.hypot(direction[0], direction[1])
        if norm < 1e-6:
            break  # boxed in symmetrically: no direction helps
        deficit_m = float((cfg.required_m - distance[close]).max())
        point = point + direction / norm * deficit_m
        shift = point - start
        if math.hypot(shift[0], shift[1]) > cfg.max_shift_m:
            point = start + shift / math.hypot(shift[0], shift[1]) * cfg.max_shift_m
            break
    return float(point[0]), float(point[1])
