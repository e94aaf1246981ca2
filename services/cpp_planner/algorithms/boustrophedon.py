"""Boustrophedon coverage path: Choset's cellular decomposition, then one zig-zag per cell.

Sources: H. Choset, "Coverage of known spaces: the boustrophedon cellular decomposition",
Autonomous Robots 9(3), 2000; pipeline and defaults of ipa320/ipa_coverage_planning
``BoustrophedonExplorer`` (Bormann et al., "Indoor coverage path planning: survey,
implementation, analysis", ICRA 2018; read at noetic_dev f8a1dae).

All geometry is in pixels of the problem grid, (row, col) image convention.

1. Sweep region: the cells of ``centre_free`` within the coverage radius of the coverable target,
   in the connected piece of ``centre_free`` nearest the start.
2. The region is rotated so that the room's main wall direction runs along the rows.
3. A row sweep finds Choset's critical points: a cell ends wherever the free runs of two
   consecutive rows stop continuing one-to-one (a run appears, ends, splits or merges).
4. Cells with an area below ``min_cell_area_m2`` or a bounding box thinner than
   ``min_cell_width`` (= half grid spacing + 2·grid_obstacle_offset, as ipa) merge into their
   largest neighbour.
5. Each cell is swept by lanes (rows of the rotated map) at most one grid spacing
   (coverage_radius·√2, ipa) apart, in zig-zag, entered at one of its four corners.
6. Cells are visited along an open tour (nearest neighbour + 2-opt over grid-path distances
   between cell centres) that starts in the cell holding the start, or left to right; the
   corners are chosen together for the shortest links (``best_corners``).
7. Every link that would leave ``centre_free`` follows a grid path; target cells that the
   swept footprint still misses (the wall band between lane ends, slivers between lanes in
   non-convex merged cells) get one extra pose each, inserted where it lengthens the path
   least (``insert_rounds`` rounds, re-measured each time), then out-and-back excursions for
   what is left; long links are split to the lanes' pose spacing.

Defects of ipa fixed here:
- ipa joins consecutive cells with straight segments that may cross walls (its issue #38);
  here every link follows a grid path inside ``centre_free``.
- ipa's "left to right" order (cell_visiting_order 2) sorts cell centres by y; here by x
  (the column of the rotated map).
- ipa's tour uses the start cell only as the TSP's first node of a closed tour; here the order is
  an open tour from the start cell, improved by 2-opt, and it is the default (ipa's cfg/code
  default 1; its shipped yaml picks 2).
- ipa emits a pose every path_eps pixels; here poses are at most ``max_pose_spacing_m``
  apart (the local planner drives between them).
- ipa's lanes are one grid spacing (coverage_radius·√2, the side of the square inside the
  coverage disc) apart; ``lane_spacing_m`` sets another, e.g. just under 2·coverage_radius for
  a footprint that works while it drives (mowing, cleaning): about 25 % fewer lanes.
- ipa also erodes each cell by grid_obstacle_offset; ``centre_free`` already keeps the robot
  clear, and a further erosion would leave coverable target uncovered, so the offset only
  widens ``min_cell_width`` here.
Not reproduced: the per-cell re-rotation, thin-wall correction and max_deviation_from_track
(ipa yaml 0 = off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from services.cpp_planner.geometry import (
    GridPaths,
    RotatedGrid,
    checked_target,
    connect,
    insert_cheapest,
    lines_free,
    main_direction_rad,
    params_from,
    poses_from_points,
    start_pixel,
)
from services.cpp_planner.metrics import stamp_segment, swept_disc_mask
from services.cpp_planner.problem import CoverageProblem, InvalidRequest, StartUnreachable

LEFT_TO_RIGHT = 2
TOUR = 1


@dataclass(frozen=True)
class BoustrophedonParams:
    """Optional parameters (``problem.params`` keys), defaults from ipa's shipped yaml."""

    min_cell_area_m2: float = 0.5  # ipa min_cell_area 200 px² at ipa's 0.05 m/px
    grid_obstacle_offset_m: float = 0.251  # ipa yaml; here it only widens min_cell_width
    cell_visiting_order: int = TOUR  # 1 = tour from the start cell, 2 = left to right (by x)
    max_pose_spacing_m: float = 1.0  # ours; ipa emits a pose every path_eps = 6 px
    min_leftover_area_m2: float = 0.005  # ours: smaller missed target slivers get no excursion
    lane_spacing_m: float = 0.0  # 0 = ipa's grid spacing, coverage_radius·√2 (see plan())
    insert_rounds: int = 3  # ours: rounds of sliver points inserted before the excursions

    def __post_init__(self) -> None:
        if self.cell_visiting_order not in (TOUR, LEFT_TO_RIGHT):
            raise InvalidRequest("cell_visiting_order must be 1 (tour) or 2 (left to right)")
        sizes = (self.min_cell_area_m2, self.grid_obstacle_offset_m, self.min_leftover_area_m2)
        if not all(v >= 0 for v in sizes):
            raise InvalidRequest("areas and offsets must be >= 0")
        if not self.max_pose_spacing_m > 0:
            raise InvalidRequest("max_pose_spacing_m must be > 0")
        if self.lane_spacing_m < 0 or self.insert_rounds < 0:
            raise InvalidRequest("lane_spacing_m and insert_rounds must be >= 0")


