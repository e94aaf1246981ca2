"""Rectangle footprint geometry: point tests, vectorised clearances and swept rotations."""

import math

import numpy as np

from services.local_planner.footprint import (
    Footprint,
    motion_is_free,
    pose_clearances_m,
    rotation_is_free,
)
from services.local_planner.motion import arc_poses

FOOTPRINT = Footprint()


def _wall_y(y_m: float) -> np.ndarray:
    """A wall parallel to the robot's x axis at lateral offset ``y_m`` (base frame)."""
    xs = np.arange(-3.0, 3.0, 0.02)
    return np.stack([xs, np.full_like(xs, y_m)], axis=1).astype(np.float32)


def test_points_inside_and_outside_the_rectangle():
    points = np.array([[0.39, 0.0], [0.0, 0.41], [0.39, 0.41]], np.float32)
    inside = pose_clearances_m(points, np.zeros((1, 3)), footprint=FOOTPRINT, cap_m=1.0)
    assert inside[0] < 0.0
    for outside in ([0.45, 0.0], [0.0, 0.45], [-0.41, -0.43]):
        clear = pose_clearances_m(
            np.array([outside], np.float32), np.zeros((1, 3)), footprint=FOOTPRINT, cap_m=1.0
        )
        assert clear[0] > 0.0, outside
    # The box clearance is the margin at which the inflated rectangle touches the point.
    clear = pose_clearances_m(
        np.array([[0.5, 0.0]], np.float32), np.zeros((1, 3)), footprint=FOOTPRINT, cap_m=1.0
    )
    assert math.isclose(float(clear[0]), 0.1, abs_tol=1e-6)


def test_rectangle_not_circle_length_and_width_differ():
    # 0.41 m ahead is outside (half length 0.40) but 0.41 m to the side is inside (half width 0.42).
    ahead = pose_clearances_m(
        np.array([[0.41, 0.0]], np.float32), np.zeros((1, 3)), footprint=FOOTPRINT, cap_m=1.0
    )
    side = pose_clearances_m(
        np.array([[0.0, 0.41]], np.float32), np.zeros((1, 3)), footprint=FOOTPRINT, cap_m=1.0
    )
    assert ahead[0] > 0.0 > side[0]


def test_vectorised_clearances_match_a_per_pose_loop():
    rng = np.random.default_rng(3)
    points = rng.uniform(-3, 3, size=(300, 2)).astype(np.float32)
    v, w = np.meshgrid(np.linspace(-0.3, 1.0, 5), np.linspace(-1.5, 1.5, 4))
    poses = arc_poses(v.ravel(), w.ravel(), 0.1 * np.arange(1, 16))
    batch = pose_clearances_m(points, poses, footprint=FOOTPRINT, cap_m=5.0)
    assert batch.shape == (20, 15)
    for t in range(20):
        for s in range(0, 15, 4):
            x, y, yaw = poses[t, s]
            c, si = math.cos(yaw), math.sin(yaw)
            local_x = c * (points[:, 0] - x) + si * (points[:, 1] - y)
            local_y = -si * (points[:, 0] - x) + c * (points[:, 1] - y)
            expected = np.maximum(np.abs(local_x) - 0.4, np.abs(local_y) - 0.42).min()
            assert math.isclose(float(batch[t, s]), float(expected), abs_tol=1e-4)


def test_cap_applies_when_points_are_far():
    far = np.array([[20.0, 20.0]], np.float32)
    clear = pose_clearances_m(far, np.zeros((3, 3)), footprint=FOOTPRINT, cap_m=0.3)
    assert np.allclose(clear, 0.3)
    empty = pose_clearances_m(
        np.zeros((0, 2), np.float32), np.zeros((2, 3)), footprint=FOOTPRINT, cap_m=0.3
    )
    assert np.allclose(empty, 0.3)


def test_rotation_refused_with_a_wall_half_a_metre_to_the_side():
    # The corners sweep a 0.58 m circle: a wall 0.5 m to the side blocks any turn.
    assert not rotation_is_free(_wall_y(0.5), 0.0, math.pi / 2, footprint=FOOTPRINT, margin_m=0.03)
    assert not rotation_is_free(_wall_y(0.5), 0.0, 0.3, footprint=FOOTPRINT, margin_m=0.03)
    assert rotation_is_free(_wall_y(0.7), 0.0, math.pi / 2, footprint=FOOTPRINT, margin_m=0.03)
    assert rotation_is_free(_wall_y(0.7), 0.0, -math.pi, footprint=FOOTPRINT, margin_m=0.03)


def test_motion_free_rule_allows_leaving_but_not_approaching_when_inside_margin():
    clearances = np.array([[0.02, 0.03, 0.05], [0.015, 0.01, 0.0]])
    free = motion_is_free(clearances, current_clearance_m=0.02, margin_m=0.03, tolerance_m=0.005)
    assert free.tolist() == [True, False]
    far = motion_is_free(clearances, current_clearance_m=0.5, margin_m=0.03, tolerance_m=0.005)
    assert far.tolist() == [False, False]
