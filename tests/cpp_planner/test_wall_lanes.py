"""The wall-lane finishing pass: lanes hug every straight wall at the clearance, every pose's
footprint is free, entries and exits can turn, and what the lanes sweep is the wall band."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from planner_maps import houseexpo_free

from common import messages as m
from common.grid import GridSpec, encode_png
from services.cpp_planner import algorithms
from services.cpp_planner.handler import HandlerConfig, handle
from services.cpp_planner.problem import CoverageProblem, InvalidRequest, NoCoverableArea
from services.cpp_planner.wall_lanes import WallLaneParams, find_lanes, plan

RES = 0.05
LENGTH, WIDTH = 0.80, 0.84  # the Panther's footprint
CLEARANCE = WallLaneParams().clearance_m


def square_room() -> np.ndarray:
    """indoor_square's grid: 6 m × 6 m of free cells inside 0.5 m of wall."""
    free = np.zeros((140, 140), bool)
    free[10:130, 10:130] = True
    return free


def problem(free: np.ndarray, target: np.ndarray | None = None, start=(70.0, 70.0),
            **kw) -> CoverageProblem:
    return CoverageProblem(free=free, target=free.copy() if target is None else target,
                           resolution_m=RES, robot_radius_m=math.hypot(0.4, 0.42),
                           coverage_radius_m=0.4, start_rc=start, footprint_length_m=LENGTH,
                           footprint_width_m=WIDTH, **kw)


def footprint_mask(shape, row, col, yaw, half_len_px, half_wid_px) -> np.ndarray:
    """Pixels under a rectangle at (row, col) heading map-frame ``yaw`` (+col = 0, −row = π/2)."""
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.array([[half_len_px, half_wid_px], [-half_len_px, half_wid_px],
                        [-half_len_px, -half_wid_px], [half_len_px, -half_wid_px]])
    cols = col + corners[:, 0] * c - corners[:, 1] * s
    rows = row - (corners[:, 0] * s + corners[:, 1] * c)
    mask = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(mask, np.round(np.stack([cols, rows], 1)).astype(np.int32), 1)
    return mask > 0


def lane_blocks(poses: np.ndarray) -> list[np.ndarray]:
    """The six-pose drives [E, M, A, B, M2, X]: runs of poses with one heading."""
    blocks, run = [], [poses[0]]
    for pose in poses[1:]:
        if abs(math.remainder(pose[2] - run[-1][2], 2 * math.pi)) < 1e-9:
            run.append(pose)
        else:
            blocks.append(np.array(run))
            run = [pose]
    blocks.append(np.array(run))
    return [b for b in blocks if len(b) == 6]


def test_a_square_room_gets_one_lane_per_wall_at_the_clearance():
    free = square_room()
    poses = plan(problem(free))
    assert np.allclose(poses[0, :2], (70.0, 70.0))  # starts where the robot is
    blocks = lane_blocks(poses)
    assert len(blocks) == 4
    gaps = []
    for block in blocks:
        on_lane = block[1:5]  # M, A, B, M2 share one row (or column) of the rotated grid
        yaw = block[0, 2]
        across = np.array([math.cos(yaw), math.sin(yaw)])  # (row, col) unit across the lane
        offsets = on_lane[:, :2] @ across
        assert np.ptp(offsets) < 1e-6
        # the side's distance to the nearer wall face (faces at 9.5 and 129.5 px)
        centre = float(np.mean(on_lane[:, :2] @ np.abs(across)))
        gaps.append(min(centre - 9.5, 129.5 - centre) * RES - WIDTH / 2)
    assert np.allclose(gaps, CLEARANCE, atol=1e-6)


def test_every_pose_keeps_the_footprint_free_and_entries_can_turn():
    free = square_room()
    p = problem(free)
    poses = plan(p)
    grown = CLEARANCE - 0.01  # the lanes sit at the clearance: grown by a bit less stays free
    for row, col, yaw in poses:
        under = footprint_mask(free.shape, row, col, yaw, (LENGTH / 2 + grown) / RES,
                               (WIDTH / 2 + grown) / RES)
        assert free[under].all(), (row, col, yaw)
    for block in lane_blocks(poses):
        for row, col, _ in (block[0], block[-1]):  # E and X: the robot turns there
            assert p.centre_free[int(round(row)), int(round(col))]


