"""Plan smoothing: drop the waypoints whose heading changes do not serve coverage.

A post-processing pass over any coverage planner's poses (the thesis' §6, future work). Its
steps replace a run of the plan's links by one link between two of its points:

1. single points, the greatest rotation saving first, as in Visvalingam and Whyatt's line
   simplification (M. Visvalingam, J. D. Whyatt, "Line generalisation by repeated elimination
   of points", The Cartographic Journal 30(1), 1993) with the rotation a removal saves as the
   point's importance; a point that saves nothing goes only where the path runs straight
   through it (a straight run's waypoints merge);
2. runs: from the first point on, the link to the farthest point within the deviation that
   saves rotation (a zig-zag whose single points each serve coverage may still, as a whole, be
   a straight run);
3. single points again.

A step is taken only when

- **line of sight**: the new link stays inside ``problem.centre_free`` (where the robot centre
  can turn on the spot), tested as the metrics test links (``geometry.lines_free``), piece by
  piece after the split below;
- **deviation**: every point it replaces (and every point those links replaced) lies within
  ``max_deviation_px`` of it, as Douglas and Peucker's tolerance: lanes stay lanes, the plan
  keeps its shape;
- **coverage**: the footprint disc swept along the plan (Bormann et al.; ``metrics.py``) keeps
  covering the accessible target (``metrics.accessible_target``): a count per cell of the
  links whose disc covers it is updated with each step, and the target cells the plan
  covered whose count would drop to zero are the step's exact loss. The losses together may
  not exceed ``max_loss_pct`` of the accessible target; cells a new link covers besides are
  not set against them.
- and it does not add rotation.

Every pose kept is one of the plan's, so it stays where the planner put it; the first and the
last stay. A link that is not one of the plan's and is longer than ``max_link_px`` gets
evenly spaced waypoints (and is tested with them). Each pose's yaw is the heading of arrival,
as the planners give it (``geometry.poses_from_points``). The coverage counted here is the
metric's (``coverage_path_pct``) of the plan before and after, to the cell.

Pure: no clock, no prints. Poses are (N, 3) ``[row, col, yaw_rad]`` in pixels of ``problem``'s
grid, as every planner returns them (``problem.py``).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from services.cpp_planner.geometry import blocked_sums_of, lines_free, poses_from_points
from services.cpp_planner.metrics import (
    SegmentDisc,
    accessible_target,
    near_segment,
    segment_disc,
    swept_disc_mask,
    total_rotation_rad,
)
from services.cpp_planner.problem import CoverageProblem

COLLINEAR_RAD = 1e-6  # a waypoint turning less than this is on a straight run
NO_GAIN_RAD = 1e-9  # float noise of a rotation saving


@dataclass(frozen=True)
class SmoothingParams:
    """Limits of one smoothing (their defaults: ``handler.HandlerConfig.smooth_*``)."""

    max_loss_pct: float  # coverage the removals may lose together [points of the target]
    max_deviation_px: float  # farthest a removed point may lie from the link that replaces it
    max_link_px: float  # a new link longer than this gets evenly spaced waypoints


@dataclass(frozen=True)
class Smoothed:
    """A smoothed plan and what smoothing did to it (coverage over the accessible target)."""

    poses: np.ndarray  # (M, 3) [row, col, yaw_rad]
    n_poses_before: int
    coverage_before_pct: float
    coverage_after_pct: float
    is_rolled_back: bool  # the smoothed plan lost more than allowed: these are the input poses
    rotation_before_rad: float
    rotation_after_rad: float

    def stats(self) -> dict[str, float]:
        """The reply's ``smooth_*`` stats."""
        return {"smooth_poses_before": float(self.n_poses_before),
                "smooth_coverage_before_pct": self.coverage_before_pct,
                "smooth_coverage_after_pct": self.coverage_after_pct,
                "smooth_rolled_back": float(self.is_rolled_back),
                "smooth_rotation_before_rad": self.rotation_before_rad,
                "smooth_rotation_after_rad": self.rotation_after_rad}


