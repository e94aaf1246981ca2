"""Boustrophedon planner: cells, ordering, and whole plans on rooms and a HouseExpo plan."""

from __future__ import annotations

import numpy as np
import pytest
from panther_plans import HOUSEEXPO, HOUSEEXPO_ID, RES_M, assert_valid_plan, problem, room

from services.cpp_planner.algorithms import boustrophedon as b
from services.cpp_planner.maps import load_map
from services.cpp_planner.metrics import plan_metrics
from services.cpp_planner.problem import (
    InvalidRequest,
    NoCoverableArea,
    StartUnreachable,
)


def houseexpo_free() -> np.ndarray:
    return load_map(HOUSEEXPO / "json_original" / f"{HOUSEEXPO_ID}.json", resolution_m=RES_M).free


@pytest.mark.parametrize("kind", ["plain", "L", "pillar"])
def test_rooms_are_covered_along_valid_links(kind):
    prob = problem(room(kind))
    assert_valid_plan(prob, b.plan(prob), min_coverage_pct=99.0)


def test_houseexpo_plan_is_covered_from_a_start_in_a_corner():
    free = houseexpo_free()
    corner = np.argwhere(problem(free).centre_free)[0]  # top-most, then left-most centre cell
    prob = problem(free, start_rc=(float(corner[0]), float(corner[1])))
    assert_valid_plan(prob, b.plan(prob), min_coverage_pct=99.0)


def test_lanes_are_at_most_one_grid_spacing_apart_and_poses_not_every_pixel():
    prob = problem(room("plain"))
    poses = b.plan(prob)
    steps_m = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) * RES_M
    assert steps_m.max() <= 1.0 + 1e-6
    metrics = plan_metrics(prob, poses, time_s=0.0)
    assert metrics.n_poses < metrics.path_length_m / 0.4  # not a pose per pixel


def test_replanning_a_small_patch_gives_a_short_plan_that_covers_it():
    free = room("plain")
    patch = np.zeros_like(free)
    patch[85:105, 85:105] = True  # 1 m × 1 m in the far corner from the start
    prob = problem(free, target=patch, start_rc=(20.0, 20.0))
    poses = b.plan(prob)
    metrics = assert_valid_plan(prob, poses, min_coverage_pct=99.0)
    full = plan_metrics(problem(free, start_rc=(20.0, 20.0)),
                        b.plan(problem(free, start_rc=(20.0, 20.0))), time_s=0.0)
    assert metrics.path_length_m < 0.3 * full.path_length_m
    assert metrics.path_length_m < 12.0


def test_decomposition_splits_around_a_pillar_and_at_an_inner_corner():
    square = np.zeros((60, 60), bool)
    square[5:55, 5:55] = True
    assert b.decompose_cells(square, max_jump_px=5).max() == 1
    pillar = square.copy()
    pillar[25:35, 25:35] = False
    cells = b.decompose_cells(pillar, max_jump_px=5)
    assert cells.max() == 4  # above, left, right, below
    assert cells[30, 10] != cells[30, 50] and cells[10, 30] != cells[50, 30]
    ell = square.copy()
    ell[5:30, 30:55] = False
    cells = b.decompose_cells(ell, max_jump_px=5)
    assert cells.max() == 2 and cells[10, 10] != cells[40, 50]


def test_small_cells_merge_into_their_largest_neighbour():
    labels = np.zeros((40, 40), np.int32)
    labels[0:20, 0:40] = 1  # 800 px
    labels[20:22, 0:40] = 2  # thin: 2 px high
    labels[22:40, 0:10] = 3  # 180 px
    merged = b.merge_small_cells(labels, min_area_px=100.0, min_width_px=5.0)
    assert merged.max() == 2
    assert merged[21, 5] == merged[5, 5]  # the thin strip joined the big cell, not cell 3
    assert merged[30, 5] != merged[5, 5]


