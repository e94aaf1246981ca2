"""Grid-based TSP coverage: visit the centres of a square grid in the order of a short TSP path.

Source: ipa_room_exploration's ``GridPointExplorator`` (algorithm 1), described in Bormann et al.,
"Indoor coverage path planning: survey, implementation, analysis", ICRA 2018. As in ipa:
the room is rotated to its main wall direction (Hough histogram); grid points are the cell centres
of a grid with spacing ``floor(coverage_radius·√2)`` px and horizontal spacing one pixel less
("helps the TSP planner to avoid unnecessary rotations"), with ``completeCellTest`` for blocked
centres; the distances are grid-path lengths (straight line if free, else a shortest path on the
map downsampled by 4); the tour starts at the grid point nearest the start.

Defects of ipa fixed here:
- ipa's default TSP solver is nearest neighbour ("often 10-15 % longer than Concorde"); here the
  nearest-neighbour path is improved by 2-opt and Or-opt moves until no move shortens it (both
  with 16-nearest-neighbour lists beyond 600 points, building maps).
  On large tours the nearest-neighbour steps look among each node's straight-nearest nodes
  first (``NearestCandidates``: the same steps as scanning the whole row), and beyond 4,000
  nodes Or-opt keeps don't-look bits (``_or_opt_sweep_awake``).
- ipa plans a closed tour back to the start; a coverage path need not return, so this plans an
  open path from the start (the last edge costs nothing).
- ipa drops reachable cells of the wall band between grid points; extra points are added wherever a
  coverable cell is farther than the coverage radius from every grid point.
- ipa links consecutive points by straight segments that may cross obstacles; here such links
  follow grid paths through ``centre_free``.
"""

from __future__ import annotations

import math
import mmap
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from services.cpp_planner.geometry import GridSetup, grid_points, params_from
from services.cpp_planner.problem import CoverageProblem, StartUnreachable


@dataclass(frozen=True)
class GridTspParams:
    horizontal_spacing_delta_px: int = -1  # ipa: horizontal spacing = grid spacing − 1
    improvement_rounds: int = 100  # 2-opt + Or-opt sweeps; 0 = ipa's plain nearest neighbour
    wall_gap_tolerance_m: float = 0.03  # see GridSetup.gap_points; not in ipa


def plan(problem: CoverageProblem) -> np.ndarray:
    """(N, 3) ``[row, col, yaw_rad]`` poses through every grid point along a short open TSP path."""
    params = params_from(GridTspParams, problem.params)
    setup = GridSetup.of(problem)
    points = _coverage_points(problem, setup, params)
    first = setup.nearest_to_start(points)
    padded = padded_matrix(len(points), dtype=length_dtype(len(points)))
    setup.paths.distances(points, points, out=padded[:-1, :-1])
    order = open_tour(padded, first, rounds=params.improvement_rounds, is_padded=True,
                      points=points)
    return setup.poses(points[order])


def padded_matrix(n: int, *, dtype: type = np.float64) -> np.ndarray:
    """(n + 1, n + 1) zeros: an (n, n) distance matrix goes in ``[:-1, :-1]``; the last row and
    column are the free dummy end node of ``improve_open_path`` (no copy of a building map's
    hundreds of MB to add it). Large ones are anonymous memory maps that ask the kernel for
    huge pages (``MADV_HUGEPAGE``; zero-filled like ``np.zeros``): writing a building map's
    1-2 GB matrix otherwise costs a page fault per 4 kB."""
    size = (n + 1) * (n + 1) * np.dtype(dtype).itemsize
    if size < HUGE_PAGE_MIN_BYTES or not hasattr(mmap, "MADV_HUGEPAGE"):
        return np.zeros((n + 1, n + 1), dtype)
    buffer = mmap.mmap(-1, size)
    buffer.madvise(mmap.MADV_HUGEPAGE)
    return np.frombuffer(buffer, dtype=dtype).reshape(n + 1, n + 1)


