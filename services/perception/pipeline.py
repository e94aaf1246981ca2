"""Lidar cloud → planar scan + 2D obstacle cloud: the thesis' perception chain (§5.2.1, Fig. 5.6).

Stages, each switchable in ``PerceptionConfig``:
  0. move the points into the BASE frame and drop non-finite ones (no-return slots);
  1. box filter: the robot's own body and sensor mount, two boxes (``box_*``, ``upper_box_*``);
  2. z crop: the ground and whatever is too high to be an obstacle (heights in the base frame);
  3. radial crop to ``max_range_m`` (the thesis used 5 m), horizontal distance from the base;
  4. 3D → 2D scan: the closest surface per azimuth bin, de-noised (``scan.points_to_scan``);
  5. statistical outlier filter on the scan points (``outliers.statistical_inlier_mask``);
  6. 2D cloud from the surviving scan points, voxel-downsampled (``voxel.voxel_downsample``).

Two ranges: the 2D cloud (the local planner's obstacles) stops at ``max_range_m``; the published
scan (the localizer's input) reaches ``scan_max_range_m``, because outdoors the landmarks within
5 m are too few to localise on (outdoor_open: none at all from its start pose). The crop keeps
points up to the larger of the two; the outlier filter judges the points within ``max_range_m``
and those beyond it separately, so the cloud is exactly what a 5 m crop alone would give.
With ``scan_max_range_m <= max_range_m`` the scan is cropped at ``max_range_m`` as well.

Input: float32 (N, 3) points in the SENSOR frame. Output arrays are float32, in the BASE frame.
Bad input raises ``PerceptionInputError``; the caller drops the cloud and counts it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.config import option
from services.perception.filters import (
    SensorMount,
    finite_mask,
    outside_box_mask,
    radial_mask,
    sensor_to_base,
    z_band_mask,
)
from services.perception.outliers import statistical_inlier_mask
from services.perception.scan import points_to_scan
from services.perception.voxel import voxel_downsample


class PerceptionInputError(ValueError):
    """A cloud that cannot be processed (wrong dtype, shape)."""


@dataclass(frozen=True)
class PerceptionConfig:
    """Every perception parameter, with its default in this one place."""

    # The self-view (services/sim/lidar.py) spills past the body only below its top (0.35 m):
    # rays grazing its edges, 1.5 cm range noise, up to 4.4 cm out in a Table 5.5 run. Above it
    # only the mast and plate return, well inside the footprint. So the margin is kept low down
    # only: 5 cm at every height hid an obstacle that came that close (the planners keep 1-1.5 cm).
    use_box_filter: bool = option(True, "stage 1: drop the robot's own body and sensor mount")
    box_min_m: tuple[float, float, float] = option(
        (-0.45, -0.47, -0.10), "body box min corner, base frame [m] (0.80 x 0.84 body + margin)")
    box_max_m: tuple[float, float, float] = option(
        (0.45, 0.47, 0.45), "body box max corner, base frame [m] (0.35 m body top + margin)")
    upper_box_min_m: tuple[float, float, float] = option(
        (-0.405, -0.425, -0.10), "box above the body, min corner, base frame [m] (footprint + 5 mm)")
    upper_box_max_m: tuple[float, float, float] = option(
        (0.405, 0.425, 0.75), "box above the body, max corner, base frame [m] (up to above the "
        "sensor head)")
    use_z_crop: bool = option(True, "stage 2: drop the ground and what is too high to hit")
    z_min_m: float = option(0.10, "lowest obstacle height, base frame [m] (ground at z = 0)")
    z_max_m: float = option(1.00, "highest obstacle height [m] (the robot's height + margin)")
    use_radial_crop: bool = option(True, "stage 3: crop to a maximum horizontal range")
    max_range_m: float = option(5.0, "range of the local planner's 2D cloud [m] (thesis Fig. 5.4c)")
    scan_max_range_m: float = option(20.0, "range of the published scan, the localizer's input [m] "
                                     "(ours: outdoors there is too little within 5 m)")
    scan_angle_increment_rad: float = option(2.0 * math.pi / 720, "stage 4: scan bin width [rad]")
    scan_surface_window_m: float = option(0.06, "a bin's range is the mean of its returns within "
                                          "this of its closest [m]; 0 = the raw closest return, "
                                          "~2 sigma of range noise short of the surface (scan.py)")
    use_outlier_filter: bool = option(True, "stage 5: statistical outlier filter on the scan")
    outlier_k: int = option(8, "neighbours of each scan point in the outlier filter")
    outlier_std_mul: float = option(2.0, "outlier if its mean neighbour distance exceeds the mean "
                                    "by this many std-devs")
    use_voxel_filter: bool = option(True, "stage 6: voxel-downsample the 2D cloud")
    voxel_leaf_m: float = option(0.05, "voxel leaf size of the 2D cloud [m]")

    def __post_init__(self) -> None:
        if not self.z_min_m < self.z_max_m:
            raise ValueError("PerceptionConfig: z_min_m must be below z_max_m")
        for lows, highs in ((self.box_min_m, self.box_max_m),
                            (self.upper_box_min_m, self.upper_box_max_m)):
            if not all(lo < hi for lo, hi in zip(lows, highs, strict=True)):
                raise ValueError("PerceptionConfig: a box's min corner must be below its max "
                                 "corner on every axis")
        if not (self.max_range_m > 0 and self.voxel_leaf_m > 0 and self.outlier_k >= 1):
            raise ValueError("PerceptionConfig: max_range_m, voxel_leaf_m, outlier_k must be > 0")
        if not self.scan_max_range_m > 0:
            raise ValueError("PerceptionConfig: scan_max_range_m must be > 0")
        if not self.scan_surface_window_m >= 0:
            raise ValueError("PerceptionConfig: scan_surface_window_m must be >= 0")
        if not 0 < self.scan_angle_increment_rad <= math.pi:
            raise ValueError("PerceptionConfig: scan_angle_increment_rad must be in (0, π]")

    @property
    def scan_range_m(self) -> float:
        """Range of the published scan: the larger of the two crops."""
        return max(self.max_range_m, self.scan_max_range_m)

    @property
    def n_scan_bins(self) -> int:
        return max(1, round(2.0 * math.pi / self.scan_angle_increment_rad))


@dataclass(frozen=True)
class StageCounts:
    """Points left after each stage (scan stages count non-empty bins / cloud points)."""

    input: int
    finite: int
    after_box: int
    after_z: int
    after_range: int
    scan_bins: int
    after_outliers: int
    cloud: int


@dataclass(frozen=True)
class PerceptionResult:
    scan_ranges_m: np.ndarray  # float32 (B,), +inf = no return
    angle_min_rad: float  # ranges[i] is at angle_min + i · angle_increment (bin centres)
    angle_increment_rad: float
    range_max_m: float
    cloud2d_m: np.ndarray  # float32 (M, 2), base frame
    counts: StageCounts


def process(
    points_sensor: np.ndarray, *, sensor_in_base: SensorMount, cfg: PerceptionConfig
) -> PerceptionResult:
    """Run the whole chain on one lidar revolution."""
    _check_cloud(points_sensor)
    points_base = sensor_to_base(points_sensor, sensor_in_base=sensor_in_base)
    keep, crop_counts = _crop_mask(points_base, cfg=cfg)
    scan = points_to_scan(
        points_base[keep, :2], n_bins=cfg.n_scan_bins, surface_window_m=cfg.scan_surface_window_m,
        inner_range_m=cfg.max_range_m if cfg.use_radial_crop else np.inf,
    )  # fmt: skip
    hit = np.isfinite(scan.ranges_m)
    ranges = scan.ranges_m.copy()
    near = hit & (ranges <= cfg.max_range_m) if cfg.use_radial_crop else hit
    if cfg.use_outlier_filter:
        for group in (near, hit & ~near):
            inlier = statistical_inlier_mask(
                scan.winners_xy_m[group], k=cfg.outlier_k, std_mul=cfg.outlier_std_mul
            )
            ranges[np.flatnonzero(group)[~inlier]] = np.inf
    kept_xy = scan.winners_xy_m[np.isfinite(ranges) & near]
    cloud = voxel_downsample(kept_xy, leaf_m=cfg.voxel_leaf_m) if cfg.use_voxel_filter else kept_xy
    finite, after_box, after_z, after_range = crop_counts
    counts = StageCounts(
        input=points_sensor.shape[0], finite=finite, after_box=after_box, after_z=after_z,
        after_range=after_range, scan_bins=int(hit.sum()),
        after_outliers=int(np.isfinite(ranges).sum()), cloud=int(cloud.shape[0]),
    )  # fmt: skip
    return PerceptionResult(
        ranges, scan.angle_min_rad, scan.angle_increment_rad, cfg.scan_range_m, cloud, counts
    )


def _check_cloud(points_sensor: object) -> None:
    if not isinstance(points_sensor, np.ndarray):
        raise PerceptionInputError(f"cloud must be a numpy array, got {type(points_sensor)}")
    if points_sensor.dtype != np.float32:
        raise PerceptionInputError(f"cloud dtype must be float32, got {points_sensor.dtype}")
    if points_sensor.ndim != 2 or points_sensor.shape[1] != 3:
        raise PerceptionInputError(f"cloud shape must be (N, 3), got {points_sensor.shape}")


def outside_robot_mask(points_base: np.ndarray, *, cfg: PerceptionConfig) -> np.ndarray:
    """True for points outside both boxes of the box filter (the robot's own returns)."""
    lower = outside_box_mask(points_base, box_min_m=cfg.box_min_m, box_max_m=cfg.box_max_m)
    return lower & outside_box_mask(points_base, box_min_m=cfg.upper_box_min_m,
                                    box_max_m=cfg.upper_box_max_m)


def _crop_mask(points_base: np.ndarray, *, cfg: PerceptionConfig) -> tuple[np.ndarray, list[int]]:
    """Combined keep mask of the finite check and the three crops; the count after each one."""
    keep = finite_mask(points_base)
    counts = [int(keep.sum())]
    if cfg.use_box_filter:
        keep &= outside_robot_mask(points_base, cfg=cfg)
    counts.append(int(keep.sum()))
    if cfg.use_z_crop:
        keep &= z_band_mask(points_base, z_min_m=cfg.z_min_m, z_max_m=cfg.z_max_m)
    counts.append(int(keep.sum()))
    if cfg.use_radial_crop:
        keep &= radial_mask(points_base, max_range_m=cfg.scan_range_m)
    counts.append(int(keep.sum()))
    return keep, counts
