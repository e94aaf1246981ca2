"""The layered costmap: static layer, marking, ray-traced clearing, mark ages, rectangle inflation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.fixtures.navigation import lidar_returns
from common.grid import FREE_PX, OCCUPIED_PX, UNKNOWN_PX, GridSpec, OccupancyMap, decode_png, polygon_mask
from common.robot import PANTHER
from services.navigation.costmap import (
    FREE,
    INSCRIBED,
    LETHAL,
    UNKNOWN,
    Costmap,
    CostmapConfig,
    base_to_map,
)
from services.sim.maps import build_map
from services.sim.world import load_world

BOX = [(2.7, 2.7), (3.3, 2.7), (3.3, 3.3), (2.7, 3.3)]  # 0.6 m box in the room's middle
SENSOR = (1.0, 1.0)


@pytest.fixture(scope="module")
def indoor() -> OccupancyMap:
    return build_map(load_world("indoor_square"))


def _room(size_m: float = 6.0, res: float = 0.05) -> OccupancyMap:
    """A free square with nothing in it (no walls: the grid's edge is not an obstacle)."""
    n = round(size_m / res)
    return OccupancyMap(np.full((n, n), FREE_PX, np.uint8), GridSpec(res, 0.0, 0.0, n, n))


def test_static_layer_walls_are_lethal_unknown_stays_unknown_open_floor_is_free(indoor):
    cm = Costmap(indoor)
    assert (cm.costs[indoor.occupied] == LETHAL).all()
    assert (cm.costs[~(indoor.free | indoor.occupied)] == UNKNOWN).all()
    assert cm.costs[indoor.spec.world_to_index(3.0, 3.0)] == FREE
    assert cm.costs[indoor.spec.world_to_index(3.0, 0.3)] == INSCRIBED  # 0.3 m from the wall


def test_inflation_follows_the_rectangle_inscribed_and_circumscribed_radii():
    occ = _room()
    occ.image[60, 60] = OCCUPIED_PX
    cm = Costmap(occ)
    rows, cols = np.mgrid[0:occ.spec.height, 0:occ.spec.width]
    d = np.hypot(rows - 60, cols - 60) * occ.spec.resolution_m
    assert cm.inscribed_radius_m == pytest.approx(0.40)
    assert cm.circumscribed_radius_m == pytest.approx(math.hypot(0.40, 0.42))
    assert (cm.costs[d == 0] == LETHAL).all()
    assert (cm.costs[(d > 0) & (d <= 0.40)] == INSCRIBED).all()
    band = (d > 0.40) & (d <= cm.circumscribed_radius_m)
    assert ((cm.costs[band] >= cm.circumscribed_cost) & (cm.costs[band] < INSCRIBED)).all()
    assert (cm.costs[(d > cm.circumscribed_radius_m) & (d <= 1.0)] < cm.circumscribed_cost).all()
    assert (cm.costs[(d > 0.40) & (d <= 1.0)] >= 1).all()
    assert (cm.costs[d > 1.0 + 1e-9] == FREE).all()
    order = np.argsort(d.ravel())
    assert (np.diff(cm.costs.ravel()[order].astype(int)) <= 0).all()  # falls with distance


def test_inscribed_means_every_heading_hits_and_below_circumscribed_no_heading_does():
    """The radii's meaning for the 0.80 x 0.84 m rectangle, checked on the footprint itself."""
    corners = PANTHER.corners_base()
    for d, hits_always, hits_ever in ((0.39, True, True), (0.50, False, True), (0.60, False, False)):
        hits = []
        for yaw in np.linspace(0, 2 * math.pi, 360, endpoint=False):
            # obstacle at distance d along +x of the map, robot at the origin with heading yaw
            c, s = math.cos(-yaw), math.sin(-yaw)
            xb, yb = c * d, s * d
            hits.append(abs(xb) <= corners[0, 0] and abs(yb) <= corners[0, 1])
        assert all(hits) == hits_always and any(hits) == hits_ever


def test_a_hit_marks_its_cell_and_hits_beyond_the_marking_range_do_not():
    cm = Costmap(_room())
    cm.update(np.array([[3.0, 2.0], [3.0, 6.9]]), (3.0, 1.0), 1.0)
    assert cm.obstacles()[cm.spec.world_to_index(3.0, 2.0)]
    assert cm.costs[cm.spec.world_to_index(3.0, 2.0)] == LETHAL
    assert cm.obstacles().sum() == 1  # (3.0, 6.9) is 5.9 m away: beyond obstacle_max_range_m


def test_an_obstacle_that_moves_away_is_cleared_by_the_rays_through_its_cells(indoor):
    spec = indoor.spec
    box = polygon_mask(spec, BOX)
    cm = Costmap(indoor)
    hits, far = lidar_returns(indoor.occupied | box, spec, SENSOR, n_beams=2000)
    cm.update(hits, SENSOR, 0.0, clear_endpoints_in_map=far)
    assert (cm.obstacles() & box).sum() > 10  # its faces that the sensor sees
    assert cm.costs[spec.world_to_index(2.6, 2.6)] == INSCRIBED
    hits, far = lidar_returns(indoor.occupied, spec, SENSOR, n_beams=2000)
    cm.update(hits, SENSOR, 1.0, clear_endpoints_in_map=far)
    assert not (cm.obstacles() & box).any()
    assert cm.costs[spec.world_to_index(2.6, 2.6)] == FREE
    assert (cm.costs[indoor.occupied] == LETHAL).all()  # a ray never clears a mapped wall


def test_no_return_beams_clear_but_do_not_mark():
    cm = Costmap(_room())
    cm.update(np.array([[3.0, 3.0]]), (1.0, 1.0), 0.0)
    assert cm.obstacles().sum() == 1
    cm.update(np.zeros((0, 2)), (1.0, 1.0), 1.0, clear_endpoints_in_map=np.array([[4.5, 4.5]]))
    assert cm.obstacles().sum() == 0


def test_a_mark_keeps_its_first_stamp_and_persists_until_a_ray_clears_it():
    cm = Costmap(_room())
    a, b = np.array([[3.0, 3.0]]), np.array([[3.0, 4.0]])
    cm.update(a, (3.0, 1.0), 10.0)
    cm.update(b, (1.0, 4.0), 11.0)  # a ray that misses a: a stays
    cm.update(a, (1.0, 3.2), 12.5)  # seen again: its age runs from 10 s
    aged = cm.persistent_obstacles(2.0)
    assert aged[cm.spec.world_to_index(3.0, 3.0)] and not aged[cm.spec.world_to_index(3.0, 4.0)]
    assert cm.persistent_obstacles(0.0).sum() == 2
    cm.clear_obstacles()
    assert not cm.obstacles().any() and (cm.costs == FREE).all()


def test_persistent_obstacles_leave_out_the_mapped_walls(indoor):
    cm = Costmap(indoor)
    hits, far = lidar_returns(indoor.occupied, indoor.spec, SENSOR)
    cm.update(hits, SENSOR, 0.0, clear_endpoints_in_map=far)
    cm.update(hits, SENSOR, 5.0, clear_endpoints_in_map=far)
    assert cm.obstacles().any() and not cm.persistent_obstacles(1.0).any()


def test_windowed_updates_give_the_costs_of_a_map_built_with_those_obstacles(indoor):
    spec = indoor.spec
    box = polygon_mask(spec, BOX) | polygon_mask(spec, [(4.6, 1.0), (5.0, 1.0), (5.0, 1.3), (4.6, 1.3)])
    cm = Costmap(indoor)
    rng = np.random.default_rng(0)
    for k, origin in enumerate([(1.0, 1.0), (1.0, 5.0), (5.0, 5.0), (2.0, 3.0)]):
        hits, far = lidar_returns(indoor.occupied | box, spec, origin, n_beams=1500)
        cm.update(hits + rng.normal(0, 0.01, hits.shape), origin, float(k),
                  clear_endpoints_in_map=far)
    image = indoor.image.copy()
    image[cm.obstacles()] = OCCUPIED_PX
    assert np.array_equal(cm.costs, Costmap(OccupancyMap(image, spec)).costs)


def test_unknown_cells_a_ray_crosses_become_known_floor():
    occ = _room()
    occ.image[:, 80:] = UNKNOWN_PX
    cm = Costmap(occ)
    cell = cm.spec.world_to_index(4.5, 3.0)
    assert cm.costs[cell] == UNKNOWN
    fan = np.linspace(-0.6, 0.6, 400)
    ends = np.stack([2.0 + 3.5 * np.cos(fan), 3.0 + 3.5 * np.sin(fan)], axis=1)
    cm.update(np.zeros((0, 2)), (2.0, 3.0), 0.0, clear_endpoints_in_map=ends)
    assert cm.costs[cell] < INSCRIBED


def test_costs_png_round_trips_and_bad_input_is_refused(indoor):
    cm = Costmap(indoor)
    assert np.array_equal(decode_png(cm.costs_png()), cm.costs)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        cm.update(np.zeros((3, 3)), SENSOR, 0.0)
    with pytest.raises(ValueError, match="not finite"):
        cm.update(np.zeros((0, 2)), SENSOR, math.nan)
    with pytest.raises(ValueError):
        CostmapConfig(obstacle_max_range_m=6.0, raytrace_max_range_m=5.0)


def test_base_to_map_applies_the_robot_pose():
    pts = base_to_map(np.array([[1.0, 0.0], [0.0, 2.0]]), 1.0, 2.0, math.pi / 2)
    assert np.allclose(pts, [[1.0, 3.0], [-1.0, 2.0]])
