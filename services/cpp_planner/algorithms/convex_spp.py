"""Convex sensor placement coverage: the fewest poses that cover the area, then a short tour.

Source: M. A. Arain, M. Cirillo, V. Hernandez Bennetts, E. Schaffernicht, M. Trincavelli,
A. J. Lilienthal, "Efficient measurement planning for remote gas sensing with mobile robots",
ICRA 2015, as implemented by ipa_room_exploration's ``convexSPPExplorator`` (algorithm 4;
Bormann et al., ICRA 2018). As in ipa (footprint mode, one pose per cell): candidate poses are the
centres of a grid of ``cell_size = floor(coverage_radius·√2)`` px on the rotated room;
V[i, j] = 1 when cell i lies within the coverage radius of pose j with a free line of sight; the
re-weighted ℓ1 relaxation  min (W∘C)ᵀ1  s.t.  V·C ≥ 1, 0 ≤ C ≤ 1,  W ← ε/(ε + C),
ε_k = (1/(e − 1))^(1 + 0.1·(k − 1)), runs until the count of C ≤ 0.01 has not grown for 7
iterations (at most 150); then the integer set cover over the candidates with C > 0 picks the
poses; the tour is the shortest repetitive-nearest-neighbour tour over grid-path lengths ×
(1 + turn/π), started at the chosen pose nearest the start. LPs: scipy ``linprog(method="highs")``;
the integer program: scipy ``milp`` (HiGHS) in place of ipa's Coin-OR Cbc.

Defects of ipa fixed here:
- ipa's cells to cover are the grid centres themselves, which leaves the wall band uncovered; here
  the cells to cover are the reachable coverable pixels sampled at half the coverage radius, and
  wall-band candidates (the admissible centres nearest the band) join the grid candidates.
  Cells the tour's sweep still misses get points inserted into the tour where they add the
  least length (``GridSetup.with_gaps(is_inserted=True)``).
- ipa's ε exponent is truncated to an integer; here it decreases every iteration, as written.
- The repetitive-NN tour (from at most ``max_tour_starts`` evenly spread poses, fewer beyond
  447 poses so that the starts cost ≤ 4e7 steps: building maps) is improved by 2-opt and
  Or-opt, and it is an open path from the start.
- The turn factor compares the link with the room's main axis (folded to [0, π/2]) so the matrix
  stays symmetric; links that would cross obstacles follow grid paths.
- Rows of V that other rows imply (repeats, supersets) are dropped before the LPs
  (``essential_rows``): the same feasible sets, a fifth of the LP time on building maps.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import LinearConstraint, linprog, milp
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from services.cpp_planner.algorithms.grid_tsp import (
    NearestCandidates,
    improve_open_path,
    length_dtype,
    nearest_neighbour,
    padded_matrix,
)
from services.cpp_planner.geometry import (
    GridSetup,
    grid_points,
    lines_free,
    main_direction_rad,
    params_from,
)
from services.cpp_planner.problem import CoverageProblem, PlanningTimeout


@dataclass(frozen=True)
class ConvexSppParams:
    cell_size_px: float = 0.0  # 0 = floor(coverage_radius·√2 / resolution), as ipa
    sparsity_check_range: int = 7  # iterations without sparsity gain before stopping
    max_iterations: int = 150  # re-weighting iterations
    sparsity_threshold: float = 0.01  # C below this counts as "off"
    target_step_px: float = 0.0  # sampling of the cells to cover; 0 = coverage radius / 2
    improvement_rounds: int = 100  # 2-opt + Or-opt sweeps on the tour; 0 = ipa's repetitive NN
    max_tour_starts: int = 200  # repetitive NN from at most this many poses (ipa: all)
    wall_gap_tolerance_m: float = 0.03  # see GridSetup.gap_points; not in ipa


TOUR_START_BUDGET = 4e7  # n_starts · n² of the repetitive NN (all starts up to 447 poses)


def plan(problem: CoverageProblem) -> np.ndarray:
    """(N, 3) ``[row, col, yaw_rad]`` poses through a minimal covering set of grid poses."""
    params = params_from(ConvexSppParams, problem.params)
    setup = GridSetup.of(problem)
    tolerance_px = params.wall_gap_tolerance_m / problem.resolution_m
    candidates = _candidates(problem, setup, params, tolerance_px=tolerance_px)
    targets = _targets(setup, params)
    visibility = essential_rows(_visibility(problem, candidates, targets, reach_px=setup.reach_px))
    chosen = candidates[_set_cover(visibility, _relaxed_weights(visibility, params))]
    order = _tour(problem, setup, chosen, params)
    return setup.poses(setup.with_gaps(chosen[order], tolerance_px=tolerance_px, is_inserted=True))


def _candidates(problem, setup: GridSetup, params: ConvexSppParams, *, tolerance_px: float):
    """Grid-cell centres (original frame, useful, reachable) plus wall-band centres."""
    cell_px = params.cell_size_px or math.floor(problem.grid_spacing_px)
    rotated = grid_points(setup.rotation.mask, spacing_px=cell_px)
    grid = np.unique(setup.to_original(rotated), axis=0) if len(rotated) else rotated
    grid = grid[setup.useful(grid)]
    both = np.concatenate([grid, setup.gap_points(grid, tolerance_px=tolerance_px)])
    return np.unique(both, axis=0)


def _targets(setup: GridSetup, params: ConvexSppParams) -> np.ndarray:
    """(T, 2) coverable pixels reachable from the start, sampled on a square lattice."""
    step = max(1, int(params.target_step_px or setup.reach_px / 2))
    region = setup.coverable
    sampled = np.zeros_like(region)
    sampled[::step, ::step] = region[::step, ::step]
    return np.argwhere(sampled)


def _visibility(problem, candidates, targets, *, reach_px: float) -> csr_matrix:
    """Sparse (T', C) V: target within reach of a candidate with a free line of sight.

    Targets no candidate sees are dropped (the wall-gap pass picks them up).
    """
    pairs = cKDTree(candidates).query_ball_point(targets, r=reach_px)
    t_idx = np.repeat(np.arange(len(targets)), [len(p) for p in pairs])
    c_idx = np.fromiter((c for p in pairs for c in p), int, count=len(t_idx))
    seen = lines_free(problem.free, targets[t_idx], candidates[c_idx], step_px=1.0)
    t_idx, c_idx = t_idx[seen], c_idx[seen]
    kept, t_row = np.unique(t_idx, return_inverse=True)
    return csr_matrix((np.ones(len(t_idx)), (t_row, c_idx)), shape=(len(kept), len(candidates)))


def essential_rows(visibility: csr_matrix) -> csr_matrix:
    """V without the rows that other rows imply: a target seen by a superset of the candidates
    that see another target is covered whenever that one is (and a repeated row once is
    enough). The LP and the set cover keep their feasible sets; on office_a 148,738 rows become
    11,462 and the re-weighting LPs take 0.6 s instead of 2.9 s.

    Repeats go first (numpy), then the rows holding a candidate that is some target's only
    one (numpy), then the rest are tested subset by subset; rows of more than
    ``DOMINANCE_MAX_SIZE`` candidates are kept untested (keeping an implied row is harmless)."""
    v = visibility.tocsr()
    v.sort_indices()
    counts = np.diff(v.indptr)
    if v.shape[0] == 0 or counts.max(initial=0) == 0:
        return v
    padded = np.full((v.shape[0], int(counts.max())), -1, np.int64)
    row_of = np.repeat(np.arange(v.shape[0]), counts)
    padded[row_of, np.arange(v.nnz) - v.indptr[row_of]] = v.indices
    _, first = np.unique(padded, axis=0, return_index=True)
    first.sort()
    only = np.zeros(v.shape[1], bool)  # candidates that are some target's only one
    only[v.indices[v.indptr[:-1][counts == 1]]] = True
    holds_only = np.zeros(v.shape[0], bool)
    np.logical_or.at(holds_only, row_of, only[v.indices])
    rest = first[~holds_only[first] | (counts[first] == 1)]
    rows = {int(i): tuple(v.indices[v.indptr[i] : v.indptr[i + 1]].tolist()) for i in rest}
    sets = set(rows.values())
    keep = [i for i, row in rows.items()
            if not 2 < len(row) <= DOMINANCE_MAX_SIZE  # (a pair's singletons are gone)
            or not any(sub in sets for size in range(2, len(row))
                       for sub in itertools.combinations(row, size))]
    return v[np.asarray(keep, int)]


DOMINANCE_MAX_SIZE = 8  # candidates in a row beyond which ``essential_rows`` keeps it untested


def _relaxed_weights(visibility: csr_matrix, params: ConvexSppParams) -> np.ndarray:
    """C of the re-weighted ℓ1 relaxation (Arain et al. 2015), after it stops sparsifying."""
    n = visibility.shape[1]
    weights, best_sparsity, since_best, c = np.ones(n), -1, 0, np.ones(n)
    for k in range(1, params.max_iterations + 1):
        result = linprog(weights, A_ub=-visibility, b_ub=-np.ones(visibility.shape[0]),
                         bounds=(0.0, 1.0), method="highs")
        if result.status != 0:
            raise PlanningTimeout(f"sensor-placement LP failed: {result.message}")
        c = result.x
        sparsity = int((c <= params.sparsity_threshold).sum())
        best_sparsity, since_best = (sparsity, 0) if sparsity > best_sparsity else (
            best_sparsity, since_best + 1)
        if since_best >= params.sparsity_check_range:
            break
        epsilon = (1.0 / (math.e - 1.0)) ** (1.0 + 0.1 * (k - 1))
        weights = epsilon / (epsilon + c)
    return c


def _set_cover(visibility: csr_matrix, relaxed: np.ndarray) -> np.ndarray:
    """Indices of the fewest candidates (among C > 0) that see every target (binary program)."""
    keep = np.flatnonzero(relaxed > 1e-9)
    sub = visibility[:, keep]
    constraint = LinearConstraint(sub, lb=np.ones(sub.shape[0]), ub=np.inf)
    result = milp(np.ones(len(keep)), constraints=constraint, integrality=np.ones(len(keep)),
                  bounds=(0, 1))
    if result.x is None:
        raise PlanningTimeout(f"set-cover program found no solution: {result.message}")
    return keep[result.x > 0.5]


def turn_factors(from_rc: np.ndarray, to_rc: np.ndarray, axis_rad: float) -> np.ndarray:
    """(F, T) 1 + turn/π of each link from a ``from_rc`` point to a ``to_rc`` point, the turn
    being the angle in [0, π/2] between the link's line and the room's main axis.

    That angle is atan2(|cross|, |dot|) of the link with the axis' unit vector: one arctan2 per
    link (the fold |angle(exp(2i·δ))| / 2 of the link's angle δ took three, and a sine and a
    cosine); the two agree to 1e-15 rad."""
    d_row = to_rc[None, :, 0] - from_rc[:, None, 0]
    d_col = to_rc[None, :, 1] - from_rc[:, None, 1]
    cos_a, sin_a = math.cos(axis_rad), math.sin(axis_rad)
    # the link in x-y is (d_col, −d_row); the axis is (cos a, sin a)
    dot = d_col * cos_a - d_row * sin_a
    cross = d_row * cos_a + d_col * sin_a
    turn = np.arctan2(np.abs(cross, out=cross), np.abs(dot, out=dot), out=dot)
    turn *= 1.0 / np.pi
    turn += 1.0
    return turn


def _tour(problem, setup: GridSetup, chosen: np.ndarray, params: ConvexSppParams) -> np.ndarray:
    """Open visiting order: best repetitive-NN tour, from the pose nearest the start, improved."""
    n = len(chosen)
    # the tour improvement's dummy end node (no copy of the matrix); float32 on building maps
    padded = padded_matrix(n, dtype=length_dtype(n))
    cost = padded[:-1, :-1]
    setup.paths.distances(chosen, chosen, out=cost)
    axis_rad = main_direction_rad(problem.free, resolution_m=problem.resolution_m)
    # cost = dist · (1 + turn/π), a block of rows at a time; the factor is symmetric, so each
    # block's columns from its diagonal on, applied to the mirror entries as well
    for lo in range(0, n, 512):
        hi = min(lo + 512, n)
        factor = turn_factors(chosen[lo:hi], chosen[lo:], axis_rad)
        cost[lo:hi, lo:] *= factor
        cost[hi:, lo:hi] *= factor[:, hi - lo :].T
    # ipa's repetitive nearest neighbour starts from every pose; beyond ``max_tour_starts``
    # poses (building maps) from that many, spread evenly: N tours of N² each would dominate
    n_starts = min(n, params.max_tour_starts, max(8, int(TOUR_START_BUDGET // max(n * n, 1))))
    starts = np.unique(np.linspace(0, n - 1, n_starts).astype(int))
    candidates = NearestCandidates.of(cost, chosen)  # cost ≥ dist ≥ straight
    tours = [nearest_neighbour(cost, s, candidates=candidates) for s in starts]
    closed = [cost[t, np.roll(t, -1)].sum() for t in tours]
    best = tours[int(np.argmin(closed))]
    first = setup.nearest_to_start(chosen)
    start_at = int(np.flatnonzero(best == first)[0])
    return improve_open_path(np.roll(best, -start_at), padded, rounds=params.improvement_rounds,
                             is_padded=True, points=chosen)  # cost ≥ dist ≥ straight
