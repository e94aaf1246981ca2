"""Scenario tests of the grid planners (grid_tsp, neural_network, energy_functional, convex_spp).

Every plan must: start at the reachable grid point nearest the start, keep every pose in
``centre_free``, join consecutive poses by free straight links, and sweep ≥ 99 % of
``coverable_target`` with a disc of the coverage radius.
"""

from __future__ import annotations

import importlib

import cv2
import numpy as np
import pytest
from planner_maps import houseexpo_free, l_shape, pillar_room, room, swept_coverage

from services.cpp_planner import geometry as g
from services.cpp_planner.algorithms.grid_tsp import nearest_neighbour, open_tour, path_length
from services.cpp_planner.problem import (
    CoverageProblem,
    InvalidRequest,
    NoCoverableArea,
    StartUnreachable,
    coverable_target,
)

ALGORITHMS = ["grid_tsp", "neural_network", "energy_functional", "convex_spp"]
RES_M = 0.05
PANTHER = {"robot_radius_m": 0.58, "coverage_radius_m": 0.40}
HOUSE_ID = "1f99717550c31ae321ca2313edceedcc"


def plan_of(name: str):
    return importlib.import_module(f"services.cpp_planner.algorithms.{name}").plan


def problem_on(free: np.ndarray, start_rc, **kw) -> CoverageProblem:
    sizes = {**PANTHER, **{k: kw.pop(k) for k in list(kw) if k.endswith("_m")}}
    return CoverageProblem(free=free, target=kw.pop("target", free), resolution_m=RES_M,
                           start_rc=start_rc, **sizes, **kw)


def house() -> np.ndarray:
    return houseexpo_free(HOUSE_ID, resolution_m=RES_M)


MAPS = {
    "room": (room, (60.0, 80.0)),
    "l_shape": (l_shape, (180.0, 20.0)),
    "pillar": (pillar_room, (20.0, 30.0)),
    "houseexpo": (house, (60.0, 70.0)),
}


def assert_valid_plan(problem: CoverageProblem, poses: np.ndarray) -> None:
    cf = problem.centre_free
    assert poses.ndim == 2 and poses.shape[1] == 3 and len(poses) >= 2
    px = np.rint(poses[:, :2]).astype(int)
    assert cf[px[:, 0], px[:, 1]].all(), "a pose lies outside centre_free"
    assert g.lines_free(cf, poses[:-1, :2], poses[1:, :2]).all(), "a link leaves centre_free"
    near_cf = cv2.dilate(cf.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    for a, b in zip(px[:-1], px[1:], strict=True):  # independent rasteriser, 1 px tolerance
        line = np.zeros(cf.shape, np.uint8)
        cv2.line(line, (int(a[1]), int(a[0])), (int(b[1]), int(b[0])), 1, 1)
        assert near_cf[line > 0].all()
    assert np.all(np.isfinite(poses[:, 2])) and np.all(np.abs(poses[:, 2]) <= np.pi + 1e-9)


def assert_start_honoured(problem: CoverageProblem, poses: np.ndarray) -> None:
    gap_px = np.hypot(*(poses[0, :2] - np.asarray(problem.start_rc)))
    assert gap_px <= problem.grid_spacing_px, f"first pose {gap_px:.1f} px from the start"


def coverage_of(problem: CoverageProblem, poses: np.ndarray) -> float:
    target = coverable_target(problem)
    reach_px = problem.coverage_radius_m / problem.resolution_m
    swept = swept_coverage(poses, target.shape, radius_px=reach_px)
    return float((swept & target).sum() / target.sum())


@pytest.mark.parametrize("map_name", list(MAPS))
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_plan_is_valid_and_covers(algorithm, map_name):
    make, start = MAPS[map_name]
    problem = problem_on(make(), start)
    poses = plan_of(algorithm)(problem)
    assert_valid_plan(problem, poses)
    assert_start_honoured(problem, poses)
    assert coverage_of(problem, poses) >= 0.99


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_replanning_covers_only_the_remainder(algorithm):
    free = pillar_room()
    target = free.copy()
    target[:, :120] = False  # the left part is already covered
    problem = problem_on(free, (20.0, 30.0), target=target)
    poses = plan_of(algorithm)(problem)
    assert_valid_plan(problem, poses)
    assert coverage_of(problem, poses) >= 0.99
    assert np.median(poses[:, 1]) > 100  # it works where the remainder is


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_typed_errors(algorithm):
    plan = plan_of(algorithm)
    free = room()
    with pytest.raises(NoCoverableArea):
        plan(problem_on(free, (60.0, 80.0), target=np.zeros_like(free)))
    split = free.copy()
    split[:, 70:90] = False
    with pytest.raises(StartUnreachable):
        plan(problem_on(split, (60.0, 80.0)))  # start in the wall between the halves
    with pytest.raises(InvalidRequest):
        plan(problem_on(free, (60.0, 80.0), params={"no_such_parameter": 1.0}))


def test_neural_network_euler_mode_matches_ipa_integration():
    problem = problem_on(room(), (60.0, 80.0), params={"euler_updates_per_move": 100})
    fast = plan_of("neural_network")(problem_on(room(), (60.0, 80.0)))
    euler = plan_of("neural_network")(problem)
    np.testing.assert_allclose(euler, fast, atol=1e-9)


def test_tsp_local_search_beats_nearest_neighbour():
    rng = np.random.default_rng(7)
    pts = rng.random((120, 2)) * 100
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    greedy = nearest_neighbour(dist, 0)
    improved = open_tour(dist, 0, rounds=100)
    assert improved[0] == 0 and sorted(improved.tolist()) == list(range(120))
    assert path_length(dist, improved) < 0.95 * path_length(dist, greedy)


def test_energy_ring_counts_are_the_padded_lattice_counts():
    """``_RingCounts`` per node = the padded (I+2, J+2) count images they replace: visited
    nodes in the 3×3 ring (centre excluded) and 0.72 − 0.09·(ring cells without a node)."""
    from services.cpp_planner.algorithms.energy_functional import _RingCounts

    rng = np.random.default_rng(11)
    for _ in range(20):
        free = rng.random(tuple(int(v) for v in rng.integers(1, 12, 2))) < 0.7
        node_of = np.full(free.shape, -1)
        ij = np.argwhere(free)
        node_of[ij[:, 0], ij[:, 1]] = np.arange(len(ij))
        nodes = g.LatticeNodes(ij.astype(int), ij, node_of, np.full((len(ij), 8), -1),
                               np.ones(len(ij), bool))
        counts = _RingCounts.of(nodes)
        padded = np.pad(free, 1)
        ring = np.ones((3, 3), np.float32)
        ring[1, 1] = 0
        obstacle = cv2.filter2D((~padded).astype(np.float32), -1, ring,
                                borderType=cv2.BORDER_CONSTANT).astype(float)
        visited = np.zeros(padded.shape)
        for k in rng.permutation(len(ij))[: len(ij) // 2].tolist():
            counts.visit(k)
            r, c = ij[k] + 1
            visited[r - 1 : r + 2, c - 1 : c + 2] += 1.0
            visited[r, c] -= 1.0
        rows, cols = ij[:, 0] + 1, ij[:, 1] + 1
        assert counts.n_visited == visited[rows, cols].tolist()
        assert counts.obstacle_term == (0.72 - 0.09 * obstacle[rows, cols]).tolist()