HUGE_PAGE_MIN_BYTES = 64 << 20


def length_dtype(n: int) -> type:
    """float32 for the length matrix of a tour beyond ``LARGE_TOUR`` nodes (a building map's
    matrix is 1-2 GB in float64: half the memory to fault in, fill and read back), float64
    otherwise. float32 keeps lengths to 0.001 px up to 8,000 px; the sweeps then take a move
    only when it gains more than ``FLOAT32_MIN_GAIN`` px (``_min_gain``), so rounding cannot
    make a move and its undoing both look like gains."""
    return np.float32 if n > LARGE_TOUR else np.float64


LARGE_TOUR = 4000  # nodes beyond which lengths are float32 and Or-opt keeps don't-look bits
FLOAT32_MIN_GAIN = 0.01  # px: the least gain a move must make on a float32 matrix


def _min_gain(dist: np.ndarray) -> float:
    """The gain above which a sweep takes a move on ``dist``."""
    return FLOAT32_MIN_GAIN if dist.dtype == np.float32 else 1e-9


def _coverage_points(
    problem: CoverageProblem, setup: GridSetup, params: GridTspParams
) -> np.ndarray:
    """Reachable, useful grid points (original frame) plus the wall-band gap points."""
    spacing_px = math.floor(problem.grid_spacing_px)
    rotated = grid_points(
        setup.rotation.mask,
        spacing_px=spacing_px,
        horizontal_spacing_px=max(1, spacing_px + params.horizontal_spacing_delta_px),
    )
    points = np.unique(setup.to_original(rotated), axis=0) if len(rotated) else rotated
    points = points[setup.useful(points)]
    tolerance_px = params.wall_gap_tolerance_m / problem.resolution_m
    points = np.concatenate([points, setup.gap_points(points, tolerance_px=tolerance_px)])
    if len(points) == 0:
        raise StartUnreachable("no coverable cell can be reached from the start")
    return points


def open_tour(dist: np.ndarray, first: int, *, rounds: int, is_padded: bool = False,
              points: np.ndarray | None = None) -> np.ndarray:
    """Visiting order of an open path through every node, starting at ``first``.

    Nearest neighbour, then up to ``rounds`` sweeps of 2-opt and Or-opt (segments of 1–3 nodes,
    either orientation). ``dist`` is a symmetric (n, n) matrix of finite lengths (with
    ``is_padded``: ``padded_matrix`` holding it).
    """
    core = dist[:-1, :-1] if is_padded else dist
    candidates = None if points is None else NearestCandidates.of(core, points)
    return improve_open_path(nearest_neighbour(core, first, candidates=candidates), dist,
                             rounds=rounds, is_padded=is_padded, points=points)


def improve_open_path(order: np.ndarray, dist: np.ndarray, *, rounds: int,
                      is_padded: bool = False, points: np.ndarray | None = None) -> np.ndarray:
    """2-opt and Or-opt sweeps on an open path; the first node stays first.

    ``is_padded``: ``dist`` is a ``padded_matrix`` (n + 1, n + 1) whose last row and column
    are zeros, else it is (n, n) and is copied into one. ``points``: the nodes' (n, 2)
    positions when no length is shorter than the straight distance between them (a faster
    search of the neighbour lists, see ``_neighbour_lists``)."""
    if is_padded:
        with_end = dist
    else:
        n = len(dist)
        with_end = padded_matrix(n, dtype=dist.dtype.type)  # a free dummy end node: a tour
        with_end[:n, :n] = dist
    n = len(with_end) - 1
    tour = np.append(np.asarray(order, int), n)
    near = _neighbour_lists(with_end, points)
    awake = np.ones((3, n + 1), bool) if near is not None and n > LARGE_TOUR else None
    for _ in range(rounds):
        if near is None:
            improved = _two_opt_sweep(tour, with_end)
        else:
            improved = _two_opt_sweep_near(tour, with_end, near=near, awake=awake)
        if awake is None or near is None:
            improved |= _or_opt_sweep(tour, with_end, near=near)
        else:
            improved |= _or_opt_sweep_awake(tour, with_end, near=near, awake=awake)
        if not improved:
            break
    return tour[:-1]


