"""The §5.1.1 plan metrics on hand-made plans whose answers are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.cpp_planner.metrics import plan_metrics, swept_disc_mask, total_rotation_rad
from services.cpp_planner.problem import CoverageProblem

RES_M = 0.05


def corridor(n_rows: int = 21) -> np.ndarray:
    """Free rows 10 … 10 + n_rows − 1, columns 5 … 94 of a 40 × 100 grid."""
    free = np.zeros((40, 100), bool)
    free[10 : 10 + n_rows, 5:95] = True
    return free


def problem_on(free: np.ndarray, *, robot_radius_m: float = 0.25,
               coverage_radius_m: float = 0.25) -> CoverageProblem:
    return CoverageProblem(free=free, target=free, resolution_m=RES_M,
                           robot_radius_m=robot_radius_m, coverage_radius_m=coverage_radius_m,
                           start_rc=(20.0, 15.0))


def test_disc_of_radius_5_holds_the_81_lattice_points():
    mask = swept_disc_mask((30, 30), np.array([[15.0, 15.0]]), radius_px=5.0, is_swept=False)
    assert mask.sum() == 81  # #{(i, j): i² + j² ≤ 25}
    assert mask[15, 10] and mask[15, 20] and not mask[11, 11]


def test_straight_path_in_a_corridor_has_exact_coverage_and_length():
    free = corridor()  # 21 × 90 = 1890 free cells
    poses = np.array([[20.0, 15.0, 0.0], [20.0, 85.0, 0.0]])
    m = plan_metrics(problem_on(free), poses, time_s=0.25)
    # swept disc of 5 px: 11 rows × 71 columns + two half discs (81 − 11 = 70 cells together)
    assert m.coverage_path_free_pct == pytest.approx(100 * (11 * 71 + 70) / 1890)
    assert m.coverage_pose_free_pct == pytest.approx(100 * 2 * 81 / 1890)
    # accessible: within 5 px of the admissible centres (rows 15..25, columns 10..89), i.e. the
    # corridor less 10 cells in each corner ((i, j) in 1..5 with i² + j² > 25)
    assert m.accessible_area_m2 == pytest.approx(1850 * RES_M**2)
    assert m.coverage_path_pct == pytest.approx(100 * (11 * 71 + 70) / 1850)
    assert m.coverage_path_connected_pct == m.coverage_path_pct
    assert m.coverage_pose_pct == pytest.approx(100 * 2 * 81 / 1850)
    assert m.path_length_m == pytest.approx(70 * RES_M)
    assert m.rotation_rad == 0.0
    assert m.density == pytest.approx(70 * RES_M / (2 * 0.25))
    assert m.n_poses == 2 and m.time_s == 0.25
    assert m.length_ratio == pytest.approx(3.5 / (1850 * RES_M**2 / 0.5))
    assert m.length_ratio_free == pytest.approx(3.5 / (1890 * RES_M**2 / 0.5))
    assert (m.n_poses_outside, m.n_links_blocked, m.n_links_unreachable) == (0, 0, 0)


def test_reachable_coverage_is_full_when_the_only_admissible_row_is_swept():
    free = corridor(n_rows=11)  # rows 10..20: the robot centre fits on row 15 only
    poses = np.array([[15.0, 10.0, 0.0], [15.0, 89.0, 0.0]])
    m = plan_metrics(problem_on(free), poses, time_s=0.0)
    assert m.coverage_path_reachable_pct == pytest.approx(100.0)
    assert m.coverage_path_pct == pytest.approx(100.0)  # over the accessible area
    assert m.coverage_path_free_pct < 99.0  # the corners of the corridor are in the wall band


def test_rotation_wraps_each_turn_to_plus_minus_pi():
    assert total_rotation_rad(np.array([3.0, -3.0])) == pytest.approx(2 * math.pi - 6.0)
    assert total_rotation_rad(np.array([0.0, math.pi / 2, 0.0, -math.pi / 2])) == pytest.approx(
        1.5 * math.pi)


def test_link_around_a_wall_is_measured_along_a_free_path():
    free = corridor()
    free[10:26, 50] = False  # a wall from the top, open below row 25
    problem = problem_on(free, robot_radius_m=0.1)
    poses = np.array([[15.0, 30.0, 0.0], [15.0, 70.0, 0.0]])
    m = plan_metrics(problem, poses, time_s=0.0)
    # the robot centre must pass below the wall's end (row ≥ 28): two legs of ≥ √(20² + 13²) px
    shortest_m = 2 * math.hypot(20, 13) * RES_M
    assert shortest_m <= m.path_length_m <= 1.15 * shortest_m
    assert m.n_links_blocked == 1 and m.n_links_unreachable == 0


def test_pose_in_an_obstacle_is_counted():
    free = corridor()
    poses = np.array([[20.0, 15.0, 0.0], [5.0, 15.0, 0.0]])  # row 5 is outside the corridor
    m = plan_metrics(problem_on(free), poses, time_s=0.0)
    assert m.n_poses_outside == 1 and m.n_links_blocked == 1


def test_empty_and_single_pose_plans():
    free = corridor()
    empty = plan_metrics(problem_on(free), np.zeros((0, 3)), time_s=0.0)
    assert (empty.coverage_path_pct, empty.path_length_m, empty.n_poses, empty.density) == (
        0.0, 0.0, 0, 0.0)
    single = plan_metrics(problem_on(free), np.array([[20.0, 50.0, 1.0]]), time_s=0.0)
    assert single.coverage_path_pct == pytest.approx(100 * 81 / 1850)
    assert single.coverage_path_free_pct == pytest.approx(100 * 81 / 1890)
    assert single.coverage_pose_pct == single.coverage_path_pct


def test_connected_coverage_ignores_rooms_behind_a_doorway_narrower_than_the_robot():
    free = corridor(n_rows=11)  # the robot centre fits on row 15 only
    free[10:21, 50] = False
    free[14:17, 50] = True  # a 3-cell doorway: the 10-cell wide robot cannot pass
    poses = np.array([[15.0, 10.0, 0.0], [15.0, 45.0, 0.0]])  # the left room's admissible row
    m = plan_metrics(problem_on(free), poses, time_s=0.0)
    assert m.coverage_path_connected_pct == pytest.approx(100.0)
    assert m.coverage_path_pct == pytest.approx(100.0)  # the accessible area is the left room
    assert m.coverage_path_reachable_pct < 55.0
    assert m.coverage_path_free_pct < 55.0


def test_radius_in_pixels_is_whole_when_the_ratio_is():
    """0.3 m / 0.05 m/px is 5.999999999999999 in floating point; a disc of that radius left out
    every cell exactly 6 px away (a one-pixel rim along the walls of every building map)."""
    from services.cpp_planner.problem import px_length

    assert 0.3 / 0.05 < 6.0 and px_length(0.3, 0.05) == 6.0
    assert px_length(0.3, 0.015) == 20.0 and px_length(0.31, 0.05) == pytest.approx(6.2)
    free = np.ones((40, 40), bool)
    problem = CoverageProblem(free=free, target=free, resolution_m=0.05, robot_radius_m=0.3,
                              coverage_radius_m=0.3, start_rc=(20.0, 20.0))
    assert problem.coverage_radius_px == 6.0
    covered = swept_disc_mask(free.shape, np.array([[20.0, 20.0]]),
                              radius_px=problem.coverage_radius_px, is_swept=False)
    assert covered[20, 26] and covered[26, 20] and not covered[20, 27]
