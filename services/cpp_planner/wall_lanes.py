"""Wall lanes: a finishing pass that brings a rectangular robot's side along every straight wall.

Every coverage planner here keeps the robot centre where it can turn on the spot (free space
eroded by the circumscribed radius, 0.58 m for a Panther), so a band along each wall stays
uncovered: the footprint's side never comes closer than 0.58 − 0.42 = 0.16 m, about 4 % of a
6 m × 6 m room. Driving straight, a rectangle needs only its half-width beside it. A wall lane
runs parallel to a straight wall with the footprint ``clearance_m`` from it, from one end of the
wall to the other. Nowhere on it can the robot turn, so each lane is driven as

    E ⟶ M ⟶⟶⟶⟶⟶⟶ A      forward: an S-curve from turning space onto the lane, on to one end
    B ⟵⟵⟵⟵⟵⟵⟵⟵⟵⟵ A      reverse: straight back along the whole lane to the other end
    B ⟶ M2 ⟶ X          forward: back to the middle, an S-curve out into turning space

E and X lie in turning space (``problem.centre_free``); M, A, B and M2 on the lane, all with the
lane's heading. The executive sends A and B as wall-end goals (B is a reverse goal), so the
pass needs a local planner that reverses.

Lanes are searched along the free space's main direction (ipa's room rotation) and the
direction normal to it: in the rotated grid, a lane is a maximal run of one row of
rectangle-admissible centres (the footprint grown by ``clearance_m`` fits at the lane's heading)
whose neighbour row toward the wall is not admissible. Its row is then set to sub-pixel so the
side sits exactly ``clearance_m`` from the wall face, and likewise a lane end that meets a wall
ahead. A lane is kept when it is at least ``min_lane_length_m`` long, an S-curve that stays free
(checked with the rotated rectangle along it) connects it to turning space within
``max_merge_offset_m``, and its sweep touches at least ``min_gain_m2`` of the target. Lanes are
visited greedily, nearest entry first, joined by grid paths through turning space.

Pure; pixels in image convention; yaw is the map-frame heading (see ``common.grid``). Poses of
this pass do NOT lie in ``centre_free`` (that is the point): each lies where the footprint at its
heading is free, and consecutive poses are joined by a straight slide or an S-curve that is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from services.cpp_planner.geometry import (
    GridPaths,
    RotatedGrid,
    main_direction_rad,
    params_from,
    poses_from_points,
    start_pixel,
)
from services.cpp_planner.problem import (
    CoverageProblem,
    InvalidRequest,
    NoCoverableArea,
    erode_disk,
)


@dataclass(frozen=True)
class WallLaneParams:
    clearance_m: float = 0.045  # gap between the footprint's side and the wall on a lane
    merge_length_m: float = 1.2  # length along the lane of the S-curves onto and off it
    max_merge_offset_m: float = 0.5  # farthest the turning space may lie from the lane
    merge_clearance_m: float = 0.015  # gap the footprint keeps on the S-curves
    merge_decay_m: float = 0.45  # the S-curves' offset decays as exp(−distance / this) (> half length)
    min_lane_length_m: float = 1.5  # centre travel along a lane; shorter walls get no lane
    min_gain_m2: float = 0.05  # a lane must touch this much target
    turn_margin_m: float = 0.03  # entries and exits keep this beyond the in-place turning circle


@dataclass(frozen=True)
class Lane:
    """One wall lane in a rotated grid: a row (sub-pixel), its column ends, the wall's side."""

    row: float
    col_lo: float
    col_hi: float
    wall_side: int  # −1: the wall is at smaller rows (above), +1: at larger rows (below)


def plan(problem: CoverageProblem) -> np.ndarray:
    """The wall-lane pass for ``problem`` ((N, 3) [row, col, yaw]); NoCoverableArea when no lane
    would touch the target."""
    if problem.footprint_length_m <= 0 or problem.footprint_width_m <= 0:
        raise InvalidRequest("wall_lanes needs the robot's footprint (footprint_length_m, "
                             "footprint_width_m)")
    params = params_from(WallLaneParams, problem.params)
    start = start_pixel(problem)
    turn_paths = GridPaths(problem.centre_free)  # links between lanes
    axis = main_direction_rad(problem.free, resolution_m=problem.resolution_m)
    options: list[list[tuple[np.ndarray, np.ndarray]]] = []  # per lane: (points, yaws) both ways
    for heading in (axis, axis + math.pi / 2):
        options.extend(_lanes_along(problem, heading, params))
    if not options:
        raise NoCoverableArea("no straight wall has a wall lane that would touch the target")
    return _tour(start, options, turn_paths)