def nearest_neighbour(dist: np.ndarray, first: int, *,
                      candidates: NearestCandidates | None = None) -> np.ndarray:
    """Greedy order: from ``first`` always to the nearest unvisited node (the lowest index of
    equally near ones). ``candidates``: lists that spare most steps the scan of a whole row."""
    n = len(dist)
    visited = np.zeros(n, bool)
    order = np.empty(n, int)
    node = first
    for k in range(n):
        order[k], visited[node] = node, True
        if k == n - 1:
            break
        if candidates is not None:
            ok = candidates.sure[node] & ~visited[candidates.nodes[node]]
            at = int(ok.argmax())
            if ok[at]:
                node = int(candidates.nodes[node, at])
                continue
        node = int(np.argmin(np.where(visited, np.inf, dist[node])))
    return order


@dataclass(frozen=True)
class NearestCandidates:
    """Each node's ``NEIGHBOUR_CANDIDATES`` straight-nearest nodes, ordered by length (then
    index), for ``nearest_neighbour`` on large tours: when no length is shorter than the
    straight distance, a listed node whose length is below the straight distance of the first
    node left out (``sure``) is nearer than every node outside the list, so the first unvisited
    sure one is the step a scan of the whole row would take (on a float32 matrix, up to its
    rounding: 0.001 px)."""

    nodes: np.ndarray  # (n, m) int
    sure: np.ndarray  # (n, m) bool

    @classmethod
    def of(cls, dist: np.ndarray, points: np.ndarray) -> NearestCandidates | None:
        """None for small tours (a row scan is cheap) or too few points."""
        n = len(points)
        m = NEIGHBOUR_CANDIDATES
        if n <= OR_OPT_FULL_SEARCH or n <= m + 1:
            return None
        straight, near = cKDTree(np.asarray(points, float)).query(points, k=m + 1)
        near = near[:, :m]
        length = dist[np.arange(n)[:, None], near]
        by_length = np.lexsort((near, length), axis=1)
        length = np.take_along_axis(length, by_length, axis=1)
        return cls(nodes=np.take_along_axis(near, by_length, axis=1),
                   sure=length < straight[:, m : m + 1])


def path_length(dist: np.ndarray, order: np.ndarray) -> float:
    """Length of the open path visiting ``order``."""
    return float(dist[order[:-1], order[1:]].sum())


def _two_opt_sweep(tour: np.ndarray, dist: np.ndarray) -> bool:
    """One pass of best-per-position 2-opt reversals, in place; tour[0] and tour[-1] stay."""
    improved = False
    n = len(tour)
    for i in range(n - 3):
        a, b = tour[i], tour[i + 1]
        c, d = tour[i + 2 : n - 1], tour[i + 3 : n]
        gain = dist[a, b] + dist[c, d] - dist[a, c] - dist[b, d]
        best = int(np.argmax(gain))
        if gain[best] > _min_gain(dist):
            j = i + 2 + best
            tour[i + 1 : j + 1] = tour[i + 1 : j + 1][::-1].copy()
            improved = True
    return improved


