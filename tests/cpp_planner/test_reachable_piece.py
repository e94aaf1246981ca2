"""Every planner is total on maps whose admissible space falls apart (issue 4 follow-up).

Regressions of the benchmark crashes: grid points placed in pieces of ``centre_free`` that the
start cannot reach (``ValueError: … not connected`` from ``geometry.connect``), pieces that touch
only at a corner (8-connected labels, but no path without cutting the corner), and furniture maps
(ipa's ``lab_ipa_furnitures``, where every planner crashed; here a part of the generated building
of ``bench/fixtures/building_map.py`` with the same features: chair legs of 1–2 px, pillars,
shelves, rooms cut off by the map's edge), plus ipa's map correction (``map_correction.py``).
"""

from __future__ import annotations

import importlib

import cv2
import numpy as np
import pytest
from planner_maps import swept_coverage

from bench.fixtures.building_map import BuildingSpec, building_free
from services.cpp_planner import geometry as g
from services.cpp_planner.map_correction import correct_free_space
from services.cpp_planner.problem import MAP_CORRECTION_PARAM, CoverageProblem, coverable_target
from services.cpp_planner.selection import ALGORITHM_NAMES, start_cell

RES_M = 0.05
RADII = {"robot_radius_m": 0.3, "coverage_radius_m": 0.3}  # the benchmark's
PANTHER = {"robot_radius_m": 0.58, "coverage_radius_m": 0.40}
FURNITURE_CROP = (slice(80, 300), slice(40, 280))  # 11 m × 12 m of 5 rooms and a corridor


def plan_of(name: str):
    return importlib.import_module(f"services.cpp_planner.algorithms.{name}").plan


def two_rooms() -> np.ndarray:
    """Two 3 × 4 m rooms joined by a 0.3 m doorway: free space connected, centre_free not."""
    free = np.zeros((70, 170), bool)
    free[5:65, 5:85] = True
    free[5:65, 90:165] = True
    free[30:36, 85:90] = True  # 0.3 m door, narrower than the robot
    return free


def assert_plan_in_piece(problem: CoverageProblem, poses: np.ndarray, piece: np.ndarray) -> None:
    """Poses and links inside the start's piece; ≥ 98 % of what it can reach swept (grid_tsp
    sweeps 98.8 % of one of these rooms alone at 0.05 m/px: the 1-px wall band's corners)."""
    px = np.rint(poses[:, :2]).astype(int)
    assert piece[px[:, 0], px[:, 1]].all(), "a pose lies outside the start's piece"
    assert g.lines_free(piece, poses[:-1, :2], poses[1:, :2]).all(), "a link leaves the piece"
    reach_px = problem.coverage_radius_m / problem.resolution_m
    near = cv2.distanceTransform((~piece).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) <= reach_px
    target = coverable_target(problem) & near
    swept = swept_coverage(poses, piece.shape, radius_px=reach_px)
    assert (swept & target).sum() >= 0.98 * target.sum()


@pytest.mark.parametrize("algorithm", ALGORITHM_NAMES)
@pytest.mark.parametrize("start_rc", [(35.0, 40.0), (35.0, 130.0)])
def test_two_rooms_plan_in_the_start_room(algorithm, start_rc):
    free = two_rooms()
    problem = CoverageProblem(free=free, target=free, resolution_m=RES_M, start_rc=start_rc,
                              **PANTHER)
    piece = g.start_piece(problem.centre_free, np.array(start_rc, int))
    assert 0 < piece.sum() < problem.centre_free.sum()  # the door really cuts centre_free
    assert_plan_in_piece(problem, plan_of(algorithm)(problem), piece)


def test_grid_paths_do_not_join_pieces_touching_at_a_corner():
    mask = np.zeros((20, 20), bool)
    mask[2:10, 2:10] = True
    mask[10:18, 10:18] = True  # meets the first square only at the corner (9, 9)–(10, 10)
    paths = g.GridPaths(mask)
    a, b = np.array([5, 5]), np.array([14, 14])
    label_a, label_b = paths.label_of(np.stack([a, b]))
    assert label_a != label_b
    assert paths.path(a, b) is None
    assert np.isinf(paths.distance(a, b))
    assert g.start_piece(mask, a).sum() == 64


@pytest.mark.parametrize("closing", [0, 2])
@pytest.mark.parametrize("algorithm", ALGORITHM_NAMES)
def test_furniture_map_plans_with_every_algorithm(algorithm, closing):
    free = correct_free_space(building_free(BuildingSpec())[FURNITURE_CROP],
                              closing_neighborhood_size=closing)
    start = start_cell(free, robot_radius_px=RADII["robot_radius_m"] / RES_M)
    problem = CoverageProblem(free=free, target=free, resolution_m=RES_M, start_rc=start, **RADII)
    piece = g.start_piece(problem.centre_free, np.rint(start).astype(int))
    assert 0 < piece.sum() < problem.centre_free.sum()  # the centre space falls apart
    assert_plan_in_piece(problem, plan_of(algorithm)(problem), piece)


def test_map_correction_removes_thin_free_lines_and_keeps_one_component():
    free = np.zeros((60, 120), bool)
    free[5:55, 5:50] = True  # big room
    free[5:25, 70:90] = True  # small room, disconnected
    free[30, 50:115] = True  # 1-px free line leaving the big room
    corrected = correct_free_space(free, closing_neighborhood_size=2)
    assert not corrected[30, 55:115].any()
    assert not corrected[5:25, 70:90].any()
    assert corrected[10:50, 10:45].all()
    kept = correct_free_space(free, closing_neighborhood_size=2, keep_rc=(15, 80))
    assert kept[8:22, 73:87].all() and not kept[10:50, 10:45].any()
    assert (correct_free_space(free, closing_neighborhood_size=0) == free).all()


def test_map_correction_request_param_rewrites_the_problem():
    free = np.zeros((60, 120), bool)
    free[5:55, 5:50] = True
    free[30, 50:115] = True
    problem = CoverageProblem(free=free, target=free, resolution_m=RES_M, start_rc=(30, 25),
                              params={MAP_CORRECTION_PARAM: 2}, **RADII)
    assert MAP_CORRECTION_PARAM not in problem.params
    assert not problem.free[30, 55:].any() and not problem.target[30, 55:].any()
    assert len(plan_of("grid_tsp")(problem)) > 2  # the planner accepts the stripped params