def plan(problem: CoverageProblem) -> np.ndarray:
    """(N, 3) poses [row, col, yaw_rad] that sweep the coverable target in boustrophedon lanes."""
    params = params_from(BoustrophedonParams, problem.params)
    scope = SweepScope.of(problem)
    spacing_px = problem.grid_spacing_px
    angle_rad = main_direction_rad(problem.free, resolution_m=problem.resolution_m)
    rotated = RotatedGrid.of(scope.region, angle_rad)
    cells = merge_small_cells(
        decompose_cells(rotated.mask, max_jump_px=spacing_px / 2),
        min_area_px=params.min_cell_area_m2 / problem.resolution_m**2,
        min_width_px=spacing_px / 2 + 2 * params.grid_obstacle_offset_m / problem.resolution_m,
    )
    max_step_px = params.max_pose_spacing_m / problem.resolution_m
    lane_px = params.lane_spacing_m / problem.resolution_m or spacing_px
    sweeps = cell_sweeps(cells, rotated=rotated, scope=scope, spacing_px=lane_px,
                         max_step_px=max_step_px)
    order = visiting_order(sweeps, scope=scope, order=params.cell_visiting_order)
    points = connect(chain_sweeps([sweeps[k] for k in order], start_rc=scope.start_rc,
                                  paths=scope.paths), scope.paths)
    min_leftover_px = params.min_leftover_area_m2 / problem.resolution_m**2
    covered = cover_leftovers(points, scope=scope, min_area_px=min_leftover_px,
                              insert_rounds=params.insert_rounds)
    # the added points are rounded to pixels (one may round off the mask beside a link that
    # grazes a corner: it is left out), and the links are checked (and repaired) once more
    split = np.rint(split_long_links(covered, max_step_px=max_step_px))
    rows, cols = split.astype(int).T
    on_mask = scope.paths.mask[rows, cols]
    on_mask[0] = True  # the start: the centre_free cell nearest the requested start
    split = split[on_mask]
    return poses_from_points(repair_links(drop_repeats(split), scope.paths))


@dataclass(frozen=True)
class SweepScope:
    """Where a coverage path may run and what it must cover, for one problem (pixels)."""

    region: np.ndarray  # bool (H, W): centre cells within reach of the target, in the start's piece
    target: np.ndarray  # bool (H, W): coverable target cells that some region cell reaches
    nearest_rc: np.ndarray  # int (2, H, W): the nearest region cell of every cell
    start_rc: np.ndarray  # int (2,): the centre_free cell nearest the start
    paths: GridPaths  # on centre_free
    reach_px: float  # coverage radius

    @classmethod
    def of(cls, problem: CoverageProblem) -> SweepScope:
        """Raises InvalidRequest, NoCoverableArea or StartUnreachable as the contract says."""
        coverable = checked_target(problem)
        start_rc = start_pixel(problem)
        paths = GridPaths(problem.centre_free)
        piece = paths.labels == paths.labels[start_rc[0], start_rc[1]]
        reach_px = problem.coverage_radius_px
        region = piece & (distance_to(coverable) <= reach_px)
        target = coverable & (distance_to(region) <= reach_px)
        if not target.any():
            raise StartUnreachable("no coverable target cell can be reached from the start")
        _, nearest_rc = ndimage.distance_transform_edt(~region, return_indices=True)
        return cls(region, target, nearest_rc, start_rc, paths, reach_px)

    def snap(self, rc: np.ndarray) -> np.ndarray:
        """Round (N, 2) points to cells and move those outside the region onto it."""
        h, w = self.region.shape
        cells = np.rint(rc).astype(np.int64)
        cells[:, 0] = np.clip(cells[:, 0], 0, h - 1)
        cells[:, 1] = np.clip(cells[:, 1], 0, w - 1)
        return self.nearest_rc[:, cells[:, 0], cells[:, 1]].T