def _two_opt_sweep_near(tour: np.ndarray, dist: np.ndarray, *, near: np.ndarray,
                        awake: np.ndarray | None = None) -> bool:
    """``_two_opt_sweep`` with neighbour lists (large tours): for the edge (a, b) at i, only
    the edges (c, d) whose c is one of a's nearest nodes are tried (the usual restriction of
    2-opt: a sweep costs O(n·k), not O(n²)); the best of them is applied, as in the full sweep.

    The positions are evaluated a block at a time with numpy (``_first_two_opt``): the first
    position of the block with an improving move is the one a position-by-position sweep would
    apply next, since nothing changes the tour before it; after the move the sweep goes on
    from the next position, so the moves, their order and the tour are those of the plain loop.
    """
    improved = False
    n = len(tour)
    pos = np.empty(n, int)
    pos[tour] = np.arange(n)
    i, block = 0, _BLOCK_MIN
    while i < n - 3:
        found = _first_two_opt(tour, dist, near, pos, i, min(n - 3, i + block))
        if found is None:
            i, block = i + block, min(2 * block, _BLOCK_MAX)
            continue
        i, k = found
        tour[i + 1 : k + 1] = tour[i + 1 : k + 1][::-1].copy()
        pos[tour[i + 1 : k + 1]] = np.arange(i + 1, k + 1)
        if awake is not None:  # the two new edges' ends
            _wake(awake, tour, np.array([i, i + 1, k, k + 1]))
        improved = True
        i, block = i + 1, _BLOCK_MIN
    return improved


_BLOCK_MIN, _BLOCK_MAX = 16, 1024  # positions evaluated at once by the neighbour-list sweeps


def _first_two_opt(tour, dist, near, pos, lo: int, hi: int) -> tuple[int, int] | None:
    """The first i in [lo, hi) whose best neighbour-list 2-opt move gains > ``_min_gain``, and that
    move's k (reverse tour[i+1 : k+1]); the same arithmetic as one position at a time."""
    n = len(tour)
    at = np.arange(lo, hi)
    a, b = tour[at], tour[at + 1]
    j = pos[near[a]]  # (B, k+1)
    valid = (j >= at[:, None] + 2) & (j <= n - 2)
    jj = np.where(valid, j, 0)
    c, d = tour[jj], tour[jj + 1]
    gain = dist[a, b][:, None] + dist[c, d] - dist[a[:, None], c] - dist[b[:, None], d]
    gain = np.where(valid, gain, -np.inf)
    hit = np.flatnonzero(gain.max(axis=1) > _min_gain(dist))
    if len(hit) == 0:
        return None
    row = int(hit[0])
    return lo + row, int(jj[row, int(np.argmax(gain[row]))])


def _neighbour_lists(dist: np.ndarray, points: np.ndarray | None = None) -> np.ndarray | None:
    """Each node's ``OR_OPT_NEIGHBOURS`` nearest nodes (and itself) for Or-opt on large tours;
    None up to ``OR_OPT_FULL_SEARCH`` nodes (every edge is tried).

    With ``points`` (the (n − 1, 2) positions of the real nodes; the last node is the free
    dummy end), and when every length is at least the straight distance (grid paths, and the
    turn-weighted convex SPP costs), a row is searched among its ``NEIGHBOUR_CANDIDATES``
    straight-nearest nodes only, and kept when its k-th smallest length is shorter than the
    straight distance of the first node left out (so no node outside can be nearer); the other
    rows take the whole row. The same neighbour sets, except which of several equally far
    nodes fills the last places of a list.
    """
    n = len(dist)
    if n <= OR_OPT_FULL_SEARCH:
        return None
    k = min(OR_OPT_NEIGHBOURS, n - 1)
    real = n - 1
    if points is None or len(points) != real or real <= NEIGHBOUR_CANDIDATES + 1:
        return np.argpartition(dist, k, axis=1)[:, : k + 1]
    m = NEIGHBOUR_CANDIDATES
    straight, cand = cKDTree(np.asarray(points, float)).query(points, k=m + 1)
    cols = np.concatenate([cand[:, :m], np.full((real, 1), real)], axis=1)  # + the dummy end
    vals = dist[np.arange(real)[:, None], cols]
    part = np.argpartition(vals, k, axis=1)[:, : k + 1]
    near = np.take_along_axis(cols, part, axis=1)
    kth = np.take_along_axis(vals, part, axis=1).max(axis=1)
    whole = np.flatnonzero(~(kth < straight[:, m]))
    if len(whole):
        near[whole] = np.argpartition(dist[whole], k, axis=1)[:, : k + 1]
    return np.vstack([near, np.argpartition(dist[real], k)[: k + 1]])


