"""The thesis' coverage-plan metrics (§5.1.1, Table 5.2) for one plan, and Bormann's swept coverage.

Sources: the thesis §5.1.1 (Tc, C%, P_len, θ_T, ρ_path); R. Bormann, F. Jordan, J. Hampp, M. Hägele,
"Indoor coverage path planning: survey, implementation, analysis", ICRA 2018 (coverage along the
interpolated path; straight link if free, else A*).

Pure: no clock (the caller measures ``time_s``), no prints. Poses are an (N, 3) array of
``[row, col, yaw_rad]`` in pixels of ``problem``'s grid (see ``problem.py``); a cell (r, c) has its
centre at the integer point (r, c).

The coverage denominator is the **accessible area** (``accessible_target``): the target cells
within the coverage radius of the start's connected piece of ``centre_free`` (the free space eroded
by the robot radius, 4-connected as ``GridPaths``, start snapped to its nearest admissible cell),
i.e. the robot-reachable free space eroded by the robot radius and dilated back by the coverage
radius. That is how ipa evaluates (Bormann et al.; ipa's evaluation keeps a room only if it has
free pixels after erosion by the robot radius, plans from inside it, and its coverage checker
counts what the footprint can reach): cells in the wall band no footprint can touch, and rooms
behind a doorway narrower than the robot, are no plan's fault. The whole-free-area figures are
kept beside them (``*_free_pct``) so nothing is hidden.

- ``coverage_pose_pct``: accessible target cells whose centre lies within the coverage radius of
  some pose (the footprint disc stamped at each pose only, as the thesis did), over the accessible
  target cells; ``coverage_pose_free_pct``: the same over all target cells.
- ``coverage_path_pct``: the same disc swept along the straight segment between consecutive poses
  (Bormann et al.), over the accessible target cells; ``coverage_path_free_pct``: over all target
  cells; ``coverage_path_reachable_pct``: over the target cells that any admissible centre can
  touch (``problem.coverable_target``, whichever piece of ``centre_free`` it is in).
  ``coverage_path_connected_pct`` is the old name of ``coverage_path_pct`` (same value).
- ``path_length_m``: Σ of shortest distances between consecutive poses: the straight length when the
  segment stays inside ``centre_free`` (then it is the shortest path), else
  ``GridPaths(centre_free)``, else ``GridPaths(free)``; a link with no path at all adds its
  straight length and counts in ``n_links_unreachable``.
- ``rotation_rad``: Σ |Δyaw| between consecutive poses, each Δ wrapped to [−π, π].
- ``density``: mean straight distance between consecutive poses / (2·coverage radius) (the thesis'
  ρ_path; the mean is over the N − 1 links). 0 when the plan has fewer than 2 poses.
- ``length_ratio``: ``path_length_m`` / (accessible area / (2·coverage radius)), the lower bound of
  a sweep of width 2·Rc over what is to be covered; ``length_ratio_free``: the same with the whole
  target area (smaller, since the bound is larger). ``accessible_area_m2``, ``target_area_m2``:
  the two areas.
- Contract checks: ``n_poses_outside`` (pose cell not in ``centre_free``), ``n_links_blocked``
  (straight segment leaves ``centre_free``; the swept coverage still assumes that segment).
Segments are tested for ``centre_free`` with ``geometry.lines_free`` (samples every 0.25 px).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from services.cpp_planner.geometry import GridPaths, lines_free
from services.cpp_planner.problem import CoverageProblem, coverable_target


@dataclass(frozen=True)
class PlanMetrics:
    """One plan's figures; percentages in 0..100, lengths in metres, angles in radians."""

    time_s: float
    coverage_pose_pct: float  # over the accessible area
    coverage_path_pct: float  # over the accessible area
    coverage_pose_free_pct: float  # over the whole target free area
    coverage_path_free_pct: float  # over the whole target free area
    coverage_path_reachable_pct: float
    coverage_path_connected_pct: float  # = coverage_path_pct (its name before the change)
    path_length_m: float
    rotation_rad: float
    density: float
    n_poses: int
    length_ratio: float  # over the accessible area
    length_ratio_free: float  # over the whole target free area
    target_area_m2: float
    accessible_area_m2: float
    n_poses_outside: int
    n_links_blocked: int
    n_links_unreachable: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def plan_metrics(problem: CoverageProblem, poses: np.ndarray, *, time_s: float) -> PlanMetrics:
    """All metrics of ``poses`` (N, 3) planned for ``problem`` in ``time_s`` seconds."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    target = problem.target & problem.free
    reachable = coverable_target(problem)
    accessible = accessible_target(problem)
    radius_px = problem.coverage_radius_px
    pose_covered = swept_disc_mask(target.shape, poses[:, :2], radius_px=radius_px, is_swept=False)
    path_covered = swept_disc_mask(target.shape, poses[:, :2], radius_px=radius_px, is_swept=True)
    lengths_px, n_unreachable = link_lengths_px(problem, poses[:, :2])
    straight_px = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    target_area_m2 = float(np.count_nonzero(target)) * problem.resolution_m**2
    accessible_area_m2 = float(np.count_nonzero(accessible)) * problem.resolution_m**2
    path_length_m = float(lengths_px.sum()) * problem.resolution_m
    path_pct = _pct(path_covered, accessible)
    return PlanMetrics(
        time_s=float(time_s),
        coverage_pose_pct=_pct(pose_covered, accessible),
        coverage_path_pct=path_pct,
        coverage_pose_free_pct=_pct(pose_covered, target),
        coverage_path_free_pct=_pct(path_covered, target),
        coverage_path_reachable_pct=_pct(path_covered, reachable),
        coverage_path_connected_pct=path_pct,
        path_length_m=path_length_m,
        rotation_rad=total_rotation_rad(poses[:, 2]),
        density=_density(straight_px * problem.resolution_m, problem.coverage_radius_m),
        n_poses=len(poses),
        length_ratio=_length_ratio(path_length_m, accessible_area_m2, problem.coverage_radius_m),
        length_ratio_free=_length_ratio(path_length_m, target_area_m2, problem.coverage_radius_m),
        target_area_m2=target_area_m2,
        accessible_area_m2=accessible_area_m2,
        n_poses_outside=int(np.count_nonzero(~_cells_in(problem.centre_free, poses[:, :2]))),
        n_links_blocked=int(np.count_nonzero(~_links_free(problem.centre_free, poses[:, :2]))),
        n_links_unreachable=n_unreachable,
    )


def _length_ratio(path_length_m: float, area_m2: float, coverage_radius_m: float) -> float:
    lower_bound_m = area_m2 / (2.0 * coverage_radius_m)
    return path_length_m / lower_bound_m if lower_bound_m > 0 else 0.0


def accessible_target(problem: CoverageProblem) -> np.ndarray:
    """The accessible area: target cells within the coverage radius of the start's 4-connected
    component of ``centre_free`` (the start snapped to its nearest admissible cell)."""
    centre_free = problem.centre_free
    if not centre_free.any():
        return np.zeros_like(centre_free)
    _, labels = cv2.connectedComponents(centre_free.astype(np.uint8), connectivity=4)
    cells = np.argwhere(centre_free)
    start = cells[int(np.argmin(np.sum((cells - np.asarray(problem.start_rc)) ** 2, axis=1)))]
    component = labels == labels[start[0], start[1]]
    dist_px = cv2.distanceTransform((~component).astype(np.uint8), cv2.DIST_L2,
                                    cv2.DIST_MASK_PRECISE)
    reach_px = problem.coverage_radius_px
    return problem.target & problem.free & (dist_px <= reach_px)


connected_coverable = accessible_target  # its name before it became the coverage denominator


def swept_disc_mask(shape: tuple[int, int], points_rc: np.ndarray, *, radius_px: float,
                    is_swept: bool) -> np.ndarray:
    """Cells within ``radius_px`` of a point (``is_swept=False``) or of a consecutive segment."""
    covered = np.zeros(shape, bool)
    if len(points_rc) == 0:
        return covered
    starts = points_rc[:-1] if is_swept and len(points_rc) > 1 else points_rc
    ends = points_rc[1:] if is_swept and len(points_rc) > 1 else points_rc
    for a_rc, b_rc in zip(starts, ends, strict=True):
        stamp_segment(covered, a_rc, b_rc, radius_px=radius_px)
    return covered


def stamp_segment(covered: np.ndarray, a_rc: np.ndarray, b_rc: np.ndarray, *,
                   radius_px: float) -> None:
    """Set the cells whose centre is within ``radius_px`` of segment a–b (exact distance)."""
    disc = segment_disc(covered.shape, a_rc, b_rc, radius_px=radius_px)
    if disc is not None:
        covered[disc.window] |= disc.mask


@dataclass(frozen=True)
class SegmentDisc:
    """The cells within a radius of one segment: ``mask`` over the grid's ``window``."""

    row0: int
    col0: int
    mask: np.ndarray  # bool (h, w)

    @property
    def window(self) -> tuple[slice, slice]:
        return (slice(self.row0, self.row0 + self.mask.shape[0]),
                slice(self.col0, self.col0 + self.mask.shape[1]))