def smooth_plan(problem: CoverageProblem, poses: np.ndarray, params: SmoothingParams) -> Smoothed:
    """``poses`` with the waypoints removed whose turns do not serve coverage (module docstring);
    ``poses`` themselves if the smoothed plan, measured, loses more coverage than allowed."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    points = poses[:, :2]
    target = accessible_target(problem)
    pieces = Pieces(points, max_link_px=params.max_link_px)
    cover = LinkCover(pieces, target=target, radius_px=problem.coverage_radius_px)
    before_pct = cover.coverage_pct()
    budget_cells = int(params.max_loss_pct / 100.0 * np.count_nonzero(target))
    kept = list(range(len(points)))
    if len(points) > 2:
        kept = simplify(points, cover=cover, sight=LineOfSight(problem.centre_free, pieces),
                        budget_cells=budget_cells, max_deviation_px=params.max_deviation_px)
    smoothed, after_pct = poses, before_pct
    if len(kept) < len(points):
        smoothed = poses_from_points(np.concatenate(
            [pieces(a, b)[:-1] for a, b in zip(kept[:-1], kept[1:], strict=True)]
            + [points[kept[-1:]]]))
        after_pct = _coverage_pct(smoothed, target, radius_px=problem.coverage_radius_px)
    is_rolled_back = before_pct - after_pct > params.max_loss_pct
    if is_rolled_back:
        smoothed, after_pct = poses, before_pct
    return Smoothed(poses=smoothed, n_poses_before=len(poses), coverage_before_pct=before_pct,
                    coverage_after_pct=after_pct, is_rolled_back=is_rolled_back,
                    rotation_before_rad=total_rotation_rad(poses[:, 2]),
                    rotation_after_rad=total_rotation_rad(smoothed[:, 2]))


def _coverage_pct(poses: np.ndarray, target: np.ndarray, *, radius_px: float) -> float:
    """``metrics.plan_metrics``' coverage_path_pct of ``poses`` over ``target``."""
    covered = swept_disc_mask(target.shape, poses[:, :2], radius_px=radius_px, is_swept=True)
    total = np.count_nonzero(target)
    return 100.0 * float(np.count_nonzero(covered & target)) / float(total) if total else 0.0


def simplify(points_rc: np.ndarray, *, cover: LinkCover, sight: LineOfSight,
             budget_cells: int, max_deviation_px: float) -> list[int]:
    """Indices of the points kept, in order: single removals, straightened runs, and single
    removals again (module docstring)."""
    chain = Chain(points_rc)
    step = Shortcuts(chain, cover=cover, sight=sight, budget_cells=budget_cells,
                     max_deviation_px=max_deviation_px)
    step.remove_singles()
    step.straighten_runs()
    step.remove_singles()
    return chain.kept()


class Shortcuts:
    """Replacing runs of the plan's links by one link, where line of sight, the deviation and
    the coverage budget allow it."""

    max_run = 64  # links a straightened run may replace at most

    def __init__(self, chain: Chain, *, cover: LinkCover, sight: LineOfSight,
                 budget_cells: int, max_deviation_px: float) -> None:
        self.chain, self.cover, self.sight = chain, cover, sight
        self.budget_cells = budget_cells
        self.max_deviation_px = max_deviation_px

    def remove_singles(self) -> None:
        """One point at a time, the greatest rotation saving first; a point that saves nothing
        only where the path runs straight through it."""
        chain, n = self.chain, len(self.chain.points)
        version = [0] * n
        heap: list[tuple[float, int, int]] = []

        def push(k: int) -> None:
            version[k] += 1
            if chain.succ[k] >= n or chain.prev[k] < 0:
                return
            saving = chain.saving([chain.prev[k], k, chain.succ[k]])
            if saving > NO_GAIN_RAD or (saving > -NO_GAIN_RAD
                                        and chain.turn_at[k] < COLLINEAR_RAD):
                heapq.heappush(heap, (-saving, k, version[k]))

        for k in chain.kept()[1:-1]:
            push(k)
        while heap:
            _, k, stamp = heapq.heappop(heap)
            if stamp != version[k]:
                continue  # re-keyed since, or removed
            run = [chain.prev[k], k, chain.succ[k]]
            if not self._try(run, chain.deviation_px(run, within_px=self.max_deviation_px)):
                continue
            version[k] += 1
            for j in (chain.prev[run[0]], run[0], run[-1], chain.succ[run[-1]]):
                if 0 < j < n - 1:
                    push(j)

    def straighten_runs(self) -> None:
        """From the first point on, the farthest point within the deviation that a link may
        join directly, if that saves rotation: a zig-zag whose single points each serve
        coverage may still as a whole be a straight run."""
        chain, n = self.chain, len(self.chain.points)
        a = 0
        while chain.succ[a] < n:
            run: list[int] = [a, chain.succ[a]]
            best: tuple[list[int], float, int] | None = None
            while len(run) <= self.max_run and chain.succ[run[-1]] < n:
                run.append(chain.succ[run[-1]])
                deviation_px = chain.deviation_px(run, within_px=self.max_deviation_px)
                if deviation_px > self.max_deviation_px:
                    break  # the path has turned away
                if chain.saving(run) > NO_GAIN_RAD:
                    loss = self._loss_if_allowed(run, deviation_px)
                    if loss is not None:
                        best = (list(run), deviation_px, loss)
            if best is not None:
                self._take(*best)
            a = chain.succ[a]

    def _try(self, run: list[int], deviation_px: float) -> bool:
        """Join run[0] and run[-1] by one link if that is allowed; whether it was."""
        loss = self._loss_if_allowed(run, deviation_px)
        if loss is not None:
            self._take(run, deviation_px, loss)
        return loss is not None

    def _loss_if_allowed(self, run: list[int], deviation_px: float) -> int | None:
        """The coverage cells link run[0] → run[-1] would lose, if it may replace ``run``'s
        links (``deviation_px``: ``Chain.deviation_px`` of the run), else None."""
        a, b = run[0], run[-1]
        if deviation_px > self.max_deviation_px or self.chain.points[a] == self.chain.points[b] \
                or not self.sight.is_free(a, b):
            return None
        if self._is_straight(run):
            return 0
        loss = self.cover.loss_if_shortcut(run)
        return loss if loss <= self.budget_cells else None

    def _take(self, run: list[int], deviation_px: float, loss: int) -> None:
        self.budget_cells -= loss
        if self._is_straight(run):
            self.cover.merge(run)
        else:
            self.cover.shortcut(run)
        self.chain.shortcut(run, deviation_px=deviation_px)

    def _is_straight(self, run: list[int]) -> bool:
        """Whether the path goes straight through ``run``'s inner points: then one link covers
        what its links cover (the discs' union is the new link's disc)."""
        return all(self.chain.turn_at[v] < COLLINEAR_RAD for v in run[1:-1])