NEIGHBOUR_CANDIDATES = 64  # straight-nearest nodes searched per row by ``_neighbour_lists``


def _or_opt_sweep(tour: np.ndarray, dist: np.ndarray, *, near: np.ndarray | None = None) -> bool:
    """One pass moving segments of 1–3 nodes to their best place, in place.

    Up to ``OR_OPT_FULL_SEARCH`` nodes every edge of the tour is a candidate place; beyond, only
    the edges at the ``OR_OPT_NEIGHBOURS`` nearest nodes of the segment's ends (the usual
    neighbour-list restriction: a sweep then costs O(n·k), not O(n²)).
    """
    improved = False
    n = len(tour)
    pos = np.empty(n, int)
    pos[tour] = np.arange(n)
    for length in (1, 2, 3):
        i, block = 1, _BLOCK_MIN
        while i + length < len(tour):
            if near is not None:  # skip, a block at a time, the positions with no move
                hi = min(len(tour) - length, i + block)
                first = _first_segment_move(tour, dist, near, pos, i, hi, length)
                if first is None:
                    i, block = hi, min(2 * block, _BLOCK_MAX)
                    continue
                i, block = first, _BLOCK_MIN
            moved = _move_segment(tour, dist, i, length, near=near, pos=pos)
            if moved:
                pos[tour] = np.arange(n)
            improved |= moved
            i += 0 if moved else 1
    return improved


def _or_opt_sweep_awake(tour: np.ndarray, dist: np.ndarray, *, near: np.ndarray,
                        awake: np.ndarray) -> bool:
    """``_or_opt_sweep`` (neighbour lists) with don't-look bits, for large tours: a segment is
    tried only while the bit of its first node for its length is set. A segment tried without
    a move clears its bit; a move sets the bits of the nodes within three places of the ends
    of every edge it changed (the segments that use those edges). The first sweep tries every
    segment, as the plain sweep; later ones only the few near the last changes (office_a: 16
    sweeps of 0.2 s each before). The moves are those of the plain sweep while every bit is
    set; the final tour is a local optimum for the segments tried, not a copy of the plain
    sweep's."""
    improved = False
    n = len(tour)
    pos = np.empty(n, int)
    pos[tour] = np.arange(n)
    for length in (1, 2, 3):
        bits = awake[length - 1]
        i = 1
        while i + length < n:
            at = i + np.flatnonzero(bits[tour[i : n - length]])
            if len(at) == 0:
                break
            block, start, first = _BLOCK_MIN, 0, None
            while start < len(at):
                chunk = at[start : start + block]
                first = _first_segment_move_at(tour, dist, near, pos, chunk, length)
                if first is not None:
                    bits[tour[chunk[chunk < first]]] = False
                    break
                bits[tour[chunk]] = False
                start, block = start + len(chunk), min(2 * block, _BLOCK_MAX)
            if first is None:
                break
            ends = np.array([first - 1, first, first + length - 1, first + length])
            touched = tour[ends]  # prev, head, tail, next: their places change
            if _move_segment(tour, dist, first, length, near=near, pos=pos):
                pos[tour] = np.arange(n)
                improved = True
                _wake(awake, tour, np.concatenate([pos[touched], pos[touched] + 1]))
            else:
                bits[tour[first]] = False
            i = first
    return improved


def _wake(awake: np.ndarray, tour: np.ndarray, places: np.ndarray) -> None:
    """Set the don't-look bits (every length) of the nodes from three places before to one
    after each of ``places``: the segments whose ends or neighbours sit there."""
    near = (np.asarray(places)[:, None] + np.arange(-3, 2)[None, :]).ravel()
    near = near[(near >= 1) & (near < len(tour) - 1)]
    awake[:, tour[near]] = True