def segment_disc(shape: tuple[int, int], a_rc: np.ndarray, b_rc: np.ndarray, *,
                 radius_px: float) -> SegmentDisc | None:
    """Cells of a grid of ``shape`` whose centre is within ``radius_px`` of segment a–b (exact
    distance), in the segment's bounding box grown by the radius; None when that box is off
    the grid."""
    ra, ca, rb, cb = float(a_rc[0]), float(a_rc[1]), float(b_rc[0]), float(b_rc[1])
    r0, c0 = max(math.floor(min(ra, rb) - radius_px), 0), max(math.floor(min(ca, cb) - radius_px), 0)
    r1 = min(math.ceil(max(ra, rb) + radius_px) + 1, shape[0])
    c1 = min(math.ceil(max(ca, cb) + radius_px) + 1, shape[1])
    if r0 >= r1 or c0 >= c1:
        return None
    rows = np.arange(r0, r1, dtype=float)[:, None]
    cols = np.arange(c0, c1, dtype=float)[None, :]
    return SegmentDisc(r0, c0, near_segment(rows, cols, (ra, ca), (rb, cb), radius_px=radius_px))


def near_segment(rows: np.ndarray, cols: np.ndarray, a_rc: tuple[float, float],
                 b_rc: tuple[float, float], *, radius_px: float) -> np.ndarray:
    """Whether the cell centres (rows, cols: broadcastable float arrays) lie within
    ``radius_px`` of segment a–b (exact distance; the same answer cell by cell whatever the
    arrays' shapes)."""
    rows = rows - a_rc[0]
    cols = cols - a_rc[1]
    step_r, step_c = b_rc[0] - a_rc[0], b_rc[1] - a_rc[1]
    step_sq = step_r * step_r + step_c * step_c
    if step_sq == 0:
        return rows**2 + cols**2 <= radius_px**2
    # (rows − along·step_r)² + (cols − along·step_c)², along = clip(projection / |step|², 0, 1):
    # in place, the same operations cell by cell
    along = rows * step_r + cols * step_c
    along /= step_sq
    np.clip(along, 0.0, 1.0, out=along)
    d_rows = along * step_r
    np.subtract(rows, d_rows, out=d_rows)
    np.square(d_rows, out=d_rows)
    along *= step_c
    np.subtract(cols, along, out=along)
    np.square(along, out=along)
    d_rows += along
    return d_rows <= radius_px**2