def test_open_tour_keeps_its_first_node_and_removes_a_crossing():
    xy = np.array([[0, 0], [0, 1], [0, 3], [0, 2], [0, 4]], float)
    dist = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    assert b.open_tour(dist, first=0) == [0, 1, 3, 2, 4]
    assert b.open_tour(dist, first=4)[0] == 4


def test_left_to_right_order_sorts_cells_by_x():
    def sweep(x):
        lane = [[np.array([[0.0, x], [0.0, x + 1]])]]
        return b.CellSweep(lane, np.array([0, int(x)]), float(x))

    sweeps = [sweep(30.0), sweep(10.0), sweep(20.0)]
    order = b.visiting_order(sweeps, scope=None, order=b.LEFT_TO_RIGHT)  # type: ignore[arg-type]
    assert order == [1, 2, 0]


def test_left_to_right_order_plans_valid_paths_too():
    prob = problem(room("pillar"), cell_visiting_order=2)
    assert_valid_plan(prob, b.plan(prob), min_coverage_pct=99.0)


def test_failures_raise_the_contract_errors():
    free = room("plain")
    with pytest.raises(NoCoverableArea):
        b.plan(problem(free, target=np.zeros_like(free)))
    two_rooms = free.copy()
    two_rooms[:, 60:63] = False
    target = two_rooms.copy()
    target[:, :60] = False
    with pytest.raises(StartUnreachable):
        b.plan(problem(two_rooms, target=target, start_rc=(60.0, 20.0)))
    with pytest.raises(InvalidRequest):
        b.plan(problem(free, cell_visiting_order=3))
    with pytest.raises(InvalidRequest):
        b.plan(problem(free, no_such_parameter=1.0))


def test_split_long_links_keeps_the_path_and_bounds_the_steps():
    path = np.array([[0.0, 0.0], [0.0, 5.0], [30.0, 5.0], [30.0, 6.0]])
    split = b.split_long_links(path, max_step_px=7.0)
    assert np.all(np.linalg.norm(np.diff(split, axis=0), axis=1) <= 7.0 + 1e-9)
    assert all(any(np.allclose(p, q) for q in split) for p in path)  # every original point kept
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert np.isclose(np.linalg.norm(np.diff(split, axis=0), axis=1).sum(), length)
    assert len(split) == 4 + 4  # the 30 px link in five pieces


@pytest.mark.parametrize("kind", ["pillar", "L"])
def test_corners_chosen_together_never_lengthen_the_links(kind):
    """``best_corners`` (dynamic programming over each cell's four ways in) gives links from
    the start and between cells no longer in total than entering each cell at its nearest
    corner, the zig-zags being the same lanes either way."""
    from services.cpp_planner.geometry import RotatedGrid, main_direction_rad

    prob = problem(room(kind))
    params = b.BoustrophedonParams()
    scope = b.SweepScope.of(prob)
    rotated = RotatedGrid.of(scope.region, main_direction_rad(prob.free,
                                                               resolution_m=prob.resolution_m))
    cells = b.decompose_cells(rotated.mask, max_jump_px=prob.grid_spacing_px / 2)
    sweeps = b.cell_sweeps(cells, rotated=rotated, scope=scope, spacing_px=prob.grid_spacing_px,
                           max_step_px=params.max_pose_spacing_m / prob.resolution_m)
    assert len(sweeps) >= 2
    order = [sweeps[k] for k in b.visiting_order(sweeps, scope=scope, order=b.TOUR)]

    def length(points: np.ndarray) -> float:
        return float(sum(scope.paths.distance(p, q)
                         for p, q in zip(points[:-1], points[1:], strict=True)))

    greedy = b.chain_sweeps(order, start_rc=scope.start_rc)
    chosen = b.chain_sweeps(order, start_rc=scope.start_rc, paths=scope.paths)
    assert np.allclose(chosen[0], scope.start_rc) and len(chosen) == len(greedy)
    assert length(chosen) <= length(greedy) + 1e-6