def _first_segment_move(tour, dist, near, pos, lo: int, hi: int, length: int) -> int | None:
    """The first i in [lo, hi) where ``_move_segment`` (neighbour lists) would move the segment
    tour[i : i+length]: its arithmetic for a block of positions at once (numpy), so that the
    sweep calls it only where it moves (the tour before i is what the plain loop would see)."""
    return _first_segment_move_at(tour, dist, near, pos, np.arange(lo, hi), length)


def _first_segment_move_at(tour, dist, near, pos, at: np.ndarray, length: int) -> int | None:
    """``_first_segment_move`` over the ascending positions ``at``."""
    n = len(tour)
    head, tail = tour[at], tour[at + length - 1]
    prev, nxt = tour[at - 1], tour[at + length]
    saved = dist[prev, head] + dist[tail, nxt] - dist[prev, nxt]
    near_at = pos[np.concatenate([near[head], near[tail]], axis=1)]
    edges = np.concatenate([near_at - 1, near_at], axis=1)  # (B, 4(k+1))
    valid = (edges >= 0) & (edges < n - 1)
    valid &= (edges < at[:, None] - 1) | (edges >= at[:, None] + length)
    edges = np.where(valid, edges, 0)
    u, v = tour[edges], tour[edges + 1]
    h, t = head[:, None], tail[:, None]
    uv = dist[u, v]
    forward = np.where(valid, dist[u, h] + dist[t, v] - uv, np.inf).min(axis=1)
    backward = np.where(valid, dist[u, t] + dist[h, v] - uv, np.inf).min(axis=1)
    cost = np.where(backward < forward, backward, forward)
    hit = np.flatnonzero(saved - cost > _min_gain(dist))
    return int(at[hit[0]]) if len(hit) else None


OR_OPT_FULL_SEARCH = 600  # nodes; larger tours use neighbour lists in Or-opt
OR_OPT_NEIGHBOURS = 16


def _move_segment(tour: np.ndarray, dist: np.ndarray, i: int, length: int, *,
                  near: np.ndarray | None = None, pos: np.ndarray | None = None) -> bool:
    """Move tour[i : i+length] (maybe reversed) to its cheapest other edge if that saves length.

    With ``near`` (node → its nearest nodes) and ``pos`` (node → its index in ``tour``) only
    the edges at the neighbours of the segment's ends are tried.
    """
    seg = tour[i : i + length]
    head, tail = seg[0], seg[-1]
    prev, nxt = tour[i - 1], tour[i + length]
    saved = dist[prev, head] + dist[tail, nxt] - dist[prev, nxt]
    if near is None or pos is None:
        edges = np.arange(len(tour) - 1)
    else:
        at = pos[np.concatenate([near[head], near[tail]])]
        edges = np.concatenate([at - 1, at])  # repeats are harmless to argmin
        edges = edges[(edges >= 0) & (edges < len(tour) - 1)]
    edges = edges[(edges < i - 1) | (edges >= i + length)]  # not the edges touching the segment
    if len(edges) == 0:
        return False
    u, v = tour[edges], tour[edges + 1]  # edge k joins tour[k] and tour[k + 1]
    forward = dist[u, head] + dist[tail, v] - dist[u, v]
    backward = dist[u, tail] + dist[head, v] - dist[u, v]
    k_fwd, k_bwd = int(np.argmin(forward)), int(np.argmin(backward))
    reverse = backward[k_bwd] < forward[k_fwd]
    best, cost = (k_bwd, backward[k_bwd]) if reverse else (k_fwd, forward[k_fwd])
    if saved - cost <= _min_gain(dist):
        return False
    k = int(edges[best])
    piece = seg[::-1].copy() if reverse else seg.copy()
    rest = np.concatenate([tour[:i], tour[i + length :]])
    at_end = k + 1 if k < i else k + 1 - length  # position of edge k's far end in ``rest``
    tour[:] = np.concatenate([rest[:at_end], piece, rest[at_end:]])
    return True