def link_lengths_px(problem: CoverageProblem, points_rc: np.ndarray) -> tuple[np.ndarray, int]:
    """Shortest length (px) of each consecutive link, and how many links have no path at all."""
    straight_px = np.linalg.norm(np.diff(points_rc, axis=0), axis=1)
    lengths_px = straight_px.copy()
    blocked = np.flatnonzero(~_links_free(problem.centre_free, points_rc))
    if len(blocked) == 0:
        return lengths_px, 0
    searches = [GridPaths(problem.centre_free), GridPaths(problem.free)]
    n_unreachable = 0
    for link in blocked:
        length_px = _search_length_px(searches, points_rc[link], points_rc[link + 1])
        if np.isfinite(length_px):
            lengths_px[link] = length_px
        else:
            n_unreachable += 1
    return lengths_px, n_unreachable


def total_rotation_rad(yaws_rad: np.ndarray) -> float:
    """Σ |Δyaw| between consecutive poses, each difference wrapped to [−π, π]."""
    deltas = np.diff(np.asarray(yaws_rad, dtype=float))
    return float(np.abs((deltas + np.pi) % (2.0 * np.pi) - np.pi).sum())


def _links_free(mask: np.ndarray, points_rc: np.ndarray) -> np.ndarray:
    """(N − 1,) bool: whether each straight segment between consecutive points stays in ``mask``."""
    if len(points_rc) < 2:
        return np.ones(0, bool)
    return lines_free(mask, points_rc[:-1], points_rc[1:])


def _cells_in(mask: np.ndarray, points_rc: np.ndarray) -> np.ndarray:
    cells = np.rint(points_rc).astype(int)
    height, width = mask.shape
    inside = ((cells[:, 0] >= 0) & (cells[:, 0] < height)
              & (cells[:, 1] >= 0) & (cells[:, 1] < width))
    result = np.zeros(len(cells), bool)
    result[inside] = mask[cells[inside, 0], cells[inside, 1]]
    return result


def _search_length_px(searches: list, a_rc: np.ndarray, b_rc: np.ndarray) -> float:
    """The first finite grid-search distance between the cells of a and b, else inf."""
    a_cell = (int(np.rint(a_rc[0])), int(np.rint(a_rc[1])))
    b_cell = (int(np.rint(b_rc[0])), int(np.rint(b_rc[1])))
    for paths in searches:
        length_px = float(paths.distance(a_cell, b_cell))
        if np.isfinite(length_px):
            return length_px
    return float("inf")


def _density(link_lengths_m: np.ndarray, coverage_radius_m: float) -> float:
    if len(link_lengths_m) == 0:
        return 0.0
    return float(link_lengths_m.mean()) / (2.0 * coverage_radius_m)


def _pct(covered: np.ndarray, of: np.ndarray) -> float:
    total = np.count_nonzero(of)
    return 100.0 * float(np.count_nonzero(covered & of)) / float(total) if total else 0.0