def distance_to(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance (px) of every cell to the nearest cell of ``mask`` (0 inside)."""
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def decompose_cells(mask: np.ndarray, *, max_jump_px: float) -> np.ndarray:
    """Choset cells of a top-to-bottom row sweep: int32 labels, 0 outside, 1..K inside.

    A run (maximal horizontal stretch of ``mask``) continues the cell of the run above it when
    the two touch each other and nothing else (no critical point between the rows) and neither
    end moves by more than ``max_jump_px``. The jump test is ours: it cuts at a wall that faces
    the lanes (the inner corner of an L), which would otherwise get no lane along it.
    """
    labels = np.zeros(mask.shape, np.int32)
    above = np.empty((0, 3), np.int64)  # (first_col, last_col, label) of the previous row
    n_cells = 0
    for row, runs in enumerate(row_runs(mask)):
        touch = (runs[:, None, 0] <= above[None, :, 1]) & (above[None, :, 0] <= runs[:, None, 1])
        below_count = touch.sum(axis=0)
        run_labels = np.empty(len(runs), np.int64)
        for i, (first, last) in enumerate(runs):
            (parents,) = np.nonzero(touch[i])
            if len(parents) == 1 and below_count[parents[0]] == 1:
                jump = np.abs(above[parents[0], :2] - (first, last)).max()
                run_labels[i] = above[parents[0], 2] if jump <= max_jump_px else 0
            if run_labels[i] <= 0 or len(parents) != 1 or below_count[parents[0]] != 1:
                n_cells += 1
                run_labels[i] = n_cells
            labels[row, first : last + 1] = run_labels[i]
        above = np.column_stack([runs, run_labels])
    return labels


def row_runs(mask: np.ndarray) -> list[np.ndarray]:
    """Per row, an (n, 2) int array of [first_col, last_col] of each run of True cells."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), np.int8)
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1)
    start_rows, start_cols = np.nonzero(step == 1)
    _, end_cols = np.nonzero(step == -1)
    runs = np.column_stack([start_cols, end_cols - 1])
    bounds = np.searchsorted(start_rows, np.arange(mask.shape[0] + 1))
    return [runs[bounds[r] : bounds[r + 1]] for r in range(mask.shape[0])]


def merge_small_cells(labels: np.ndarray, *, min_area_px: float, min_width_px: float) -> np.ndarray:
    """Merge every cell that is too small or too thin into its largest neighbour (ipa).

    Smallest first; a merged cell's area and bounding box grow, so it may stop being small.
    Returns labels renumbered 1..K.
    """
    n = int(labels.max())
    area = np.bincount(labels.ravel(), minlength=n + 1).astype(float)
    boxes = {k + 1: box_of(s) for k, s in enumerate(ndimage.find_objects(labels)) if s is not None}
    neighbours = cell_neighbours(labels)
    owner = np.arange(n + 1)

    def too_small(k: int) -> bool:
        top, left, bottom, right = boxes[k]
        thin = min(bottom - top + 1, right - left + 1) < min_width_px
        return bool(neighbours[k]) and (area[k] < min_area_px or thin)

    small = [k for k in boxes if too_small(k)]
    while small:
        cell = min(small, key=lambda k: area[k])
        into = max(neighbours[cell], key=lambda k: area[k])
        area[into] += area[cell]
        boxes[into] = union_box(boxes[into], boxes.pop(cell))
        for other in neighbours.pop(cell):
            neighbours[other].discard(cell)
            if other != into:
                neighbours[other].add(into)
                neighbours[into].add(other)
        owner[owner == cell] = into
        small = [k for k in boxes if too_small(k)]
    renumber = np.zeros(n + 1, np.int32)
    renumber[sorted(boxes)] = np.arange(1, len(boxes) + 1)
    return renumber[owner][labels]


