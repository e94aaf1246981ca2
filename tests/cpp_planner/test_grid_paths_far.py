"""The two-level path lengths of building-size tables (``GridPaths._distances_two_level``)
against the one-level ones, on a building map: the same reachability, never shorter than the
straight line, the near pairs as the one-level rule has them, the far ones within a few percent.
The map is a generated 24 m × 16 m building (``bench/fixtures/building_map.py``; 359 m² free,
3,400 grid points, 5,200 coarse cells), which takes the two-level table by size, as ipa's lab_intel does.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from bench.cpp_planner_timing import problem_for
from services.cpp_planner import geometry as g
from services.cpp_planner.algorithms import grid_tsp

BUILDING = "building_24x16"


@pytest.fixture(scope="module")
def building():
    problem = problem_for(BUILDING)
    setup = g.GridSetup.of(problem)
    points = grid_tsp._coverage_points(problem, setup, grid_tsp.GridTspParams()).astype(float)
    paths = setup.paths
    one, two = (g.GridPaths(paths.mask, coarse_factor=8, sight_px=paths.sight_px,
                            far_graph=far) for far in (False, True))
    return points, one.distances(points, points), two.distances(points, points)


def test_two_level_lengths_keep_reachability_and_the_straight_bound(building):
    points, one, two = building
    assert len(points) > 1000
    np.testing.assert_array_equal(np.isfinite(one), np.isfinite(two))
    finite = np.isfinite(two)
    assert (two[finite] >= cdist(points, points)[finite] - 1e-9).all()
    assert np.all(np.diag(two) == 0.0)


def test_near_pairs_are_one_level_and_far_pairs_close(building):
    points, one, two = building
    straight = cdist(points, points)
    finite = np.isfinite(one)
    near_px = g.NEAR_CELLS * 8
    # near pairs whose coarse path stays within the bounded Dijkstra: exactly one-level
    near = finite & (straight <= near_px) & (one <= g.NEAR_LIMIT * near_px - 8)
    np.testing.assert_array_equal(two[near], one[near])
    far = finite & (straight > near_px)
    ratio = two[far] / one[far]
    assert abs(np.median(ratio) - 1.0) < 0.02
    assert np.percentile(ratio, 1) > 0.85 and np.percentile(ratio, 99) < 1.2


def test_two_level_pieces_split_at_walls():
    """A wall through a 2 × 2 group of coarse cells splits it into two far-graph pieces, so a
    far length goes round the wall, not through it."""
    free = np.zeros((160, 400), bool)
    free[8:152, 8:392] = True
    free[:120, 196:212] = False  # a wall from the top, ending 32 px above the bottom wall
    paths = g.GridPaths(free, coarse_factor=8, far_graph=True)
    a, b = np.array([[20.0, 180.0]]), np.array([[20.0, 230.0]])  # either side of the wall
    far = paths.distances(np.repeat(a, 3, axis=0), np.repeat(b, 3, axis=0))[0, 0]
    one = g.GridPaths(free, coarse_factor=8, far_graph=False).distances(a, b)[0, 0]
    assert far > 2 * (120 - 20) and abs(far / one - 1.0) < 0.1


def test_two_level_lengths_are_infinite_between_pieces():
    """Points in two rooms with no door, and one off the mask: the same unreachable pairs."""
    free = np.zeros((120, 300), bool)
    free[8:112, 8:140] = True
    free[8:112, 160:292] = True
    rng = np.random.default_rng(5)
    points = np.concatenate([rng.uniform([10, 10], [110, 290], (60, 2)), [[2.0, 150.0]]])
    one, two = (g.GridPaths(free, coarse_factor=8, far_graph=far).distances(points, points)
                for far in (False, True))
    np.testing.assert_array_equal(np.isfinite(one), np.isfinite(two))
    assert not np.isfinite(two).all()


@pytest.mark.parametrize("algorithm", ["grid_tsp", "convex_spp"])
def test_building_map_tour_through_the_far_graph_is_a_valid_plan(algorithm):
    """The building takes the two-level table by size: the plan is still in centre_free, every
    link free, ≥ 99 % swept, from the start."""
    from services.cpp_planner.geometry import start_pixel
    from services.cpp_planner.metrics import plan_metrics
    from services.cpp_planner.selection import import_plan

    problem = problem_for(BUILDING)
    setup = g.GridSetup.of(problem)
    points = grid_tsp._coverage_points(problem, setup, grid_tsp.GridTspParams())
    assert setup.paths._uses_far_graph(len(points) ** 2)
    poses = np.asarray(import_plan(algorithm)(problem), float)
    metrics = plan_metrics(problem, poses, time_s=0.0)
    assert metrics.n_poses_outside == 0 and metrics.n_links_blocked == 0
    assert np.allclose(poses[0, :2], start_pixel(problem), atol=setup.reach_px)
    assert metrics.coverage_path_pct >= 99.0
