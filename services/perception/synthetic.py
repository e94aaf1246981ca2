"""Synthetic OS0-like lidar revolutions for tests and benchmarks (no simulator needed).

Rays are cast analytically (slab method, Kay & Kajiya 1986) against axis-aligned boxes in the
BASE frame: a room's walls and ceiling, a table top without legs, a pillar, the robot's own body
and sensor mount, plus the ground plane z = 0. The sensor model is an Ouster OS0: rings evenly
spread over ±45° elevation, columns evenly over 360° azimuth. Rays that hit nothing within
``max_range_m`` give NaN points (no return).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.perception.filters import SensorMount


@dataclass(frozen=True)
class Box3D:
    min_m: tuple[float, float, float]
    max_m: tuple[float, float, float]


def robot_boxes(*, mount: SensorMount) -> tuple[Box3D, ...]:
    """The robot body (0.80 × 0.84 × 0.35 under the sensor) and a thin mount column."""
    body = Box3D((-0.40, -0.42, 0.05), (0.40, 0.42, 0.40))
    column = Box3D(
        (mount.x_m - 0.05, mount.y_m - 0.05, 0.40), (mount.x_m + 0.05, mount.y_m + 0.05, 0.50)
    )
    return body, column


@dataclass(frozen=True)
class Scene:
    """A room around the robot (base frame, robot at the origin) and its furniture."""

    half_x_m: float = 4.0
    half_y_m: float = 3.0
    height_m: float = 2.5
    furniture: tuple[Box3D, ...] = field(
        default_factory=lambda: (
            Box3D((1.5, -0.5, 0.72), (2.3, 0.5, 0.75)),  # table top only, seen by upper beams
            Box3D((-2.2, 1.4, 0.0), (-1.9, 1.7, 2.5)),  # pillar
        )
    )

    def boxes(self) -> tuple[Box3D, ...]:
        hx, hy, h, t = self.half_x_m, self.half_y_m, self.height_m, 0.2
        walls = (
            Box3D((hx, -hy - t, 0.0), (hx + t, hy + t, h)),
            Box3D((-hx - t, -hy - t, 0.0), (-hx, hy + t, h)),
            Box3D((-hx, hy, 0.0), (hx, hy + t, h)),
            Box3D((-hx, -hy - t, 0.0), (hx, -hy, h)),
            Box3D((-hx - t, -hy - t, h), (hx + t, hy + t, h + t)),  # ceiling
        )
        return walls + self.furniture


def os0_cloud(
    *,
    n_rings: int,
    n_columns: int,
    mount: SensorMount,
    rng: np.random.Generator,
    scene: Scene | None = None,
    with_robot: bool = True,
    with_ground: bool = True,
    range_noise_m: float = 0.01,
    spurious_fraction: float = 0.0,
    max_range_m: float = 50.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One revolution: float32 (R·C, 3) sensor-frame points (NaN = no return), uint16 rings."""
    dirs_sensor, rings = os0_ray_directions(n_rings=n_rings, n_columns=n_columns)
    c, s = np.cos(mount.yaw_rad), np.sin(mount.yaw_rad)
    dirs_base = dirs_sensor @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    origin = np.array([mount.x_m, mount.y_m, mount.z_m])
    boxes = (scene or Scene()).boxes() + (robot_boxes(mount=mount) if with_robot else ())
    t_m = cast_rays(origin, dirs_base, boxes=boxes, with_ground=with_ground)
    t_m = t_m + rng.normal(0.0, range_noise_m, t_m.shape)
    spurious = rng.random(t_m.shape) < spurious_fraction
    t_m[spurious] *= rng.uniform(0.2, 0.95, int(spurious.sum()))  # returns in mid-air
    t_m[~(t_m <= max_range_m)] = np.nan
    return (dirs_sensor * t_m[:, None]).astype(np.float32), rings


def os0_ray_directions(*, n_rings: int, n_columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit ray directions (R·C, 3), ring-major, and their ring indices."""
    elevation = np.deg2rad(np.linspace(-45.0, 45.0, n_rings))
    azimuth = 2.0 * np.pi * np.arange(n_columns) / n_columns
    el, az = np.meshgrid(elevation, azimuth, indexing="ij")
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    rings = np.repeat(np.arange(n_rings, dtype=np.uint16), n_columns)
    return dirs.reshape(-1, 3), rings


def cast_rays(
    origin_m: np.ndarray, dirs: np.ndarray, *, boxes: tuple[Box3D, ...], with_ground: bool
) -> np.ndarray:
    """Distance along each unit ray to the first box face or the ground; inf if none."""
    lo = np.array([b.min_m for b in boxes])[None, :, :]  # (1, M, 3)
    hi = np.array([b.max_m for b in boxes])[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs[:, None, :]  # (N, 1, 3)
        t1, t2 = (lo - origin_m) * inv, (hi - origin_m) * inv
    t_near = np.nan_to_num(np.minimum(t1, t2), nan=-np.inf).max(axis=2)
    t_far = np.nan_to_num(np.maximum(t1, t2), nan=np.inf).min(axis=2)
    hits = (t_near <= t_far) & (t_near > 0.0)
    t_m = np.where(hits, t_near, np.inf).min(axis=1)
    if with_ground:
        down = dirs[:, 2] < 0.0
        t_ground = np.full(dirs.shape[0], np.inf)
        t_ground[down] = -origin_m[2] / dirs[down, 2]
        t_m = np.minimum(t_m, t_ground)
    return t_m
