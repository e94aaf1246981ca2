"""Room for a corner's arc: the footprint, heading along the arc, keeps its margin from
everything the map does not show as free (the map's edge included) and stays inside the area."""

from __future__ import annotations

import numpy as np

from common import fillet
from common.grid import FREE_PX, GridSpec, OccupancyMap
from common.mapclient import KnownMap
from services.executive.turns import ArcRoom

SPEC = GridSpec(0.05, 0.0, 0.0, 120, 120)  # 6 m x 6 m, all free: its edge is the wall


def known() -> KnownMap:
    return KnownMap(OccupancyMap(np.full((120, 120), FREE_PX, np.uint8), SPEC),
                    np.ones((120, 120), bool))


def u_turn_arcs(end_y_m: float) -> list[np.ndarray]:
    """The two quarter-turn arcs of a boustrophedon lane end: up x = 2.0, across 0.55 m, down."""
    a, b = np.array([2.0, end_y_m]), np.array([2.55, end_y_m])
    return [fillet.fillet_poses(np.array([2.0, 1.0]), a, b),
            fillet.fillet_poses(a, b, np.array([2.55, 1.0]))]


def test_a_lane_end_at_the_turning_radius_has_room_and_one_nearer_the_wall_has_not():
    room = ArcRoom.of(known(), None)
    # the coverage planners' lane ends: 0.575 m from the wall (the in-place turning radius)
    assert all(room.fits(arc) for arc in u_turn_arcs(6.0 - 0.575))
    # 0.45 m: across, the rectangle's side would come within 3 cm of the wall
    assert not any(room.fits(arc) for arc in u_turn_arcs(6.0 - 0.45))
    assert not room.fits(np.zeros((0, 3)))


def test_the_area_bounds_the_room_when_the_virtual_boundary_is_on():
    region = np.zeros((120, 120), bool)
    region[:, :50] = True  # the west 2.5 m (columns are x)
    assert not any(ArcRoom.of(known(), region).fits(arc) for arc in u_turn_arcs(4.0))
    assert all(ArcRoom.of(known(), None).fits(arc) for arc in u_turn_arcs(4.0))
