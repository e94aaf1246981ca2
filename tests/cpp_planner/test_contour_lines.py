"""Contour-line planner: iso-distance tracks, their order, whole plans on rooms and HouseExpo."""

from __future__ import annotations

import numpy as np
import pytest
from panther_plans import HOUSEEXPO, HOUSEEXPO_ID, RES_M, assert_valid_plan, problem, room

from services.cpp_planner.algorithms import contour_lines as cl
from services.cpp_planner.geometry import start_pixel
from services.cpp_planner.maps import load_map
from services.cpp_planner.metrics import plan_metrics
from services.cpp_planner.problem import InvalidRequest, NoCoverableArea


@pytest.mark.parametrize("kind", ["plain", "L", "pillar"])
def test_rooms_are_covered_along_valid_links(kind):
    prob = problem(room(kind))
    assert_valid_plan(prob, cl.plan(prob), min_coverage_pct=99.0)


def test_houseexpo_plan_is_covered_from_the_given_start():
    free = load_map(HOUSEEXPO / "json_original" / f"{HOUSEEXPO_ID}.json", resolution_m=RES_M).free
    for start in np.argwhere(problem(free).centre_free)[[0, -1]]:
        prob = problem(free, start_rc=(float(start[0]), float(start[1])))
        assert_valid_plan(prob, cl.plan(prob), min_coverage_pct=99.0)


def test_first_track_follows_the_walls_and_tracks_are_one_spacing_apart():
    prob = problem(room("plain"))
    spacing_px = prob.grid_spacing_px
    scope = cl.SweepScope.of(prob)
    tracks = cl.contour_tracks(scope, spacing_px=spacing_px, reach_px=8.0, tolerance_px=1.0,
                               max_step_px=20.0)
    rows, cols = np.nonzero(prob.centre_free)
    outer = max(tracks, key=len)
    assert outer[:, 0].min() == rows.min() and outer[:, 1].max() == cols.max()
    sizes = sorted(np.ptp(t[:, 0]) for t in tracks)[::-1]
    assert np.allclose(np.diff(sizes[:3]), -2 * spacing_px, atol=2.5)  # nested squares
    assert all(np.hypot(*np.diff(t, axis=0).T).max() <= 20.0 + 1e-9 for t in tracks)


def test_plan_starts_at_the_track_nearest_the_robot():
    free = room("plain")
    for start in [(20.0, 20.0), (100.0, 100.0), (60.0, 60.0)]:
        prob = problem(free, start_rc=start)
        poses = cl.plan(prob)
        assert np.allclose(poses[0, :2], start_pixel(prob))
        assert np.hypot(*(poses[1, :2] - poses[0, :2])) < prob.grid_spacing_px


def test_replanning_a_small_patch_gives_a_short_plan_that_covers_it():
    free = room("plain")
    patch = np.zeros_like(free)
    patch[85:105, 85:105] = True
    prob = problem(free, target=patch, start_rc=(20.0, 20.0))
    metrics = assert_valid_plan(prob, cl.plan(prob), min_coverage_pct=99.0)
    whole = problem(free, start_rc=(20.0, 20.0))
    assert metrics.path_length_m < 0.3 * plan_metrics(whole, cl.plan(whole), time_s=0).path_length_m


def test_failures_raise_the_contract_errors():
    free = room("plain")
    with pytest.raises(NoCoverableArea):
        cl.plan(problem(free, target=np.zeros_like(free)))
    with pytest.raises(InvalidRequest):
        cl.plan(problem(free, max_pose_spacing_m=0.0))
    with pytest.raises(InvalidRequest):
        cl.plan(problem(free, cell_visiting_order=1))
