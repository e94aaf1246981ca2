"""The neighbour-list tour sweeps of grid_tsp (building maps) against plain reference loops.

The block-at-a-time numpy sweeps must make the same moves in the same order as evaluating one
position at a time; the candidate-searched neighbour lists must hold equally near nodes as the
full-row ones; a padded matrix must give the same tour as the (n, n) one.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from services.cpp_planner.algorithms import grid_tsp


def _reference_two_opt_near(tour, dist, near) -> bool:
    improved, n = False, len(tour)
    pos = np.empty(n, int)
    pos[tour] = np.arange(n)
    for i in range(n - 3):
        a, b = tour[i], tour[i + 1]
        j = pos[near[a]]
        j = j[(j >= i + 2) & (j <= n - 2)]
        if len(j) == 0:
            continue
        c, d = tour[j], tour[j + 1]
        gain = dist[a, b] + dist[c, d] - dist[a, c] - dist[b, d]
        best = int(np.argmax(gain))
        if gain[best] > 1e-9:
            k = int(j[best])
            tour[i + 1 : k + 1] = tour[i + 1 : k + 1][::-1].copy()
            pos[tour[i + 1 : k + 1]] = np.arange(i + 1, k + 1)
            improved = True
    return improved


def _reference_or_opt_near(tour, dist, near) -> bool:
    improved, n = False, len(tour)
    pos = np.empty(n, int)
    pos[tour] = np.arange(n)
    for length in (1, 2, 3):
        i = 1
        while i + length < len(tour):
            moved = grid_tsp._move_segment(tour, dist, i, length, near=near, pos=pos)
            if moved:
                pos[tour] = np.arange(n)
            improved |= moved
            i += 0 if moved else 1
    return improved


def _reference_open_tour(dist, first, *, rounds=100):
    n = len(dist)
    with_end = np.zeros((n + 1, n + 1))
    with_end[:n, :n] = dist
    tour = np.append(grid_tsp.nearest_neighbour(dist, first), n)
    k = grid_tsp.OR_OPT_NEIGHBOURS
    near = np.argpartition(with_end, k, axis=1)[:, : k + 1]
    for _ in range(rounds):
        improved = _reference_two_opt_near(tour, with_end, near)
        improved |= _reference_or_opt_near(tour, with_end, near)
        if not improved:
            break
    return tour[:-1]


def _instance(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2)) * 400
    # detours: lengths ≥ straight, symmetric, no ties (as grid-path lengths behind walls)
    factor = 1.0 + 0.5 * rng.random((n, n)) * (rng.random((n, n)) < 0.2)
    factor = (factor + factor.T) / 2
    return pts, cdist(pts, pts) * factor


@pytest.mark.parametrize("seed", [0, 1])
def test_block_sweeps_make_the_moves_of_the_plain_loops(seed):
    pts, dist = _instance(seed, grid_tsp.OR_OPT_FULL_SEARCH + 150)
    expected = _reference_open_tour(dist, first=3)
    got = grid_tsp.open_tour(dist, 3, rounds=100)
    assert np.array_equal(got, expected)
    assert sorted(got) == list(range(len(dist))) and got[0] == 3


def test_padded_matrix_and_candidate_lists_give_the_same_tour():
    pts, dist = _instance(2, grid_tsp.OR_OPT_FULL_SEARCH + 200)
    padded = grid_tsp.padded_matrix(len(dist))
    padded[:-1, :-1] = dist
    assert np.array_equal(grid_tsp.open_tour(padded, 0, rounds=100, is_padded=True, points=pts),
                          grid_tsp.open_tour(dist, 0, rounds=100))


def test_candidate_neighbour_lists_hold_equally_near_nodes():
    pts, dist = _instance(3, 900)
    padded = grid_tsp.padded_matrix(len(dist))
    padded[:-1, :-1] = dist
    full = grid_tsp._neighbour_lists(padded)
    fast = grid_tsp._neighbour_lists(padded, pts)
    assert full.shape == fast.shape
    np.testing.assert_array_equal(np.sort(np.take_along_axis(padded, full, 1), axis=1),
                                  np.sort(np.take_along_axis(padded, fast, 1), axis=1))
    assert all(i in row for i, row in enumerate(fast[:-1]))  # each list holds its node


def test_large_padded_matrix_is_zero_filled_and_writable():
    n = int(np.sqrt(grid_tsp.HUGE_PAGE_MIN_BYTES / 8)) + 1
    m = grid_tsp.padded_matrix(n)
    assert m.shape == (n + 1, n + 1) and m.flags.writeable
    assert not m[-1].any() and not m[:, -1].any()
    m[:-1, :-1] = 1.0
    assert m[0, 0] == 1.0 and m[-1, -1] == 0.0


@pytest.mark.parametrize("first", [0, 137, 799])
def test_candidate_nearest_neighbour_is_the_row_scan_with_ties(first):
    """On a lattice (many equally near nodes) with a few detours, the candidate lists give the
    row scan's order: the lowest index of equally near unvisited nodes, dead ends included."""
    rows, cols = np.divmod(np.arange(800), 40)
    pts = np.stack([rows * 8.0, cols * 7.0], axis=1)
    dist = cdist(pts, pts)
    rng = np.random.default_rng(first)
    detour = rng.random(dist.shape) < 0.05
    dist = np.where(detour | detour.T, dist * 1.5, dist)
    candidates = grid_tsp.NearestCandidates.of(dist, pts)
    assert candidates is not None
    np.testing.assert_array_equal(
        grid_tsp.nearest_neighbour(dist, first, candidates=candidates),
        grid_tsp.nearest_neighbour(dist, first))


