"""The global planner: routes round a box with clearance, typed outcomes, blocked-path checks,
determinism, and whole-map paths on the indoor world's map and on a generated building."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.fixtures.building_map import BuildingSpec, building_map
from bench.fixtures.navigation import lidar_returns
from common.grid import OCCUPIED_PX, GridSpec, OccupancyMap, polygon_mask
from common.messages import PlanStatus
from services.navigation.costmap import INSCRIBED, Costmap
from services.navigation.global_planner import (
    PlannerConfig,
    first_blocked_segment,
    path_blocked,
    plan,
)
from services.sim.maps import build_map
from services.sim.world import load_world

BOX = [(2.7, 2.7), (3.3, 2.7), (3.3, 3.3), (2.7, 3.3)]  # 0.6 m, centred on the start-goal line
START, GOAL = (1.0, 1.0), (5.0, 5.0)


@pytest.fixture(scope="module")
def indoor() -> OccupancyMap:
    return build_map(load_world("indoor_square"))


def _with(occ: OccupancyMap, *polygons: list[tuple[float, float]]) -> OccupancyMap:
    image = occ.image.copy()
    for poly in polygons:
        image[polygon_mask(occ.spec, poly)] = OCCUPIED_PX
    return OccupancyMap(image, occ.spec, occ.name)


def _seen_box(indoor: OccupancyMap) -> Costmap:
    """The indoor costmap after the sensor saw the box from the start (the obstacle layer)."""
    cm = Costmap(indoor)
    truth = indoor.occupied | polygon_mask(indoor.spec, BOX)
    for k, origin in enumerate([START, GOAL]):
        hits, far = lidar_returns(truth, indoor.spec, origin, n_beams=1440)
        cm.update(hits, origin, float(k), clear_endpoints_in_map=far)
    return cm


def _distance_to_box(points: np.ndarray) -> np.ndarray:
    (x0, y0), (x1, y1) = BOX[0], BOX[2]
    dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0)
    dy = np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0)
    return np.hypot(dx, dy)


def _dense(path: np.ndarray, step_m: float = 0.01) -> np.ndarray:
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step_m))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


def test_a_box_on_the_straight_line_is_routed_round_with_room_to_turn(indoor):
    cm = _seen_box(indoor)
    assert path_blocked(np.array([START, GOAL]), cm)
    result = plan(cm, START, GOAL)
    assert result.status is PlanStatus.OK
    path = result.path_xy_m
    assert np.allclose(path[0], START) and np.allclose(path[-1], GOAL)
    clearance = _distance_to_box(_dense(path)).min()
    assert clearance >= cm.circumscribed_radius_m  # the rectangle may turn anywhere on it
    assert result.length_m < 1.15 * math.dist(START, GOAL)
    assert len(path) <= 5  # line-of-sight segments, not a staircase
    assert first_blocked_segment(path, cm) is None


def test_a_goal_in_an_obstacle_or_too_close_to_one_is_blocked(indoor):
    cm = _seen_box(indoor)
    assert plan(cm, START, (3.0, 3.0)).status is PlanStatus.BLOCKED  # inside the box
    assert plan(cm, START, (3.0, 2.45)).status is PlanStatus.BLOCKED  # 0.25 m from it
    assert plan(cm, START, (3.0, 0.2)).status is PlanStatus.BLOCKED  # 0.2 m from the wall


def test_a_walled_off_goal_is_unreachable(indoor):
    cm = Costmap(_with(indoor, [(3.9, -0.1), (4.1, -0.1), (4.1, 6.1), (3.9, 6.1)]))
    result = plan(cm, START, (5.0, 3.0))
    assert result.status is PlanStatus.UNREACHABLE and len(result.path_xy_m) == 0


def test_off_map_start_or_goal(indoor):
    cm = Costmap(indoor)
    assert plan(cm, START, (9.0, 3.0)).status is PlanStatus.OFF_MAP
    assert plan(cm, (-3.0, 1.0), GOAL).status is PlanStatus.OFF_MAP
    assert plan(cm, START, (math.nan, 1.0)).status is PlanStatus.OFF_MAP


def test_a_start_on_an_obstacle_is_refused_and_a_start_near_a_wall_escapes(indoor):
    cm = Costmap(indoor)
    assert plan(cm, (3.0, -0.1), GOAL).status is PlanStatus.START_BLOCKED
    near_wall = plan(cm, (3.0, 0.25), GOAL)  # inside the INSCRIBED band: drift, not a wall
    assert near_wall.status is PlanStatus.OK


def test_a_path_that_an_obstacle_now_crosses_is_reported_blocked(indoor):
    cm = Costmap(indoor)
    path = plan(cm, START, GOAL).path_xy_m
    assert not path_blocked(path, cm)
    hits, far = lidar_returns(indoor.occupied | polygon_mask(indoor.spec, BOX), indoor.spec, START)
    cm.update(hits, START, 1.0, clear_endpoints_in_map=far)
    assert path_blocked(path, cm)
    assert first_blocked_segment(path, cm) == 0


def test_a_path_grazing_an_obstacle_with_its_side_is_blocked_by_the_rectangle_check():
    """Centre line 0.44 m from a row of obstacle cells: past the inscribed radius (0.40), but
    the rectangle driving along it reaches 0.42 m to the side, and the cells' own half width
    (0.025 m) closes the gap: blocked. At 0.60 m (past the circumscribed radius) it is clear."""
    n = 120
    occ = OccupancyMap(np.full((n, n), 254, np.uint8), GridSpec(0.05, 0.0, 0.0, n, n))
    occ.image[60, 30:90] = OCCUPIED_PX  # a thin wall along y = 2.975 m
    cm = Costmap(occ)
    y_wall = cm.spec.cell_to_world(60, 0)[1]
    graze = np.array([[1.0, y_wall - 0.44], [5.0, y_wall - 0.44]])
    clear = np.array([[1.0, y_wall - 0.60], [5.0, y_wall - 0.60]])
    assert int(cm.costs[cm.spec.world_to_index(3.0, y_wall - 0.44)]) < INSCRIBED
    assert path_blocked(graze, cm) and not path_blocked(clear, cm)


def test_plans_are_deterministic_and_the_window_does_not_change_the_path(indoor):
    wall = [(2.9, -0.1), (3.1, -0.1), (3.1, 4.0), (2.9, 4.0)]  # round its end: a ~9 m path
    cm = Costmap(_with(indoor, wall))
    a = plan(cm, (1.5, 1.0), (4.5, 1.0))
    b = plan(Costmap(_with(indoor, wall)), (1.5, 1.0), (4.5, 1.0))
    whole = plan(cm, (1.5, 1.0), (4.5, 1.0), PlannerConfig(first_margin_m=50.0))
    assert a.status is PlanStatus.OK and a.length_m > 8.0
    assert np.array_equal(a.path_xy_m, b.path_xy_m)
    assert np.array_equal(a.path_xy_m, whole.path_xy_m)


def test_corner_to_corner_on_the_indoor_map(indoor):
    cm = Costmap(indoor)
    result = plan(cm, (0.6, 0.6), (5.4, 5.4))
    assert result.status is PlanStatus.OK
    assert result.length_m == pytest.approx(math.dist((0.6, 0.6), (5.4, 5.4)), rel=0.02)
    assert first_blocked_segment(result.path_xy_m, cm) is None


def test_paths_across_a_generated_building_keep_the_rectangle_off_the_walls():
    image = building_map(BuildingSpec(width_m=20.0, height_m=14.0, seed=2))
    spec = GridSpec(0.05, 0.0, 0.0, image.shape[1], image.shape[0])
    cm = Costmap(OccupancyMap(image, spec, "building"))
    rng = np.random.default_rng(0)
    free = np.argwhere(cm.costs == 0)
    outcomes = []
    for _ in range(12):
        a, b = free[rng.integers(len(free), size=2)]
        start = tuple(float(v) for v in spec.cell_to_world(a[0], a[1]))
        goal = tuple(float(v) for v in spec.cell_to_world(b[0], b[1]))
        result = plan(cm, start, goal)
        outcomes.append(result.status)
        if result.status is PlanStatus.OK:
            assert first_blocked_segment(result.path_xy_m, cm) is None
            rows, cols = spec.world_to_cell(*_dense(result.path_xy_m, 0.025).T)
            cells = cm.costs[np.floor(rows + 0.5).astype(int), np.floor(cols + 0.5).astype(int)]
            assert (cells < INSCRIBED).all()
            assert result.length_m >= math.dist(start, goal) - 1e-9
    assert outcomes.count(PlanStatus.OK) >= 8
    assert set(outcomes) <= {PlanStatus.OK, PlanStatus.UNREACHABLE}