def test_the_lanes_sweep_the_band_no_turning_circle_reaches():
    from common.footprint import paint_sweep
    from common.robot import PANTHER

    free = square_room()
    poses = plan(problem(free))
    spec = GridSpec(RES, 0.0, 0.0, free.shape[1], free.shape[0])
    covered = np.zeros(free.shape, np.uint8)
    x, y = spec.cell_to_world(poses[:, 0], poses[:, 1])
    world = np.stack([x, y, poses[:, 2]], 1)
    for a, b in zip(world[:-1], world[1:], strict=True):
        paint_sweep(covered, spec, PANTHER, tuple(a), tuple(b))
    dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    band = free & (dist <= 0.18 / RES)  # the 0.16 m band outside turning reach, and a bit
    missed = band & (covered == 0)
    assert missed.sum() <= 4  # at most the four corner cells a rectangle cannot reach
    assert covered[band].mean() > 0.99


def test_a_target_away_from_the_walls_needs_no_lanes():
    free = square_room()
    target = np.zeros_like(free)
    target[60:80, 60:80] = True
    with pytest.raises(NoCoverableArea):
        plan(problem(free, target))


def test_the_footprint_is_required():
    free = square_room()
    p = CoverageProblem(free=free, target=free, resolution_m=RES, robot_radius_m=0.58,
                        coverage_radius_m=0.4, start_rc=(70.0, 70.0))
    with pytest.raises(InvalidRequest, match="footprint"):
        plan(p)


def test_find_lanes_sets_rows_and_ends_to_sub_pixel():
    free = square_room()
    lanes = find_lanes(free, 8.7, 9.1, min_length_px=20)
    assert len(lanes) == 2  # along the columns: the top and bottom walls
    top = min(lanes, key=lambda lane: lane.row)
    assert top.wall_side == -1 and top.row - 9.5 == pytest.approx(9.1)
    assert top.col_lo - 9.5 == pytest.approx(8.7) and 129.5 - top.col_hi == pytest.approx(8.7)


def test_wall_lanes_is_a_finishing_pass_not_a_seventh_planner():
    assert "wall_lanes" not in algorithms.names()
    assert algorithms.get("wall_lanes") is plan


def request(free: np.ndarray, **kw) -> m.CoveragePlanRequest:
    args = dict(stamp=1.0, free_png=encode_png(free), resolution_m=RES, origin_x_m=0.0,
                origin_y_m=0.0, robot_radius_m=0.58, coverage_radius_m=0.4, start_x_m=3.5,
                start_y_m=3.5, algorithm="wall_lanes", footprint_length_m=LENGTH,
                footprint_width_m=WIDTH)
    args.update(kw)
    return m.CoveragePlanRequest(**args)


def test_the_queryable_handler_plans_wall_lanes_and_refuses_them_without_a_footprint():
    free = square_room()
    reply = handle(request(free), HandlerConfig())
    assert reply.ok, reply.message
    assert len(reply.poses) >= 24
    bad = handle(request(free, footprint_length_m=0.0), HandlerConfig())
    assert bad.code == "INVALID_REQUEST" and "footprint" in bad.message
    # the band is what the disc model calls uncoverable: it is still planned for
    band = free & (cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5) <= 3)
    reply = handle(request(free, target_png=encode_png(band)), HandlerConfig())
    assert reply.ok, reply.message


def test_a_houseexpo_plan_gets_lanes_with_free_footprints():
    free = houseexpo_free("1f99717550c31ae321ca2313edceedcc", resolution_m=RES)
    p = problem(free, start=(0.0, 0.0))
    centre = np.argwhere(p.centre_free)
    mid = centre[len(centre) // 2]
    p = problem(free, start=(float(mid[0]), float(mid[1])))
    poses = plan(p)
    assert len(lane_blocks(poses)) >= 2
    for row, col, yaw in poses:
        under = footprint_mask(free.shape, row, col, yaw, LENGTH / 2 / RES, WIDTH / 2 / RES)
        assert free[under].all(), (row, col, yaw)
