"""The range-image codec: a real simulated revolution comes back within 1 mm, same points, same
order, same rings; points off the beam grid travel verbatim; a cloud with no grid is refused."""

from __future__ import annotations

import numpy as np
import pytest

from common import messages as m
from common.range_image import MAX_ERROR_M, RangeImageEncoder, decode_revolution, encode_revolution
from services.sim.config import SimConfig
from services.sim.simulator import Simulator
from services.sim.world import load_world


@pytest.fixture(scope="module")
def revolutions() -> list[m.LidarPoints]:
    """Three revolutions of the default 32 x 512 lidar in indoor_square, the robot driving."""
    sim = Simulator(load_world("indoor_square"), SimConfig())
    found: list[m.LidarPoints] = []
    while len(found) < 3:
        sim.set_command(0.4, 0.2)
        msg = sim.tick().messages.get("lidar")
        if isinstance(msg, m.LidarPoints):
            found.append(msg)
    return found


def assert_within_1mm(decoded: m.LidarPoints, original: m.LidarPoints) -> None:
    assert decoded.points.dtype == np.float32 and decoded.ring.dtype == np.uint16
    assert decoded.points.shape == original.points.shape
    assert np.array_equal(decoded.ring, original.ring)
    assert np.abs(decoded.points - original.points).max() <= MAX_ERROR_M
    assert (decoded.stamp, decoded.frame, decoded.sensor_in_base) == \
        (original.stamp, original.frame, original.sensor_in_base)


def test_a_sim_revolution_comes_back_within_1_mm_and_much_smaller(revolutions):
    encoder = RangeImageEncoder()
    for rev in revolutions:
        data = encoder.encode(rev)
        assert data is not None
        assert_within_1mm(decoded := decode_revolution(data), rev)
        assert m.decode(m.encode(decoded), m.LidarPoints).points.shape == rev.points.shape
        assert len(data) < len(m.encode(rev)) / 4
    assert encoder.table is not None and encoder.table.columns == 512
    assert len(encoder.table.elevations_rad) <= 32


def round_trip(rev: m.LidarPoints, points: np.ndarray) -> m.LidarPoints:
    """``rev`` with ``points`` in place of its own, encoded and decoded (within 1 mm)."""
    moved = m.LidarPoints(stamp=rev.stamp, points=points, ring=rev.ring,
                          sensor_in_base=rev.sensor_in_base)
    data = encode_revolution(moved)
    assert data is not None
    decoded = decode_revolution(data)
    assert_within_1mm(decoded, moved)
    return decoded


def test_points_off_the_grid_travel_verbatim(revolutions):
    rev = revolutions[0]
    points = rev.points.copy()
    points[[3, 100]] = [[0.123, -4.5, 0.77], [-0.01, 0.0, -0.02]]  # no beam points there
    decoded = round_trip(rev, points)
    assert np.array_equal(decoded.points[[3, 100]], points[[3, 100]])


def test_a_cloud_without_a_beam_grid_is_refused():
    rng = np.random.default_rng(1)
    cloud = m.LidarPoints(stamp=1.0, points=rng.uniform(-5, 5, (2000, 3)).astype(np.float32),
                          ring=rng.integers(0, 16, 2000).astype(np.uint16))
    assert encode_revolution(cloud) is None


def test_a_point_off_its_beam_by_more_than_1_mm_on_one_axis_travels_verbatim(revolutions):
    rev = revolutions[0]
    points = rev.points.copy()
    far = int(np.argmax(np.linalg.norm(points, axis=1)))
    points[far, 2] += 1.5e-3  # z only, metres away: its range and column stay those of its beam
    decoded = round_trip(rev, points)
    assert np.array_equal(decoded.points[far], points[far])