class Chain:
    """The plan's points as a doubly linked list: which are left, the turn at each, and for each
    link (by the index of its first point) the points it replaced and how far they lie from it
    at most."""

    def __init__(self, points_rc: np.ndarray) -> None:
        self.points = points_rc.tolist()  # plain floats: the turns are many scalar sums
        n = len(self.points)
        self.prev, self.succ = list(range(-1, n - 1)), list(range(1, n + 1))
        self.turn_at = [self._turn(i - 1, i, i + 1) for i in range(n)]
        self.dropped: dict[int, list[int]] = {}
        self.deviation: dict[int, float] = {}  # an upper bound [px]

    def saving(self, run: list[int]) -> float:
        """Σ turns along ``run`` now minus Σ turns at its ends once a link joins them."""
        a, b = run[0], run[-1]
        after = self._turn(self.prev[a], a, b) + self._turn(a, b, self.succ[b])
        return sum(self.turn_at[v] for v in run) - after

    def deviation_px(self, run: list[int], *, within_px: float) -> float:
        """How far the points that link run[0] → run[-1] would replace (the run's inner points
        and those its links replaced) lie from it at most: a bound when that is ``within_px``,
        else exact.

        A point within d of a link u → v lies within d + max(distance of u, of v) of a → b (the
        distance from a → b is convex along u → v)."""
        a, b = run[0], run[-1]
        near = [self._distance(v, a, b) for v in run]
        if max(near) > within_px:
            return max(near)
        bound = max(max(near[i], near[i + 1]) + self.deviation.get(u, 0.0)
                    for i, u in enumerate(run[:-1]))
        if bound <= within_px:
            return bound
        return max(near + [self._distance(v, a, b) for v in self._dropped_by(run)])

    def shortcut(self, run: list[int], *, deviation_px: float) -> None:
        """Join run[0] and run[-1] by one link (it replaces the run's inner points)."""
        a, b = run[0], run[-1]
        self.dropped[a] = run[1:-1] + self._dropped_by(run)
        self.deviation[a] = deviation_px
        for v in run[1:-1]:
            self.dropped.pop(v, None)
            self.deviation.pop(v, None)
        self.succ[a], self.prev[b] = b, a
        self.turn_at[a] = self._turn(self.prev[a], a, b)
        self.turn_at[b] = self._turn(a, b, self.succ[b])

    def kept(self) -> list[int]:
        kept = [0]
        while self.succ[kept[-1]] < len(self.points):
            kept.append(self.succ[kept[-1]])
        return kept

    def _dropped_by(self, run: list[int]) -> list[int]:
        return [v for u in run[:-1] for v in self.dropped.get(u, [])]

    def _distance(self, v: int, a: int, b: int) -> float:
        """Distance from point v to segment a–b [px]."""
        (ra, ca), (rb, cb) = self.points[a], self.points[b]
        rv, cv = self.points[v][0] - ra, self.points[v][1] - ca
        dr, dc = rb - ra, cb - ca
        length_sq = dr * dr + dc * dc
        t = min(1.0, max(0.0, (rv * dr + cv * dc) / length_sq)) if length_sq else 0.0
        return math.hypot(rv - t * dr, cv - t * dc)

    def _turn(self, i: int, j: int, k: int) -> float:
        """Heading change [rad, 0..π] at j between links i→j and j→k (0 without both)."""
        if i < 0 or k >= len(self.points):
            return 0.0
        (ri, ci), (rj, cj), (rk, ck) = self.points[i], self.points[j], self.points[k]
        d1r, d1c, d2r, d2c = rj - ri, cj - ci, rk - rj, ck - cj
        return abs(math.atan2(d1r * d2c - d1c * d2r, d1r * d2r + d1c * d2c))