@pytest.mark.parametrize("seed", [4, 5])
def test_dont_look_bits_give_a_tour_as_short_as_the_full_sweeps(seed, monkeypatch):
    """Large tours (building maps) skip the Or-opt segments whose ends did not change: the tour
    is a permutation from the same first node, within 1 % of the full sweeps' length, and the
    full sweeps find almost nothing left to improve on it."""
    pts, dist = _instance(seed, 900)
    full = grid_tsp.open_tour(dist, 7, rounds=100, points=pts)
    monkeypatch.setattr(grid_tsp, "LARGE_TOUR", 500)
    fast = grid_tsp.open_tour(dist, 7, rounds=100, points=pts)
    assert fast[0] == 7 and sorted(fast) == list(range(len(dist)))
    length_fast, length_full = grid_tsp.path_length(dist, fast), grid_tsp.path_length(dist, full)
    assert length_fast <= 1.01 * length_full
    monkeypatch.setattr(grid_tsp, "LARGE_TOUR", 10**9)
    polished = grid_tsp.improve_open_path(fast, dist, rounds=100, points=pts)
    assert grid_tsp.path_length(dist, polished) >= 0.995 * length_fast


def test_a_float32_length_matrix_gives_a_tour_as_short():
    """Building maps keep their lengths in float32 (``length_dtype``); the sweeps then take
    only moves that gain more than ``FLOAT32_MIN_GAIN``: the tour ends (no cycling on rounding)
    within 0.5 % of the float64 one."""
    pts, dist = _instance(6, 900)
    assert grid_tsp.length_dtype(grid_tsp.LARGE_TOUR + 1) is np.float32
    assert grid_tsp.length_dtype(grid_tsp.LARGE_TOUR) is np.float64
    padded = grid_tsp.padded_matrix(len(dist), dtype=np.float32)
    padded[:-1, :-1] = dist
    assert padded.dtype == np.float32 and not padded[-1].any()
    tour32 = grid_tsp.open_tour(padded, 0, rounds=100, is_padded=True, points=pts)
    tour64 = grid_tsp.open_tour(dist, 0, rounds=100, points=pts)
    assert sorted(tour32) == list(range(len(dist))) and tour32[0] == 0
    assert grid_tsp.path_length(dist, tour32) <= 1.005 * grid_tsp.path_length(dist, tour64)
