"""Pure parts of convex_spp: the implied-row reduction of V and the turn factor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from services.cpp_planner.algorithms import convex_spp


def _row_sets(v: csr_matrix) -> list[frozenset[int]]:
    return [frozenset(v.indices[v.indptr[i] : v.indptr[i + 1]].tolist()) for i in range(v.shape[0])]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_essential_rows_keep_the_covering_constraints(seed):
    rng = np.random.default_rng(seed)
    sets = [rng.choice(40, size=int(rng.integers(1, 7)), replace=False) for _ in range(300)]
    sets += sets[:50]  # repeats
    rows = np.repeat(np.arange(len(sets)), [len(s) for s in sets])
    v = csr_matrix((np.ones(len(rows)), (rows, np.concatenate(sets))), shape=(len(sets), 40))
    kept = _row_sets(convex_spp.essential_rows(v))
    original = _row_sets(v)
    assert len(kept) == len(set(kept)) and set(kept) <= set(original)
    # every row removed is implied: it holds all the candidates of some kept row
    assert all(any(k <= row for k in kept) for row in original)
    # and none of the kept ones is implied by another
    assert not any(a < b for a in kept for b in kept)


def test_essential_rows_of_an_empty_matrix():
    v = csr_matrix((0, 5))
    assert convex_spp.essential_rows(v).shape == (0, 5)


@pytest.mark.parametrize("axis_rad", [0.0, 0.37, -1.2, math.pi / 2, 3.0])
def test_turn_factor_is_the_folded_link_angle(axis_rad):
    """1 + turn/π with turn = |angle(exp(2i(link − axis)))| / 2, the angle in [0, π/2] between
    the link's line and the axis."""
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 300, (200, 2)).round()
    step = pts[None, :, :] - pts[:, None, :]
    link = np.arctan2(-step[..., 0], step[..., 1])
    folded = np.abs(np.angle(np.exp(2j * (link - axis_rad)))) / 2
    moving = np.hypot(step[..., 0], step[..., 1]) > 0
    got = convex_spp.turn_factors(pts, pts, axis_rad)
    np.testing.assert_allclose(got[moving], (1 + folded / np.pi)[moving], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(got, got.T)  # the same for both directions of a link