def box_of(slices: tuple[slice, slice]) -> tuple[int, int, int, int]:
    """(top, left, bottom, right) inclusive pixel bounds of a find_objects slice pair."""
    return slices[0].start, slices[1].start, slices[0].stop - 1, slices[1].stop - 1


def union_box(a: tuple[int, int, int, int], b: tuple[int, int, int, int]):
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def cell_neighbours(labels: np.ndarray) -> dict[int, set[int]]:
    """Cells that touch across a row boundary (runs of one row never touch sideways)."""
    upper, lower = labels[:-1].ravel(), labels[1:].ravel()
    seam = (upper > 0) & (lower > 0) & (upper != lower)
    neighbours: dict[int, set[int]] = {k: set() for k in range(1, int(labels.max()) + 1)}
    for a, b in set(zip(upper[seam].tolist(), lower[seam].tolist(), strict=True)):
        neighbours[a].add(b)
        neighbours[b].add(a)
    return neighbours


@dataclass(frozen=True)
class CellSweep:
    """One cell's lanes in the original grid, top to bottom and left to right (rotated frame)."""

    lanes: list[list[np.ndarray]]  # per lane row: the row's runs, each an (M, 2) rc polyline
    centre_rc: np.ndarray  # (2,) a region cell near the cell's centroid
    centre_x: float  # column of the centroid in the rotated frame (left-to-right key)

    def corners(self) -> list[tuple[bool, bool, np.ndarray]]:
        """The four ways in: (from_top, from_left, first point)."""
        top, bottom = self.lanes[0], self.lanes[-1]
        return [
            (True, True, top[0][0]),
            (True, False, top[-1][-1]),
            (False, True, bottom[0][0]),
            (False, False, bottom[-1][-1]),
        ]

    def zigzag(self, *, from_top: bool, from_left: bool) -> np.ndarray:
        """(M, 2) lane points in zig-zag order, entering at the chosen corner."""
        rows = self.lanes if from_top else self.lanes[::-1]
        points = []
        for i, runs in enumerate(rows):
            rightwards = from_left == (i % 2 == 0)
            for run in runs if rightwards else runs[::-1]:
                points.append(run if rightwards else run[::-1])
        return np.concatenate(points)


def cell_sweeps(cells: np.ndarray, *, rotated, scope: SweepScope, spacing_px: float,
                max_step_px: float) -> list[CellSweep]:
    """Lanes of every cell: rows at most ``spacing_px`` apart, from its top row to its bottom."""
    sweeps = []
    for k, box in enumerate(ndimage.find_objects(cells)):
        if box is None:
            continue
        cell = cells[box] == k + 1
        top, left = box[0].start, box[1].start
        lane_rows = cell_lane_rows(cell.sum(axis=1), spacing_px=spacing_px)
        runs_by_row = row_runs(cell[lane_rows])
        lanes = []
        for row, runs in zip(lane_rows, runs_by_row, strict=True):
            r = top + row
            ends = [np.array([[r, left + a], [r, left + b]], float) for a, b in runs]
            lanes.append([lane_polyline(rotated.to_original(e), scope, max_step_px) for e in ends])
        rows_c, cols_c = np.nonzero(cell)
        centre_rot = np.array([[top + rows_c.mean(), left + cols_c.mean()]])
        centre = scope.snap(rotated.to_original(centre_rot))[0]
        sweeps.append(CellSweep(lanes, centre, float(centre_rot[0, 1])))
    return sweeps


