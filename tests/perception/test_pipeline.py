"""Perception stages on synthetic clouds whose answers are known by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.fixtures.perception import Box3D, Scene, os0_cloud
from services.perception.filters import (
    SensorMount,
    radial_mask,
    sensor_to_base,
    z_band_mask,
)
from services.perception.outliers import statistical_inlier_mask
from services.perception.pipeline import (
    PerceptionConfig,
    PerceptionInputError,
    outside_robot_mask,
    process,
)
from services.perception.scan import points_to_scan
from services.perception.voxel import voxel_downsample

MOUNT = SensorMount(x_m=0.05, y_m=0.0, z_m=0.55, yaw_rad=0.0)
EMPTY_ROOM = Scene(furniture=())


def _cloud(scene: Scene = EMPTY_ROOM, *, mount: SensorMount = MOUNT, **kwargs):
    rng = np.random.default_rng(7)
    kwargs.setdefault("range_noise_m", 0.0)
    points, _ = os0_cloud(n_rings=32, n_columns=1024, mount=mount, rng=rng, scene=scene, **kwargs)
    return points


def _range_at(result, angle_rad: float) -> float:
    i = round((angle_rad - result.angle_min_rad) / result.angle_increment_rad)
    return float(result.scan_ranges_m[i % result.scan_ranges_m.size])


def test_sensor_to_base_applies_mount_yaw_and_offset():
    mount = SensorMount(x_m=0.1, y_m=-0.2, z_m=0.5, yaw_rad=math.pi / 2)
    points = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.25]], np.float32)
    base = sensor_to_base(points, sensor_in_base=mount)
    np.testing.assert_allclose(base, [[0.1, 0.8, 0.5], [-0.9, -0.2, 0.75]], atol=1e-6)


def test_box_filter_removes_every_body_return_and_nothing_outside():
    cfg = PerceptionConfig()
    base = sensor_to_base(_cloud(with_ground=False), sensor_in_base=MOUNT)
    keep = outside_robot_mask(base, cfg=cfg)
    body_hits = (np.abs(base[:, 0]) < 0.45) & (np.abs(base[:, 1]) < 0.47)
    assert body_hits.sum() > 100  # the robot really sees itself
    assert not keep[body_hits].any()
    assert keep[~body_hits].all()


@pytest.mark.parametrize("noise_m", [0.0, 0.015])
def test_an_obstacle_a_centimetre_from_the_body_stays_in_the_cloud(noise_m):
    # Table 5.5's 0.6 m box with its face 1 cm beside the robot's left side, within the body's
    # length: the planners keep 1-1.5 cm, so the cloud must show it there, not 5 cm out
    box = Box3D((-0.2, 0.43, 0.0), (0.4, 1.03, 0.6))
    result = process(_cloud(Scene(furniture=(box,)), range_noise_m=noise_m),
                     sensor_in_base=MOUNT, cfg=PerceptionConfig())
    cloud = result.cloud2d_m
    footprint_gap_m = np.maximum(np.abs(cloud[:, 0]) - 0.40, np.abs(cloud[:, 1]) - 0.42)
    beside = (cloud[:, 1] > 0.0) & (np.abs(cloud[:, 0]) < 0.4)
    assert footprint_gap_m.min() > -0.01  # no point of the robot itself
    assert beside.sum() >= 5 and footprint_gap_m[beside].min() < 0.025


def test_z_crop_removes_the_ground_plane_and_the_ceiling():
    cfg = PerceptionConfig()
    base = sensor_to_base(_cloud(), sensor_in_base=MOUNT)
    base = base[np.isfinite(base[:, 2])]
    keep = z_band_mask(base, z_min_m=cfg.z_min_m, z_max_m=cfg.z_max_m)
    assert (np.abs(base[:, 2]) < 1e-4).sum() > 1000  # ground returns exist
    assert keep.any()
    assert base[keep, 2].min() >= cfg.z_min_m and base[keep, 2].max() <= cfg.z_max_m


def test_ground_and_body_alone_give_an_empty_scan():
    result = process(
        _cloud(Scene(60.0, 60.0, 60.0, furniture=()), range_noise_m=0.01),
        sensor_in_base=MOUNT, cfg=PerceptionConfig(),
    )  # fmt: skip
    assert result.counts.after_z == 0
    assert np.isinf(result.scan_ranges_m).all() and result.cloud2d_m.shape == (0, 2)


def test_radial_crop_drops_walls_beyond_max_range():
    base = np.array(
        [[4.9, 0.0, 0.5], [0.0, -5.1, 0.5], [3.0, 4.0, 0.5], [3.6, 3.6, 0.5]], np.float32
    )
    np.testing.assert_array_equal(radial_mask(base, max_range_m=5.0), [True, False, True, False])
    wide = Scene(half_x_m=6.0, half_y_m=3.0, furniture=())
    result = process(_cloud(wide), sensor_in_base=MOUNT,
                     cfg=PerceptionConfig(scan_max_range_m=5.0))
    assert math.isinf(_range_at(result, 0.0))  # the wall 6 m ahead is cropped
    assert _range_at(result, math.pi / 2) == pytest.approx(3.0, abs=0.02)


def test_scan_reaches_its_own_range_while_the_cloud_stops_at_max_range():
    wide = Scene(half_x_m=6.0, half_y_m=3.0, furniture=())
    short = process(_cloud(wide), sensor_in_base=MOUNT, cfg=PerceptionConfig(scan_max_range_m=5.0))
    long = process(_cloud(wide), sensor_in_base=MOUNT, cfg=PerceptionConfig())  # scan to 20 m
    assert long.range_max_m == 20.0 and short.range_max_m == 5.0
    assert _range_at(long, 0.0) == pytest.approx(6.0, abs=0.03)  # the far wall, base frame
    np.testing.assert_array_equal(long.cloud2d_m, short.cloud2d_m)  # the cloud is unchanged
    assert np.hypot(*long.cloud2d_m.T).max() <= 5.0


def test_scan_keeps_the_closest_point_of_each_bin():
    points = np.array([[2.0, 0.0], [1.0, 0.001], [0.0, 3.0], [-1.5, 0.0]], np.float32)
    scan = points_to_scan(points, n_bins=4)
    # bins: [-π,-π/2) [-π/2,0) [0,π/2) [π/2,π)
    np.testing.assert_allclose(scan.ranges_m, [np.inf, np.inf, 1.0, 1.5], rtol=1e-5)
    np.testing.assert_allclose(scan.winners_xy_m[2], [1.0, 0.001], rtol=1e-6)
    assert scan.angle_min_rad == pytest.approx(-math.pi + math.pi / 4)


def test_table_top_seen_only_by_upper_beams_still_blocks_the_scan():
    table = Scene().furniture[0]  # top at 0.72–0.75 m, x from 1.5 m
    scene = Scene(furniture=(table,))
    base = sensor_to_base(_cloud(scene), sensor_in_base=MOUNT)
    on_table = (base[:, 2] > 0.7) & (base[:, 0] > 1.45) & (base[:, 0] < 2.35)
    assert on_table.sum() > 0  # the table top is hit...
    below_sensor_beams_hit_wall = (np.abs(base[:, 1]) < 0.1) & (base[:, 0] > 3.9)
    assert below_sensor_beams_hit_wall.any()  # ...and lower beams pass under it to the wall
    result = process(_cloud(scene), sensor_in_base=MOUNT, cfg=PerceptionConfig())
    assert _range_at(result, 0.0) == pytest.approx(table.min_m[0], abs=0.03)
    no_table = process(_cloud(), sensor_in_base=MOUNT, cfg=PerceptionConfig())
    assert _range_at(no_table, 0.0) == pytest.approx(4.0, abs=0.03)


def test_room_scan_matches_the_walls():
    result = process(_cloud(range_noise_m=0.01), sensor_in_base=MOUNT, cfg=PerceptionConfig())
    angles = result.angle_min_rad + result.angle_increment_rad * np.arange(720)
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = np.minimum(np.where(c > 0, 4.0 / c, -4.0 / c), np.abs(3.0 / s))
    ok = np.isfinite(result.scan_ranges_m)
    assert ok.mean() > 0.9  # the outlier filter may drop a few far, sparse wall points
    # closest point in a 0.5° bin may lie up to half a bin off the centre angle
    assert np.abs(result.scan_ranges_m[ok] - expected[ok]).max() < 0.12
    assert np.median(np.abs(result.scan_ranges_m[ok] - expected[ok])) < 0.02


def test_outlier_filter_removes_isolated_returns_and_keeps_a_wall():
    wall = np.stack([np.full(200, 2.0), np.linspace(-1.0, 1.0, 200)], axis=1)
    strays = np.array([[0.8, 0.3], [1.2, -0.6], [0.5, 0.9]])
    keep = statistical_inlier_mask(np.vstack([wall, strays]), k=8, std_mul=2.0)
    assert not keep[200:].any()
    assert keep[:200].mean() > 0.97


def test_outlier_filter_cleans_spurious_returns_in_the_pipeline():
    noisy = _cloud(range_noise_m=0.01, spurious_fraction=0.002)
    clean = process(_cloud(range_noise_m=0.01), sensor_in_base=MOUNT,
                    cfg=PerceptionConfig(use_outlier_filter=False)).scan_ranges_m  # fmt: skip
    for enabled, max_bad in ((False, None), (True, 3)):
        cfg = PerceptionConfig(use_outlier_filter=enabled)
        ranges = process(noisy, sensor_in_base=MOUNT, cfg=cfg).scan_ranges_m
        with np.errstate(invalid="ignore"):
            bad = int((np.isfinite(ranges) & ~(np.abs(ranges - clean) <= 0.1)).sum())
        if max_bad is None:
            assert bad > 15  # spurious returns do reach the scan without the filter
        else:
            assert bad <= max_bad


def test_voxel_downsample_keeps_each_cells_point_nearest_the_robot():
    points = np.array([[0.03, 0.04], [0.01, 0.01], [0.07, 0.01], [-0.01, 0.02]], np.float32)
    out = voxel_downsample(points, leaf_m=0.05)
    expected = {(0.01, 0.01), (0.07, 0.01), (-0.01, 0.02)}
    assert {(round(float(x), 4), round(float(y), 4)) for x, y in out} == expected
    assert voxel_downsample(np.zeros((0, 2), np.float32), leaf_m=0.05).shape == (0, 2)


def test_voxel_downsample_keeps_a_box_corner_where_it_is():
    # the outline of a box's corner pointing at the robot, 1 mm apart: a centroid of the cell
    # holding the corner lies inside the box; the kept point is the corner itself
    corner = np.array([0.41, 0.43])  # 1 cm off the front-left corner of the footprint
    side = np.linspace(0.0, 0.3, 301)[:, None]
    outline = np.vstack([corner + side * [1.0, 0.0], corner + side * [0.0, 1.0]])
    out = voxel_downsample(outline.astype(np.float32), leaf_m=0.05)
    gap_m = np.maximum(np.abs(out[:, 0]) - 0.40, np.abs(out[:, 1]) - 0.42)
    assert gap_m.min() == pytest.approx(0.01, abs=1e-6)


def test_cloud2d_is_in_the_base_frame_and_downsampled():
    result = process(_cloud(), sensor_in_base=MOUNT, cfg=PerceptionConfig())
    assert result.cloud2d_m.dtype == np.float32 and result.cloud2d_m.shape[1] == 2
    assert 0 < result.counts.cloud < result.counts.after_outliers
    x, y = result.cloud2d_m[:, 0], result.cloud2d_m[:, 1]
    on_wall = np.minimum(np.abs(np.abs(x) - 4.0), np.abs(np.abs(y) - 3.0))
    assert on_wall.max() < 0.05


def test_switching_the_box_filter_off_lets_the_body_into_the_scan():
    on = process(_cloud(), sensor_in_base=MOUNT, cfg=PerceptionConfig())
    off = process(_cloud(), sensor_in_base=MOUNT, cfg=PerceptionConfig(use_box_filter=False))
    assert np.nanmin(on.scan_ranges_m) > 2.9
    assert np.nanmin(off.scan_ranges_m) < 0.6  # the body's own top edge
    assert off.counts.after_box == off.counts.finite > on.counts.after_box


def test_no_return_points_are_dropped_and_counted():
    points = _cloud()
    points[:100] = np.nan
    result = process(points, sensor_in_base=MOUNT, cfg=PerceptionConfig(use_z_crop=False))
    assert result.counts.input - result.counts.finite == 100
    assert np.isfinite(result.cloud2d_m).all()


@pytest.mark.parametrize(
    "bad",
    [np.zeros((10, 3), np.float64), np.zeros((10, 4), np.float32), np.zeros(30, np.float32),
     [[0.0, 0.0, 0.0]]],
)  # fmt: skip
def test_bad_clouds_are_rejected(bad):
    with pytest.raises(PerceptionInputError):
        process(bad, sensor_in_base=MOUNT, cfg=PerceptionConfig())


def test_inconsistent_config_is_rejected():
    with pytest.raises(ValueError):
        PerceptionConfig(z_min_m=1.0, z_max_m=0.5)


def test_noisy_wall_scan_sits_on_the_wall_not_two_sigma_in_front_of_it():
    """A bin's raw minimum over ~30 noisy returns of one wall is ~2σ short; the surface mean is not."""
    scene = Scene(half_x_m=1.0, furniture=())
    points = _cloud(scene, range_noise_m=0.015)
    mid = slice(355, 365)  # bins around azimuth 0, facing the wall at x = 1.0
    raw = process(points, sensor_in_base=MOUNT, cfg=PerceptionConfig(scan_surface_window_m=0.0))
    surface = process(points, sensor_in_base=MOUNT, cfg=PerceptionConfig())
    expected = 1.0 / np.cos(raw.angle_min_rad + raw.angle_increment_rad * np.arange(720)[mid])
    assert np.mean(expected - raw.scan_ranges_m[mid]) > 0.02
    assert abs(np.mean(expected - surface.scan_ranges_m[mid])) < 0.005
    cloud = surface.cloud2d_m
    wall_points = cloud[(np.abs(cloud[:, 1]) < 0.3) & (cloud[:, 0] > 0.5)]
    assert abs(np.mean(wall_points[:, 0]) - 1.0) < 0.005


def test_surface_window_keeps_a_table_top_in_front_of_the_wall():
    table = Scene().furniture[0]
    cfg = PerceptionConfig(scan_surface_window_m=0.06)
    points = _cloud(Scene(furniture=(table,)), range_noise_m=0.015)
    result = process(points, sensor_in_base=MOUNT, cfg=cfg)
    assert _range_at(result, 0.0) == pytest.approx(table.min_m[0], abs=0.03)
