"""Plan smoothing: on every planner's plan of a real map it keeps coverage (measured with the
metric), keeps every pose and link in ``centre_free`` and turns less; hand-made plans show a
zig-zag and a straight run simplified, and a shortcut through an obstacle or past coverage
not taken; the request's ``smooth=False`` returns the planner's own plan."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import msgpack
import numpy as np
import pytest

from common import messages as m
from common.grid import encode_png
from services.cpp_planner import algorithms, maps, plan_cli, smoothing
from services.cpp_planner.geometry import poses_from_points
from services.cpp_planner.handler import HandlerConfig, build_problem, handle, smoothing_params
from services.cpp_planner.map_correction import correct_free_space
from services.cpp_planner.metrics import plan_metrics, swept_disc_mask
from services.cpp_planner.problem import CoverageProblem
from services.cpp_planner.selection import start_cell
from services.cpp_planner.smoothing import Smoothed, SmoothingParams, smooth_plan

HOUSEEXPO = Path(__file__).resolve().parents[1] / "data" / "houseexpo" / "json_original"
HOUSE_MAP = HOUSEEXPO / "1f99717550c31ae321ca2313edceedcc.json"  # 6.3 m x 4.7 m, two rooms
RES = 0.05
CFG = HandlerConfig()
LOOSE = SmoothingParams(max_loss_pct=0.0, max_deviation_px=math.inf, max_link_px=math.inf)


@pytest.fixture(scope="module")
def house() -> CoverageProblem:
    """The benchmark's problem on one HouseExpo plan at 0.05 m/px (``bench/cpp_planner.py``)."""
    grid = maps.load_map(HOUSE_MAP, resolution_m=RES)
    free = correct_free_space(grid.free, closing_neighborhood_size=2)
    return CoverageProblem(free=free, target=free, resolution_m=RES, robot_radius_m=0.3,
                           coverage_radius_m=0.3,
                           start_rc=start_cell(free, robot_radius_px=0.3 / RES))


@pytest.fixture(scope="module")
def plans(house) -> dict[str, tuple[np.ndarray, Smoothed]]:
    """Each planner's plan of ``house`` and its smoothing with the service's limits."""
    params = smoothing_params(house, CFG)
    return {name: (raw := algorithms.get(name)(house), smooth_plan(house, raw, params))
            for name in algorithms.names()}


@pytest.mark.parametrize("name", algorithms.names())
def test_a_smoothed_plan_covers_as_much_stays_free_and_turns_less(house, plans, name):
    raw, smoothed = plans[name]
    before = plan_metrics(house, raw, time_s=0.0)
    after = plan_metrics(house, smoothed.poses, time_s=0.0)
    assert after.coverage_path_pct >= before.coverage_path_pct - CFG.smooth_max_loss_pct - 1e-9
    assert smoothed.coverage_before_pct == pytest.approx(before.coverage_path_pct, abs=1e-9)
    assert smoothed.coverage_after_pct == pytest.approx(after.coverage_path_pct, abs=1e-9)
    assert not smoothed.is_rolled_back
    assert after.n_poses_outside == 0 and after.n_links_blocked == 0
    assert after.rotation_rad < (0.5 if name == "grid_tsp" else 0.95) * before.rotation_rad
    assert after.path_length_m <= before.path_length_m + 1e-6
    assert np.array_equal(smoothed.poses[[0, -1], :2], raw[[0, -1], :2])


@pytest.mark.parametrize("name", algorithms.names())
def test_a_smoothed_plan_keeps_its_shape_and_its_new_links_short(house, plans, name):
    raw, smoothed = plans[name]
    params = smoothing_params(house, CFG)
    path = smoothed.poses[:, :2]
    assert _distances_to_path(raw[:, :2], path).max() <= params.max_deviation_px + 1e-6
    raw_links = {(tuple(a), tuple(b)) for a, b in zip(raw[:-1, :2], raw[1:, :2], strict=True)}
    new = [np.hypot(*(b - a)) for a, b in zip(path[:-1], path[1:], strict=True)
           if (tuple(a), tuple(b)) not in raw_links]
    assert max(new, default=0.0) <= params.max_link_px + 1e-6


