"""The turning space where corners may be arcs: the map's free cells a circumscribed disc (plus
a margin) away from anything not free, the map's edge included, and inside the area."""

from __future__ import annotations

import numpy as np

from common import fillet
from common.grid import FREE_PX, GridSpec, OccupancyMap
from common.mapclient import KnownMap
from services.executive.turns import TurningSpace

SPEC = GridSpec(0.05, 0.0, 0.0, 120, 120)  # 6 m x 6 m, all free: its edge is the wall


def known() -> KnownMap:
    return KnownMap(OccupancyMap(np.full((120, 120), FREE_PX, np.uint8), SPEC),
                    np.ones((120, 120), bool))


def test_the_turning_space_keeps_the_radius_and_margin_from_the_map_s_edge():
    space = TurningSpace.of(known(), None, robot_radius_m=0.58, margin_m=0.03)
    assert space.holds(np.array([[3.0, 3.0], [0.62, 3.0], [3.0, 5.38]]))
    assert not space.holds(np.array([[3.0, 3.0], [0.58, 3.0]]))  # 0.58 m from the west edge
    assert not space.holds(np.array([[3.0, 6.5]]))  # off the map
    assert not space.holds(np.zeros((0, 2)))


def test_an_area_shrinks_it_and_a_corner_s_arc_is_checked_whole():
    region = np.zeros((120, 120), bool)
    region[:, :60] = True  # the west half (columns are x)
    space = TurningSpace.of(known(), region, robot_radius_m=0.58)
    assert space.holds(np.array([[2.0, 3.0]])) and not space.holds(np.array([[2.6, 3.0]]))
    # a quarter turn at (2.2, 4.0), north then east: the arc ends 0.3 m on, 0.5 m from the
    # area's edge, inside the disc's 0.61 m
    arc = fillet.fillet(np.array([2.2, 2.0]), np.array([2.2, 4.0]), np.array([4.2, 4.0]))
    assert len(arc) >= 3 and np.allclose(arc[0], (2.2, 3.7)) and np.allclose(arc[-1], (2.5, 4.0))
    assert not space.holds(arc) and TurningSpace.of(known(), None, robot_radius_m=0.58).holds(arc)