def _lanes_along(problem: CoverageProblem, heading: float,
                 params: WallLaneParams) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """Lanes parallel to map direction ``heading``: per lane, its two drives (points in the
    original grid, yaws), one toward each end first."""
    res = problem.resolution_m
    grid = RotatedGrid.of(problem.free, heading)
    free = grid.mask
    target = grid.warp(problem.target)
    # turning space measured from the wall faces (centre_free measures to obstacle pixel centres)
    turn = grid.warp(erode_disk(problem.free, (problem.robot_radius_m + params.turn_margin_m) / res
                                + 0.5))
    half_len = problem.footprint_length_m / 2 / res
    half_wid = problem.footprint_width_m / 2 / res
    clearance = params.clearance_m / res
    out = []
    for lane in find_lanes(free, half_len + clearance, half_wid + clearance,
                           min_length_px=params.min_lane_length_m / res):
        if _gain_px(lane, target, half_len, half_wid) * res * res < params.min_gain_m2:
            continue
        drives = []
        for direction in (-1, +1):
            points = _drive(lane, direction, free, turn, half_len, half_wid, params, res)
            if points is not None:
                yaw = heading if direction > 0 else heading + math.pi
                drives.append((grid.to_original(points), np.full(len(points), _wrap(yaw))))
        if drives:
            out.append(drives)
    return out


def find_lanes(free: np.ndarray, half_len_px: float, half_wid_px: float, *,
               min_length_px: float) -> list[Lane]:
    """Lanes along the columns of ``free`` for a rectangle of half-extents (along columns,
    along rows) that already include the clearance."""
    k_row, k_col = int(math.floor(half_wid_px)), int(math.floor(half_len_px))
    kernel = np.ones((2 * k_row + 1, 2 * k_col + 1), np.uint8)
    fits = cv2.erode(free.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT,
                     borderValue=0) > 0
    row_shift = half_wid_px - k_row - 0.5  # boundary cell → the row at exactly half_wid_px
    col_shift = half_len_px - k_col - 0.5
    lanes = []
    for side in (-1, +1):
        toward_wall = np.zeros_like(fits)  # the neighbour row toward the wall fits too
        if side < 0:
            toward_wall[1:] = fits[:-1]
        else:
            toward_wall[:-1] = fits[1:]
        edge = fits & ~toward_wall
        for r, lo, hi in _runs(edge):
            # an end where the rectangle meets a wall ahead moves to the exact clearance
            lo_f = lo + col_shift if lo == 0 or not fits[r, lo - 1] else float(lo)
            hi_f = hi - col_shift if hi + 1 >= fits.shape[1] or not fits[r, hi + 1] else float(hi)
            if hi_f - lo_f >= min_length_px:
                lanes.append(Lane(r - side * row_shift, lo_f, hi_f, side))
    return lanes