def cell_lane_rows(widths_px: np.ndarray, *, spacing_px: float) -> np.ndarray:
    """Lane rows of a cell from its per-row widths: at most ``spacing_px`` apart.

    Lanes run evenly from the first to the last row of the cell's core (rows at least half as wide
    as its widest), then outwards at ``spacing_px``, plus the cell's extreme rows unless a lane is
    within a quarter spacing of them. So a small cell merged onto a big one does not shift the big
    one's lanes off its walls.
    """
    core = np.flatnonzero(widths_px >= 0.5 * widths_px.max())
    top, bottom = float(core[0]), float(core[-1])
    rows = list(np.linspace(top, bottom, int(math.ceil((bottom - top) / spacing_px)) + 1))
    rows += list(np.arange(top - spacing_px, 0.0, -spacing_px))
    rows += list(np.arange(bottom + spacing_px, len(widths_px) - 1.0, spacing_px))
    for extreme in (0.0, len(widths_px) - 1.0):
        if min(abs(r - extreme) for r in rows) > spacing_px / 4:
            rows.append(extreme)
    return np.unique(np.rint(rows).astype(int))


def lane_polyline(ends_rc: np.ndarray, scope: SweepScope, max_step_px: float) -> np.ndarray:
    """Region cells from ``ends_rc[0]`` to ``ends_rc[1]``, at most ``max_step_px`` apart."""
    length = float(np.hypot(*(ends_rc[1] - ends_rc[0])))
    n = max(1, int(math.ceil(length / max_step_px)))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    points = scope.snap(ends_rc[0] + t * (ends_rc[1] - ends_rc[0]))
    keep = np.ones(len(points), bool)
    keep[1:] = np.any(points[1:] != points[:-1], axis=1)
    return points[keep].astype(float)


def visiting_order(sweeps: list[CellSweep], *, scope: SweepScope, order: int) -> list[int]:
    """Indices of ``sweeps`` in visiting order: left to right by x, or a tour from the start."""
    if order == LEFT_TO_RIGHT or len(sweeps) <= 1:
        return sorted(range(len(sweeps)), key=lambda k: sweeps[k].centre_x)
    nodes = np.array([s.centre_rc for s in sweeps] + [scope.start_rc], float)
    dist = scope.paths.distances(nodes, nodes)
    dist[~np.isfinite(dist)] = 1e9
    first = start_cell(sweeps, scope)
    tour = open_tour(dist[:-1, :-1], first=first) if first is not None else \
        open_tour(dist, first=len(sweeps))[1:]
    return [int(k) for k in tour]


def start_cell(sweeps: list[CellSweep], scope: SweepScope) -> int | None:
    """The sweep whose lane points come nearest the start, if the start lies in the region."""
    if not scope.region[scope.start_rc[0], scope.start_rc[1]]:
        return None
    gaps = [min(np.min(np.hypot(*(run - scope.start_rc).T)) for row in s.lanes for run in row)
            for s in sweeps]
    return int(np.argmin(gaps))


def open_tour(dist: np.ndarray, *, first: int) -> list[int]:
    """Open path through all nodes from ``first``: nearest neighbour, then 2-opt (first fixed)."""
    n = len(dist)
    tour, left = [first], set(range(n)) - {first}
    while left:
        nxt = min(left, key=lambda k: dist[tour[-1], k])
        tour.append(nxt)
        left.remove(nxt)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                a, b = tour[i - 1], tour[i]
                c = tour[j]
                d = tour[j + 1] if j + 1 < n else None
                old = dist[a, b] + (dist[c, d] if d is not None else 0.0)
                new = dist[a, c] + (dist[b, d] if d is not None else 0.0)
                if new < old - 1e-9:
                    tour[i : j + 1] = tour[i : j + 1][::-1]
                    improved = True
    return tour