def test_a_zig_zag_becomes_a_straight_run():
    free = _room(100, 200)
    cols = np.arange(20.0, 181.0, 10.0)  # 17 waypoints, 0.1 m either side of row 50
    rows = np.where(np.arange(len(cols)) % 2 == 1, 52.0, 48.0)
    rows[[0, -1]] = 50.0
    target = np.zeros_like(free)
    target[46:55, 20:181] = True  # what a straight run along row 50 covers
    smoothed = smooth_plan(_problem(free, target), _poses(rows, cols), _params(max_link_px=1e9))
    assert smoothed.rotation_before_rad > 10.0
    assert smoothed.rotation_after_rad == 0.0
    assert smoothed.poses[:, :2].tolist() == [[50.0, 20.0], [50.0, 180.0]]
    assert smoothed.coverage_after_pct == 100.0 > smoothed.coverage_before_pct


def test_a_straight_run_keeps_only_its_ends_and_the_spacing_waypoints():
    free = _room(120, 120)
    steps = np.arange(0.0, 81.0, 4.0)  # 21 waypoints 4 px apart on a diagonal
    smoothed = smooth_plan(_problem(free, free.copy()), _poses(20.0 + steps, 20.0 + steps),
                           _params(max_link_px=30.0))
    poses = smoothed.poses
    assert len(poses) == math.ceil(80 * math.sqrt(2) / 30) + 1 == 5
    assert smoothed.rotation_before_rad == smoothed.rotation_after_rad == 0.0
    assert np.allclose(np.diff(poses[:, :2], axis=0), 20.0)  # evenly spaced, on the diagonal


def test_a_shortcut_through_an_obstacle_is_not_taken():
    free = _room(100, 100)
    rows, cols = np.array([20.0, 80.0, 80.0]), np.array([20.0, 20.0, 80.0])  # round a pillar
    target = np.zeros_like(free)
    target[18:23, 18:23] = True  # the start's cells only: the detour serves no coverage
    open_room = smooth_plan(_problem(free, target), _poses(rows, cols), LOOSE)
    free[40:60, 40:60] = False  # the pillar on the diagonal
    walled = smooth_plan(_problem(free, target), _poses(rows, cols), LOOSE)
    assert len(open_room.poses) == 2
    assert walled.poses[:, :2].tolist() == [[20.0, 20.0], [80.0, 20.0], [80.0, 80.0]]


def test_a_turn_that_covers_the_target_is_kept_within_the_loss_allowed():
    free = _room(100, 200)
    rows = np.array([50.0, 50.0, 53.0, 50.0, 50.0])
    cols = np.array([20.0, 80.0, 100.0, 120.0, 180.0])
    target = np.zeros_like(free)
    target[46:55, 20:181] = True  # what a straight run along row 50 covers
    target[55:58, 97:104] = True  # and a patch only the bump at (53, 100) reaches
    problem = _problem(free, target)
    strict = smooth_plan(problem, _poses(rows, cols), _params(max_link_px=1e9))
    loose = smooth_plan(problem, _poses(rows, cols), _params(max_link_px=1e9, max_loss_pct=5.0))
    assert [53.0, 100.0] in strict.poses[:, :2].tolist()
    assert strict.coverage_after_pct >= strict.coverage_before_pct
    assert loose.poses[:, :2].tolist() == [[50.0, 20.0], [50.0, 180.0]]
    covered = swept_disc_mask(free.shape, loose.poses[:, :2], radius_px=4.0, is_swept=True)
    assert not covered[55:58, 97:104].any()


def test_a_smoothed_plan_that_measures_short_of_the_coverage_is_rolled_back(monkeypatch):
    free = _room(100, 200)
    rows, cols = np.array([50.0, 50.0, 53.0, 50.0]), np.array([20.0, 80.0, 100.0, 180.0])
    target = np.zeros_like(free)
    target[55:58, 97:104] = True  # only the bump at (53, 100) reaches it
    monkeypatch.setattr(smoothing, "simplify", lambda points, **_: [0, len(points) - 1])
    smoothed = smooth_plan(_problem(free, target), _poses(rows, cols), _params(max_link_px=1e9))
    assert smoothed.is_rolled_back and smoothed.stats()["smooth_rolled_back"] == 1.0
    assert np.array_equal(smoothed.poses, _poses(rows, cols))
    assert smoothed.coverage_after_pct == smoothed.coverage_before_pct > 0