def _runs(mask: np.ndarray) -> list[tuple[int, int, int]]:
    """(row, first col, last col) of every maximal run of True along the rows."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), np.int8)
    padded[:, 1:-1] = mask
    steps = np.diff(padded, axis=1)
    starts, ends = np.argwhere(steps == 1), np.argwhere(steps == -1)
    return [(int(r), int(c0), int(c1) - 1) for (r, c0), (_, c1) in zip(starts, ends, strict=True)]


def _gain_px(lane: Lane, target: np.ndarray, half_len: float, half_wid: float) -> int:
    """Target pixels the footprint touches sliding along the lane from end to end."""
    r0, r1 = math.floor(lane.row - half_wid + 0.5), math.ceil(lane.row + half_wid - 0.5)
    c0, c1 = math.floor(lane.col_lo - half_len + 0.5), math.ceil(lane.col_hi + half_len - 0.5)
    h, w = target.shape
    return int(target[max(r0, 0):min(r1, h - 1) + 1, max(c0, 0):min(c1, w - 1) + 1].sum())


def _drive(lane: Lane, direction: int, free: np.ndarray, turn: np.ndarray, half_len: float,
           half_wid: float, params: WallLaneParams, res: float) -> np.ndarray | None:
    """[E, M, A, B, M2, X] (rotated (row, col)) driving toward the ``direction`` end first;
    None when no free S-curve joins the lane to turning space."""
    merge = params.merge_length_m / res
    if lane.col_hi - lane.col_lo < merge:
        return None
    mid = (lane.col_lo + lane.col_hi) / 2
    c_in = mid - direction * merge / 2  # the entry curve ends at c_in + direction·merge
    first, last = (lane.col_hi, lane.col_lo) if direction > 0 else (lane.col_lo, lane.col_hi)
    interior = -lane.wall_side  # rows grow away from the wall this way
    grown_len = half_len + params.merge_clearance_m / res
    grown_wid = half_wid + params.merge_clearance_m / res
    decay = params.merge_decay_m / res
    for offset in np.arange(1.0, params.max_merge_offset_m / res + 1e-9, 1.0):
        entry = (lane.row + interior * offset, c_in)
        exit_ = (lane.row + interior * offset, c_in + direction * merge)
        if not (_inside(turn, entry) and _inside(turn, exit_)):
            continue
        on_lane_in = (lane.row, c_in + direction * merge)
        on_lane_out = (lane.row, c_in)
        if _merge_free(free, on_lane_in, entry, grown_len, grown_wid, decay) and \
                _merge_free(free, on_lane_out, exit_, grown_len, grown_wid, decay):
            return np.array([entry, on_lane_in, (lane.row, first), (lane.row, last),
                             on_lane_out, exit_], float)
    return None


def _merge_free(free: np.ndarray, on_lane: tuple[float, float], off_lane: tuple[float, float],
                half_len: float, half_wid: float, decay_px: float, *, samples: int = 12) -> bool:
    """Whether a rectangle stays on free pixels along the merge between a lane point and a point
    off it (both headed along the columns): the lateral offset decays exponentially toward the
    lane, so the heading is parallel to the wall where the wall is near. (The heading error is
    offset / decay; with decay > half length the slanted rectangle's corner never gains on the
    wall.)"""
    length = off_lane[1] - on_lane[1]
    shift = off_lane[0] - on_lane[0]
    s = np.linspace(0.0, 1.0, samples) * abs(length)  # distance from the lane point
    floor = math.exp(-abs(length) / decay_px)
    grow = np.exp((s - abs(length)) / decay_px)  # floor at the lane point, 1 at the other
    rows = on_lane[0] + shift * (grow - floor) / (1 - floor)
    cols = on_lane[1] + np.sign(length) * s
    slope = shift * grow / decay_px / (1 - floor) * np.sign(length)  # d row / d col
    # the rectangle is the same turned by π: the direction of travel does not matter
    return all(_rectangle_free(free, r, c, th, half_len, half_wid)
               for r, c, th in zip(rows, cols, np.arctan(slope), strict=True))


def _rectangle_free(free: np.ndarray, row: float, col: float, angle: float, half_len: float,
                    half_wid: float) -> bool:
    """Whether every pixel under the rectangle (centre, rotation ``angle`` from +col toward
    +row, half-extents along its own axes) is free."""
    c, s = math.cos(angle), math.sin(angle)
    corners = np.array([[half_len, half_wid], [-half_len, half_wid], [-half_len, -half_wid],
                        [half_len, -half_wid]])
    cols = col + corners[:, 0] * c - corners[:, 1] * s
    rows = row + corners[:, 0] * s + corners[:, 1] * c
    r0, r1 = math.floor(rows.min()) - 1, math.ceil(rows.max()) + 1
    c0, c1 = math.floor(cols.min()) - 1, math.ceil(cols.max()) + 1
    h, w = free.shape
    if r0 < 0 or c0 < 0 or r1 >= h or c1 >= w:
        return False
    patch = np.zeros((r1 - r0 + 1, c1 - c0 + 1), np.uint8)
    polygon = np.round(np.stack([cols - c0, rows - r0], axis=1)).astype(np.int32)
    cv2.fillConvexPoly(patch, polygon, 1)
    return bool(np.all(free[r0:r1 + 1, c0:c1 + 1][patch > 0]))


def _inside(mask: np.ndarray, rc: tuple[float, float]) -> bool:
    r, c = int(round(rc[0])), int(round(rc[1]))
    return 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1] and bool(mask[r, c])


def _tour(start: np.ndarray, options: list[list[tuple[np.ndarray, np.ndarray]]],
          paths: GridPaths) -> np.ndarray:
    """Greedy: from the start, the lane drive with the nearest reachable entry next; joined by
    grid paths through turning space. (N, 3) [row, col, yaw]."""
    here = start.astype(float)
    out = [np.array([[here[0], here[1], 0.0]])]
    todo = list(range(len(options)))
    while todo:
        best = None
        for i in todo:
            for points, yaws in options[i]:
                d = float(np.hypot(*(points[0] - here)))
                if best is None or d < best[0]:
                    best = (d, i, points, yaws)
        assert best is not None
        _, i, points, yaws = best
        todo.remove(i)
        link = paths.path(here, points[0])
        if link is None:
            continue  # its entry is in another piece of turning space
        if len(link) > 2:
            out.append(poses_from_points(link)[1:-1])
        out.append(np.column_stack([points, yaws]))
        here = points[-1]
    poses = np.concatenate(out)
    if len(poses) == 1:
        raise NoCoverableArea("no wall lane is reachable from the start")
    return poses


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