class Pieces:
    """The waypoints of a link between two of the plan's points, ends included: a link of the
    plan keeps its two; a new one longer than ``max_link_px`` gets evenly spaced ones between."""

    def __init__(self, points: np.ndarray, *, max_link_px: float) -> None:
        self.points = points
        self.max_link_px = max_link_px
        self.known: dict[tuple[int, int], np.ndarray] = {}

    def __call__(self, a: int, b: int) -> np.ndarray:
        """(m + 1, 2) points of the link's m pieces."""
        key = (a, b)
        if key not in self.known:
            start, end = self.points[a], self.points[b]
            length = math.hypot(end[0] - start[0], end[1] - start[1])
            count = 1 if b == a + 1 else max(1, math.ceil(length / self.max_link_px))
            self.known[key] = start + np.linspace(0.0, 1.0, count + 1)[:, None] * (end - start)
        return self.known[key]


class LinkCover:
    """How many links' swept discs cover each cell, and what replacing links would lose.

    ``counts`` (H, W) uint16 over every cell; a cell is covered when its count is > 0, as in
    ``metrics.swept_disc_mask`` of the plan with every link's waypoints (``pieces``).
    ``at_stake``: the target cells the plan covered at the start, the only cells whose loss
    counts. Each link is counted by its discs, cached by its points' indices: its own (those of
    its pieces, as one), or, for a link that merged a straight run, the run's links' discs, whose
    union it is (its count is not redone: only the float rounding of a cell exactly at the
    radius could tell them apart, and ``smooth_plan`` measures the result with the metric)."""

    def __init__(self, pieces: Pieces, *, target: np.ndarray, radius_px: float) -> None:
        self.pieces = pieces
        self.radius_px = radius_px
        self.target = target
        self.counts: np.ndarray = np.zeros(target.shape, np.uint16)
        self.discs: dict[tuple[int, int], list[SegmentDisc]] = {}
        n = len(pieces.points)
        for i, j in [(i, i + 1) for i in range(n - 1)] or [(0, 0)] * n:
            self._add(i, j, +1)
        self.at_stake = target & (self.counts > 0)

    def coverage_pct(self) -> float:
        total = np.count_nonzero(self.target)
        covered = np.count_nonzero(self.target & (self.counts > 0))
        return 100.0 * float(covered) / float(total) if total else 0.0

    def loss_if_shortcut(self, run: list[int]) -> int:
        """Covered target cells of the start that ``run``'s links replaced by the link
        run[0] → run[-1] would lose: those only the old discs cover, outside the new one."""
        old = self._run_discs(run)
        if not old:
            return 0
        r0, c0 = min(d.row0 for d in old), min(d.col0 for d in old)
        r1 = max(d.row0 + d.mask.shape[0] for d in old)
        c1 = max(d.col0 + d.mask.shape[1] for d in old)
        window = (slice(r0, r1), slice(c0, c1))
        dropped = np.zeros((r1 - r0, c1 - c0), np.uint16)
        for disc in old:
            dropped[_local(disc, r0, c0)] += disc.mask
        only_these = (self.counts[window] == dropped) & (dropped > 0) & self.at_stake[window]
        rows, cols = np.nonzero(only_these)
        if len(rows) == 0:
            return 0
        rows_f, cols_f = rows + float(r0), cols + float(c0)
        kept = np.zeros(len(rows), bool)
        ends = self.pieces(run[0], run[-1]).tolist()
        for start, end in zip(ends[:-1], ends[1:], strict=True):
            kept |= near_segment(rows_f, cols_f, start, end, radius_px=self.radius_px)
        return int(len(rows) - np.count_nonzero(kept))

    def shortcut(self, run: list[int]) -> None:
        """Count the link run[0] → run[-1] instead of ``run``'s links."""
        for u, v in zip(run[:-1], run[1:], strict=True):
            self._add(u, v, -1)
        self._add(run[0], run[-1], +1)

    def merge(self, run: list[int]) -> None:
        """The link run[0] → run[-1] of a straight run: counted by the run's links' discs."""
        self.discs[(run[0], run[-1])] = self._run_discs(run)

    def _run_discs(self, run: list[int]) -> list[SegmentDisc]:
        return [d for u, v in zip(run[:-1], run[1:], strict=True) for d in self._discs(u, v)]

    def _add(self, i: int, j: int, sign: int) -> None:
        for disc in self._discs(i, j):
            counts = self.counts[disc.window]
            if sign > 0:
                counts += disc.mask
            else:
                counts -= disc.mask

    def _discs(self, i: int, j: int) -> list[SegmentDisc]:
        key = (i, j)
        if key not in self.discs:
            ends = self.pieces(i, j)
            union = _union([d for d in (segment_disc(self.counts.shape, start, end,
                                                     radius_px=self.radius_px)
                                        for start, end in zip(ends[:-1], ends[1:], strict=True))
                            if d is not None])
            self.discs[key] = [] if union is None else [union]
        return self.discs[key]