def chain_sweeps(sweeps: list[CellSweep], *, start_rc: np.ndarray,
                 paths: GridPaths | None = None) -> np.ndarray:
    """(M, 2) points: the start, then each cell's zig-zag in the given order.

    Without ``paths`` each cell is entered at its corner nearest so far (greedy). With it the
    corners of all cells are chosen together (``best_corners``): the entry of each zig-zag
    decides where it ends, and so the length of the link to the next cell."""
    here = np.asarray(start_rc, float)
    if paths is not None and len(sweeps) > 1:
        chosen = best_corners(sweeps, start_rc=here, paths=paths)
        zigzags = [s.zigzag(from_top=t, from_left=lf) for s, (t, lf) in zip(sweeps, chosen,
                                                                            strict=True)]
        return drop_repeats(np.concatenate([here[None], *zigzags]))
    points = [here[None]]
    for sweep in sweeps:
        from_top, from_left, _ = min(sweep.corners(), key=lambda c: float(np.hypot(*(c[2] - here))))
        zigzag = sweep.zigzag(from_top=from_top, from_left=from_left)
        points.append(zigzag)
        here = zigzag[-1]
    return drop_repeats(np.concatenate(points))


def best_corners(sweeps: list[CellSweep], *, start_rc: np.ndarray,
                 paths: GridPaths) -> list[tuple[bool, bool]]:
    """(from_top, from_left) per cell, in order, that make the links start → first entry and
    each exit → next entry shortest in total (grid-path lengths; dynamic programming over the
    four corners of each cell: 16 link lengths per pair of consecutive cells)."""
    options = [[(t, lf) for t, lf, _ in s.corners()] for s in sweeps]
    entries = [np.array([c[2] for c in s.corners()], float) for s in sweeps]
    exits = [np.array([s.zigzag(from_top=t, from_left=lf)[-1] for t, lf in opts], float)
             for s, opts in zip(sweeps, options, strict=True)]
    cost = paths.distances(np.asarray(start_rc, float)[None], entries[0])[0]
    cost = np.where(np.isfinite(cost), cost, 1e9)
    back = []
    for k in range(1, len(sweeps)):
        link = paths.distances(exits[k - 1], entries[k])  # (4, 4): exit option → entry option
        total = cost[:, None] + np.where(np.isfinite(link), link, 1e9)
        back.append(np.argmin(total, axis=0))
        cost = total.min(axis=0)
    pick = [int(np.argmin(cost))]
    for step in reversed(back):
        pick.append(int(step[pick[-1]]))
    pick.reverse()
    return [options[k][c] for k, c in enumerate(pick)]


def drop_repeats(points: np.ndarray) -> np.ndarray:
    """Points without consecutive duplicates."""
    keep = np.ones(len(points), bool)
    keep[1:] = np.any(points[1:] != points[:-1], axis=1)
    return points[keep]


def cover_leftovers(points: np.ndarray, *, scope: SweepScope, min_area_px: float,
                    insert_rounds: int = 0) -> np.ndarray:
    """Cover every missed target sliver of ``min_area_px``: first, for up to ``insert_rounds``
    rounds, by inserting a point per sliver where it adds the least length (``insert_cheapest``:
    neighbouring slivers become one chain, not a star of spikes), then by out-and-back
    excursions for whatever is still missed.

    Between the lane ends on the side without a zig-zag turn, lanes leave small lens-shaped
    slivers of the wall band; notches between lanes leave others. An insertion bends a link, so
    it may uncover cells that link swept: each round measures the path again. Each excursion
    a → p → a starts at the path point a nearest the sliver with a free view, so every segment
    of the path is kept and coverage only grows.
    """
    points = np.asarray(points, float)
    for _ in range(insert_rounds):
        covered = swept_disc_mask(scope.region.shape, points, radius_px=scope.reach_px,
                                  is_swept=True)
        found = _sliver_seeds(scope.target & ~covered, scope=scope, min_area_px=min_area_px)
        if not found:
            break
        extra_points = np.array([p for p, _ in found])
        points = connect(insert_cheapest(points, extra_points, scope.paths.mask), scope.paths)
    covered = swept_disc_mask(scope.region.shape, points, radius_px=scope.reach_px, is_swept=True)
    anchors, extra = [], []
    left = scope.target & ~covered
    while left.any():
        seeds = _sliver_seeds(left, scope=scope, min_area_px=min_area_px)
        if not seeds:
            break
        for p, seed in seeds:
            at = excursion_anchor(points, p, free=scope.paths.mask)
            stamp_segment(covered, points[at], p, radius_px=scope.reach_px)  # in place
            covered[seed[0], seed[1]] = True  # always progress, whatever the rounding
            anchors.append(at)
            extra.append(p)
        left = scope.target & ~covered
    for k in np.argsort(anchors, kind="stable")[::-1]:
        at = anchors[k]
        points = np.insert(points, at + 1, [extra[k], points[at]], axis=0)
    if extra:
        points = connect(points, scope.paths)
    return repair_links(points, scope.paths)