def test_the_planner_smooths_unless_the_request_says_not_to():
    free = np.zeros((140, 140), bool)
    free[10:130, 10:130] = True  # indoor_square: 6 m x 6 m inside 0.5 m of wall
    req = m.CoveragePlanRequest(stamp=1.0, free_png=encode_png(free), resolution_m=RES,
                                origin_x_m=-0.5, origin_y_m=-0.5, robot_radius_m=0.58,
                                coverage_radius_m=0.4, start_x_m=1.0, start_y_m=1.0,
                                algorithm="grid_tsp")
    smoothed = handle(req, CFG)
    raw = handle(dataclasses.replace(req, smooth=False), CFG)
    assert smoothed.ok and raw.ok
    problem, spec, _ = build_problem(req, CFG)
    own = algorithms.get("grid_tsp")(problem)
    assert np.array_equal(raw.poses, np.column_stack([*spec.cell_to_world(own[:, 0], own[:, 1]),
                                                      own[:, 2]]))
    assert not any(key.startswith("smooth") for key in raw.stats)
    assert smoothed.stats["smooth_poses_before"] == len(raw.poses) > len(smoothed.poses)
    assert smoothed.stats["smooth_rotation_after_rad"] < 0.7 * smoothed.stats[
        "smooth_rotation_before_rad"]
    assert smoothed.stats["smooth_coverage_after_pct"] >= smoothed.stats[
        "smooth_coverage_before_pct"] - CFG.smooth_max_loss_pct


def test_a_request_without_the_flag_is_smoothed_and_the_flag_travels():
    body = msgpack.unpackb(m.encode(m.CoveragePlanRequest(stamp=1.0)))
    del body["smooth"]  # a sender from before the flag
    assert m.decode(msgpack.packb(body), m.CoveragePlanRequest).smooth is True
    off = m.decode(m.encode(m.CoveragePlanRequest(stamp=1.0, smooth=False)), m.CoveragePlanRequest)
    assert off.smooth is False


def test_plan_cli_smooths_unless_no_smooth(capsys):
    argv = ["--map", str(HOUSE_MAP), "--algorithm", "contour_lines", "--resolution", str(RES),
            "--json"]
    replies = []
    for extra in ([], ["--no-smooth"]):
        assert plan_cli.main(argv + extra) == 0
        replies.append(json.loads(capsys.readouterr().out.strip().splitlines()[-1]))
    smoothed, raw = replies
    assert "smooth_poses_before" not in raw["stats"]
    assert smoothed["stats"]["smooth_poses_before"] == len(raw["poses"]) > len(smoothed["poses"])
    assert smoothed["stats"]["rotation_rad"] < raw["stats"]["rotation_rad"]


def _room(h: int, w: int) -> np.ndarray:
    free = np.zeros((h, w), bool)
    free[2:-2, 2:-2] = True
    return free


def _problem(free: np.ndarray, target: np.ndarray) -> CoverageProblem:
    """0.05 m/px, robot radius 0.4 m (8 px), coverage radius 0.2 m (4 px)."""
    return CoverageProblem(free=free, target=target, resolution_m=RES, robot_radius_m=0.4,
                           coverage_radius_m=0.2, start_rc=(20.0, 20.0))


def _params(*, max_link_px: float, max_loss_pct: float = 0.0) -> SmoothingParams:
    return SmoothingParams(max_loss_pct=max_loss_pct, max_deviation_px=4.0,
                           max_link_px=max_link_px)


def _poses(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    return poses_from_points(np.column_stack([rows, cols]))


def _distances_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline ``path``."""
    a, b = path[:-1][None], path[1:][None]
    d = b - a
    t = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * d), axis=-1).min(axis=1)