def _union(discs: list[SegmentDisc]) -> SegmentDisc | None:
    """The cells of any of ``discs``, as one."""
    if len(discs) <= 1:
        return discs[0] if discs else None
    r0, c0 = min(d.row0 for d in discs), min(d.col0 for d in discs)
    r1 = max(d.row0 + d.mask.shape[0] for d in discs)
    c1 = max(d.col0 + d.mask.shape[1] for d in discs)
    mask = np.zeros((r1 - r0, c1 - c0), bool)
    for disc in discs:
        mask[_local(disc, r0, c0)] |= disc.mask
    return SegmentDisc(r0, c0, mask)


def _local(disc: SegmentDisc, r0: int, c0: int) -> tuple[slice, slice]:
    """``disc``'s window in a window whose corner is (r0, c0)."""
    return (slice(disc.row0 - r0, disc.row0 - r0 + disc.mask.shape[0]),
            slice(disc.col0 - c0, disc.col0 - c0 + disc.mask.shape[1]))


class LineOfSight:
    """Whether a link between two of the plan's points, with its waypoints (``pieces``), stays
    in ``centre_free``: every waypoint's cell (rounded, as ``metrics`` tests poses) and every
    piece (``lines_free``, as ``metrics`` tests links). Answers are cached."""

    def __init__(self, centre_free: np.ndarray, pieces: Pieces) -> None:
        self.mask = centre_free
        self.pieces = pieces
        self.blocked_sums = blocked_sums_of(centre_free)
        self.known: dict[tuple[int, int], bool] = {}

    def is_free(self, a: int, b: int) -> bool:
        key = (a, b)
        if key not in self.known:
            self.known[key] = self._box_free(a, b) or self._pieces_free(self.pieces(a, b))
        return self.known[key]

    def _pieces_free(self, points: np.ndarray) -> bool:
        inner = np.rint(points[1:-1]).astype(int)
        height, width = self.mask.shape
        if len(inner) and not (np.all((inner >= 0) & (inner < (height, width)))
                               and self.mask[inner[:, 0], inner[:, 1]].all()):
            return False
        return bool(lines_free(self.mask, points[:-1], points[1:]).all())

    def _box_free(self, a: int, b: int) -> bool:
        """Whether points a and b are pixels and the box they span holds no blocked pixel: then
        every rounded sample of every piece, and every waypoint, lies in that box."""
        (ra, ca), (rb, cb) = self.pieces.points[a], self.pieces.points[b]
        if not (ra.is_integer() and ca.is_integer() and rb.is_integer() and cb.is_integer()):
            return False
        r0, c0 = int(min(ra, rb)), int(min(ca, cb))
        r1, c1 = int(max(ra, rb)) + 1, int(max(ca, cb)) + 1
        height, width = self.mask.shape
        if r0 < 0 or c0 < 0 or r1 > height or c1 > width:
            return False
        sums = self.blocked_sums
        return bool(sums[r1, c1] - sums[r0, c1] - sums[r1, c0] + sums[r0, c0] == 0)