def split_long_links(points: np.ndarray, *, max_step_px: float) -> np.ndarray:
    """The path with points added along every link longer than ``max_step_px`` (evenly): the
    links of inserted sliver points and of the tour between cells get the lanes' pose spacing.
    The added points lie on free straight links, so in free space."""
    points = np.asarray(points, float)
    if len(points) < 2:
        return points
    step = np.diff(points, axis=0)
    pieces = np.maximum(1, np.ceil(np.hypot(*step.T) / max_step_px).astype(int))
    if pieces.max() == 1:
        return points
    at = np.repeat(np.arange(len(step)), pieces)
    t = (np.arange(len(at)) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / pieces[at]
    return np.concatenate([points[at] + t[:, None] * step[at], points[-1:]])


def _sliver_seeds(left: np.ndarray, *, scope: SweepScope,
                  min_area_px: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per missed sliver of ``min_area_px`` or more: (the region cell nearest its middle cell,
    that middle cell: the sliver cell nearest its centroid)."""
    n, blobs, stats, centroids = cv2.connectedComponentsWithStats(left.astype(np.uint8))
    seeds = []
    for blob in range(1, n):
        if stats[blob, cv2.CC_STAT_AREA] < min_area_px:
            continue
        # the blob's cells within its bounding box (same raster order as the whole image):
        # thousands of slivers on a building map, each a scan of the whole image otherwise
        col, row, width, height = stats[blob, :4]
        box = blobs[row : row + height, col : col + width] == blob
        cells = np.argwhere(box) + (row, col)
        seed = cells[np.argmin(np.sum((cells - centroids[blob][::-1]) ** 2, axis=1))]
        seeds.append((scope.nearest_rc[:, seed[0], seed[1]].astype(float), seed))
    return seeds


def excursion_anchor(points: np.ndarray, p: np.ndarray, *, free: np.ndarray) -> int:
    """Index of the path point nearest ``p`` among the eight nearest, preferring a free view."""
    candidates = np.argsort(np.hypot(*(points - p).T))[:8]
    clear = lines_free(free, points[candidates], np.tile(p, (len(candidates), 1)))
    return int(candidates[np.argmax(clear)] if clear.any() else candidates[0])


def repair_links(points: np.ndarray, paths: GridPaths, *, rounds: int = 8) -> np.ndarray:
    """Re-check all links of the final path in one batch and repair the blocked ones.

    ``geometry.lines_free`` samples every segment of a batch as densely as the longest one, so
    a link that passed alone may graze a blocked corner in the final batch. A one-pixel diagonal
    step becomes two axis steps through a free corner; a longer link gets its grid path, or its
    midpoint on the mask when the path is the link itself.
    """
    pts = np.asarray(points, float)
    for _ in range(rounds):
        if len(pts) < 2:
            return pts
        blocked = np.flatnonzero(~lines_free(paths.mask, pts[:-1], pts[1:]))
        if len(blocked) == 0:
            return pts
        for k in blocked[::-1]:
            pts = np.insert(pts, k + 1, link_detour(pts[k], pts[k + 1], paths), axis=0)
    return pts


def link_detour(a: np.ndarray, b: np.ndarray, paths: GridPaths) -> np.ndarray:
    """(M, 2) points to put between a and b so that the pieces are shorter or axis steps."""
    if np.max(np.abs(b - a)) <= 1.5:
        corners = np.array([[a[0], b[1]], [b[0], a[1]]])
        free = lines_free(paths.mask, np.stack([a, a]), corners)
        free &= lines_free(paths.mask, corners, np.stack([b, b]))
        return corners[np.flatnonzero(free)[:1]]
    via = paths.path(a, b)
    if via is not None and len(via) > 2:
        return via[1:-1].astype(float)
    mid = np.rint((a + b) / 2)
    return mid[None] if paths.mask[int(mid[0]), int(mid[1])] else np.zeros((0, 2))
