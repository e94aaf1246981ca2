"""Lidar: range accuracy on a known wall, self-view and ground, both casters agree, the 3D-only
table top, channel / column layout."""

import math

import numpy as np
import pytest
from simkit import open_world, simulator

from services.sim.world import Obstacle, load_world


def _to_map(points, sensor_xyz, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    x = sensor_xyz[0] + c * points[:, 0] - s * points[:, 1]
    y = sensor_xyz[1] + s * points[:, 0] + c * points[:, 1]
    return np.stack([x, y, sensor_xyz[2] + points[:, 2]], axis=1)


def test_range_to_a_known_wall_within_3_sigma():
    # wall face at x = 0, robot at x = 1
    sim = simulator(load_world("indoor_square"), seed=11, lidar_channels=32, lidar_columns=512)
    msg = sim.scan()
    sensor, yaw = sim.physics.sensor_pose()
    pts = _to_map(msg.points.astype(np.float64), sensor, yaw)
    on_wall = (pts[:, 0] < 0.3) & (pts[:, 2] > 0.1) & (pts[:, 2] < 1.1) & (np.abs(pts[:, 1] - 1) < 0.5)
    assert on_wall.sum() > 200
    err = pts[on_wall, 0] - 0.0
    sigma = sim.cfg.lidar_noise_m
    assert np.mean(np.abs(err) < 3 * sigma) > 0.99
    assert abs(err.mean()) < 4 * sigma / math.sqrt(on_wall.sum()) + 1e-3
    assert 0.5 * sigma < err.std() < 1.5 * sigma


def test_sees_the_ground_and_its_own_body_inside_the_perception_box():
    sim = simulator(open_world(), lidar_channels=32, lidar_columns=512)
    msg = sim.scan()
    base = msg.points + np.array(msg.sensor_in_base[:3], dtype=np.float32)
    body = (np.abs(base[:, 0]) <= 0.45) & (np.abs(base[:, 1]) <= 0.47) & (base[:, 2] >= -0.1) & \
        (base[:, 2] <= 0.75)
    ground = (~body) & (np.abs(base[:, 2]) < 0.06)
    assert body.sum() > 1000  # chassis top, wheels, mast plate
    assert np.all(base[body, 2] > 0.05)  # the body, not the floor under it
    assert ground.sum() > 3000
    assert base[~body & ~ground].shape[0] == 0  # nothing else in an empty world
    assert msg.sensor_in_base == (0.0, 0.0, 0.55, 0.0)


@pytest.mark.parametrize("world_name, poses", [
    ("outdoor_open", [(7.0, 21.0, 0.0), (21.0, 24.6, 1.2), (14.0, 27.0, -2.0)]),
    ("indoor_square", [(1.0, 1.0, 0.0), (3.3, 4.1, 2.5)]),
    ("from_map", [(21.08, 4.18, 0.0), (10.0, 11.8, 1.0)]),  # 329 walls
])
def test_analytic_and_pybullet_casters_agree(world_name, poses):
    sim = simulator(load_world(world_name))
    for x, y, yaw in poses:
        sensor = np.array([x, y, 0.55])
        a = sim.lidar.ranges(sensor, yaw)
        sim.lidar.backend = "pybullet"
        b = sim.lidar.ranges(sensor, yaw)
        sim.lidar.backend = "analytic"
        both = np.isfinite(a) & np.isfinite(b)
        assert np.mean(np.isfinite(a) == np.isfinite(b)) > 0.999
        diff = np.abs(a[both] - b[both])
        assert np.median(diff) < 1e-4  # boxes agree exactly; Bullet's cylinders are
        assert np.percentile(diff, 99.9) < 0.01  # convex-cast to within ~1 cm


def test_table_top_is_seen_in_3d_but_missing_from_the_2d_map():
    world = load_world("outdoor_open")
    sim = simulator(world, lidar_channels=32, lidar_columns=512)
    sensor = np.array([21.0, 24.6, 0.55])  # 1.9 m south of the table's centre
    ranges = sim.lidar.ranges(sensor, math.pi / 2)
    dirs = sim.lidar.dirs
    pts = _to_map(dirs[np.isfinite(ranges)] * ranges[np.isfinite(ranges)][:, None], sensor,
                  math.pi / 2)
    top = (np.abs(pts[:, 0] - 21.0) < 0.6) & (np.abs(pts[:, 1] - 26.5) < 0.4) & \
        (pts[:, 2] > 0.71) & (pts[:, 2] < 0.77)
    assert top.sum() > 10
    level = int(np.argmin(np.abs(sim.lidar.model.elevations_rad)))  # the 2D lidar's plane
    flat = _to_map(dirs[level] * ranges[level][:, None], sensor, math.pi / 2)
    hit_top = (np.abs(flat[:, 0] - 21.0) < 0.58) & (np.abs(flat[:, 1] - 26.5) < 0.38)
    assert not np.any(hit_top & (flat[:, 2] > 0.7))


@pytest.mark.parametrize("channels, columns", [(16, 512), (64, 1024), (128, 2048)])
def test_channel_and_column_layout(channels, columns):
    sim = simulator(open_world(), lidar_channels=channels, lidar_columns=columns)
    model = sim.lidar.model
    assert sim.lidar.dirs.shape == (channels, columns, 3)
    assert math.isclose(model.elevations_rad[0], -math.pi / 4)
    assert math.isclose(model.elevations_rad[-1], math.pi / 4)
    msg = sim.scan()
    assert msg.ring.max() < channels and msg.points.dtype == np.float32


def test_max_range_is_honoured():
    far = Obstacle("box", 40.0, 0.0, 0.0, (1.0, 20.0, 3.0))
    world = open_world(obstacles=(far,))
    world = type(world)(world.name, 0.05, (-15.0, -15.0, 45.0, 15.0), world.start, world.obstacles)
    near = simulator(world, lidar_max_range_m=35.0).scan()
    assert np.linalg.norm(near.points, axis=1).max() < 35.0 + 0.1
    longer = simulator(world, lidar_max_range_m=60.0).scan()
    assert np.linalg.norm(longer.points, axis=1).max() > 39.0
