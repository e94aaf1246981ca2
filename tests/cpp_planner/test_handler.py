"""The planner service's request handling: typed errors, start snapping, map-frame poses."""

from __future__ import annotations

import numpy as np
import pytest

from common import messages as m
from common.grid import GridSpec, encode_png
from services.cpp_planner.handler import HandlerConfig, handle

CFG = HandlerConfig()


def room(h: int = 80, w: int = 100) -> np.ndarray:
    free = np.zeros((h, w), bool)
    free[5:-5, 5:-5] = True
    return free


def request(free: np.ndarray, **kw) -> m.CoveragePlanRequest:
    args = dict(stamp=1.0, free_png=encode_png(free), resolution_m=0.05, origin_x_m=-1.0,
                origin_y_m=2.0, robot_radius_m=0.58, coverage_radius_m=0.4, start_x_m=0.5,
                start_y_m=3.5, algorithm="boustrophedon")
    args.update(kw)
    return m.CoveragePlanRequest(**args)


def test_a_plan_comes_back_in_the_map_frame_inside_the_room():
    free = room()
    reply = handle(request(free), CFG)
    assert reply.ok, reply.message
    spec = GridSpec(0.05, -1.0, 2.0, free.shape[1], free.shape[0])
    for x, y, _ in reply.poses:
        r, c = spec.world_to_index(x, y)
        assert free[r, c]
    assert reply.stats["n_poses"] == len(reply.poses)


@pytest.mark.parametrize(("kwargs", "code"), [
    ({"algorithm": "teleport"}, "UNKNOWN_ALGORITHM"),
    ({"free_png": b"not a png"}, "INVALID_REQUEST"),
    ({"coverage_radius_m": 0.9}, "INVALID_REQUEST"),
    ({"start_x_m": 50.0}, "START_UNREACHABLE"),
    ({"free_png": encode_png(np.zeros((80, 100), bool))}, "NO_COVERABLE_AREA"),
    ({"target_png": encode_png(np.zeros((80, 100), bool))}, "NO_COVERABLE_AREA"),
    ({"target_png": encode_png(np.ones((10, 10), bool))}, "INVALID_REQUEST"),
])
def test_bad_requests_get_typed_errors(kwargs, code):
    reply = handle(request(room(), **kwargs), CFG)
    assert reply.code == code, reply.message
    assert reply.message and len(reply.poses) == 0


def test_a_start_inside_an_obstacle_is_snapped_and_said_so():
    reply = handle(request(room(), start_x_m=-0.9, start_y_m=2.1), CFG)  # in the border wall
    assert reply.ok and "snapped" in reply.message


def test_an_oversized_map_is_refused_before_planning():
    reply = handle(request(np.ones((10_001, 8), bool)), CFG)
    assert reply.code == "INVALID_REQUEST" and "10000" in reply.message
