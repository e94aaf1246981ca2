"""Grid geometry shared by the coverage planners: main direction, rotation, grids, grid paths.

Follows ipa_room_exploration's shared helpers (Bormann et al., "Indoor coverage path planning:
survey, implementation, analysis", ICRA 2018): ``RoomRotator`` (main wall direction, rotation about
the free-space bounding box), ``GridGenerator`` + ``completeCellTest`` (cell-centre grids), the
A*-on-a-quarter-resolution-map distance matrix, and ``transformPointPathToPosePath``.

Array layouts, once: points are (N, 2) arrays of ``(row, col)`` pixels of the mask they belong to
(image convention, see ``common.grid``); poses are (N, 3) ``[row, col, yaw_rad]`` with yaw in the
*map frame* (counter-clockwise from +col, +y = −row). Angles of directions (``main_direction_rad``,
``RotatedGrid``) are map-frame too and folded into [0, π).

Path search (``GridPaths``): 8-connected shortest paths with scipy.sparse.csgraph.dijkstra. Chosen
over scikit-image ``graph.MCP`` / ``pyastar2d`` because scipy is already a dependency and, measured
on a 700×700 HouseExpo plan, a distance matrix of 300 grid points costs well under a second on the
quarter-resolution graph (ipa's own downsampling), while a full-resolution path query restricted to
a corridor around the coarse path costs a few milliseconds.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeVar

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from common.grid import image_yaw_to_world
from services.cpp_planner.problem import (
    CoverageProblem,
    InvalidRequest,
    NoCoverableArea,
    StartUnreachable,
    coverable_target,
)

P = TypeVar("P")

_STEPS_8 = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))  # raster order
_STEP_LENGTHS = np.hypot(*np.array(_STEPS_8, float).T)
_RING_3X3 = np.ones((3, 3), np.uint8)
_STEPS_ROW, _STEPS_COL = (np.array(v) for v in zip(*_STEPS_8, strict=True))
# the diagonal steps of ``_STEPS_8`` and, for each, the orthogonal step of its row and its col
_DIAGONALS = np.array([k for k, (dr, dc) in enumerate(_STEPS_8) if dr and dc])
_DIAGONAL_ROWS = np.array([_STEPS_8.index((_STEPS_8[k][0], 0)) for k in _DIAGONALS])
_DIAGONAL_COLS = np.array([_STEPS_8.index((0, _STEPS_8[k][1])) for k in _DIAGONALS])


# ---------------------------------------------------------------------------------------------
# Main direction and rotation (ipa RoomRotator)
# ---------------------------------------------------------------------------------------------


def main_direction_rad(free: np.ndarray, *, resolution_m: float = 0.05) -> float:
    """Dominant wall direction of a free-space mask (map frame, in [0, π)), as ipa's RoomRotator.

    Canny(50, 150) on the mask, then HoughLinesP with min length 1.0, 0.8, … 0.2 m until ≥ 4 lines,
    then a 36-bin histogram over [0, π) weighted by line length; the answer is the length-weighted
    mean angle inside the fullest bin. Returns 0 when no line is found.
    """
    edges = cv2.Canny(free.astype(np.uint8) * 255, 50, 150, apertureSize=3)
    lines = np.zeros((0, 4))
    for min_length_m in (1.0, 0.8, 0.6, 0.4, 0.2):
        length_px = min_length_m / resolution_m
        found = cv2.HoughLinesP(
            edges, 1, np.pi / 180, max(1, int(length_px)),
            minLineLength=length_px, maxLineGap=1.5 * length_px,
        )
        lines = np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(float)
        if len(lines) >= 4:
            break
    d_col, d_row = lines[:, 2] - lines[:, 0], lines[:, 3] - lines[:, 1]
    length = np.hypot(d_col, d_row)
    if not np.any(length > 0):
        return 0.0
    angle = np.mod(image_yaw_to_world(d_row, d_col), np.pi)
    bins = np.minimum((angle / (np.pi / 36)).astype(int), 35)
    best = int(np.argmax(np.bincount(bins, weights=length, minlength=36)))
    in_bin = bins == best
    return float(np.average(angle[in_bin], weights=length[in_bin]) % np.pi)


@dataclass(frozen=True)
class RotatedGrid:
    """A mask rotated so that a map-frame direction becomes +col, on a canvas that holds all of it.

    The rotation is about the centre of the mask's True bounding box (as ipa). Sampling is nearest
    neighbour, so every True pixel of ``mask`` maps back (rounded) onto a True pixel of the input.
    """

    mask: np.ndarray  # bool (H', W'), rotated
    forward: np.ndarray  # 2×3 affine, original (col, row) → rotated (col, row)
    original_shape: tuple[int, int]

    @classmethod
    def of(cls, mask: np.ndarray, angle_rad: float) -> RotatedGrid:
        box = _bounding_box(mask)
        if box is None:
            return cls(mask.copy(), np.array([[1.0, 0, 0], [0, 1.0, 0]]), mask.shape)
        r0, r1, c0, c1 = box
        centre = ((c0 + c1 - 1) / 2.0, (r0 + r1 - 1) / 2.0)
        forward = cv2.getRotationMatrix2D(centre, -math.degrees(angle_rad), 1.0)
        h, w = mask.shape
        corners = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], float) - [0.5, 0.5, 0]
        moved = corners @ forward.T
        forward[:, 2] -= moved.min(axis=0) - 0.5
        size = np.ceil(moved.max(axis=0) - moved.min(axis=0)).astype(int) + 1
        rotated = cv2.warpAffine(
            mask.astype(np.uint8), forward, (int(size[0]), int(size[1])), flags=cv2.INTER_NEAREST
        )
        return cls(rotated > 0, forward, mask.shape)

    def warp(self, mask: np.ndarray) -> np.ndarray:
        """Another mask of the input's shape, rotated like this one (nearest neighbour)."""
        h, w = self.mask.shape
        return cv2.warpAffine(np.asarray(mask, np.uint8), self.forward, (w, h),
                              flags=cv2.INTER_NEAREST) > 0

    def from_original(self, rc: np.ndarray) -> np.ndarray:
        """(N, 2) fractional (row, col) of the input mask → rotated (row, col)."""
        return _apply_affine(self.forward, rc)

    def to_original(self, rc: np.ndarray) -> np.ndarray:
        """(N, 2) fractional (row, col) of the rotated mask → input (row, col)."""
        return _apply_affine(cv2.invertAffineTransform(self.forward), rc)


def _apply_affine(affine: np.ndarray, rc: np.ndarray) -> np.ndarray:
    rc = np.asarray(rc, float).reshape(-1, 2)
    xy = rc[:, ::-1] @ affine[:, :2].T + affine[:, 2]
    return xy[:, ::-1]


# ---------------------------------------------------------------------------------------------
# Grids of cell centres (ipa GridGenerator + completeCellTest)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CellLattice:
    """Square cells of ``spacing_px`` from the mask's bounding-box corner, and their centres."""

    centres: np.ndarray  # float (I, J, 2) row, col of each cell's (possibly moved) centre
    free: np.ndarray  # bool (I, J): the cell holds at least one mask pixel


def cell_lattice(
    mask: np.ndarray, *, spacing_px: float, horizontal_spacing_px: float | None = None
) -> CellLattice:
    """ipa's cell grid: centres at ``min + spacing/2 + k·spacing``, ``completeCellTest`` if blocked.

    A cell whose centre pixel is blocked but which holds mask pixels gets, as its centre, the most
    central free pixel of the cell (maximum of the distance transform inside the cell).
    """
    if spacing_px < 1:
        raise InvalidRequest(f"grid spacing must be ≥ 1 px, got {spacing_px:.3f}")
    box = _bounding_box(mask)
    if box is None:
        return CellLattice(np.zeros((0, 0, 2)), np.zeros((0, 0), bool))
    row_edges = _cell_edges(box[0], box[1] - 1, spacing_px)
    col_edges = _cell_edges(box[2], box[3] - 1, horizontal_spacing_px or spacing_px)
    # vectorised ``_cell_centre``: the centre pixel where it is free, the slow search elsewhere
    r0, c0 = row_edges[:-1], col_edges[:-1]
    mid_r = r0 + (np.minimum(row_edges[1:], mask.shape[0]) - r0) // 2  # as the sliced patch
    mid_c = c0 + (np.minimum(col_edges[1:], mask.shape[1]) - c0) // 2
    free = mask[mid_r[:, None], mid_c[None, :]]
    centres = np.zeros((len(r0), len(c0), 2))
    centres[..., 0], centres[..., 1] = mid_r[:, None], mid_c[None, :]
    holds = np.logical_or.reduceat(np.logical_or.reduceat(mask, r0, axis=0), c0, axis=1)
    blocked = np.argwhere(holds & ~free)
    if len(blocked):
        centres[blocked[:, 0], blocked[:, 1]] = _blocked_cell_centres(mask, row_edges, col_edges,
                                                                      blocked)
        free[blocked[:, 0], blocked[:, 1]] = True
    return CellLattice(centres, free)


def _blocked_cell_centres(mask: np.ndarray, row_edges: np.ndarray, col_edges: np.ndarray,
                          blocked: np.ndarray) -> np.ndarray:
    """(K, 2) ``_cell_centre`` of the (K, 2) (i, j) cells, which hold a mask pixel but not at
    their centre, in mask pixels: with one distance transform for all of them.

    Each such cell is copied into its own tile of a canvas (one row of K tiles), tiles one zero
    pixel apart and zero beyond the cell's own size: the exact Euclidean distance of a cell
    pixel to the nearest zero is then the one ``_cell_centre`` computes on the cell padded by
    one zero pixel (the zero ring around a cell is nearer than any zero beyond it). Ties are
    broken alike: the first maximum in the cell's raster order.
    """
    h, w = mask.shape
    i, j = blocked[:, 0], blocked[:, 1]
    heights = np.minimum(row_edges[1:], h)[i] - row_edges[i]
    widths = np.minimum(col_edges[1:], w)[j] - col_edges[j]
    tile_h, tile_w = int(heights.max()) + 1, int(widths.max()) + 1
    canvas = np.zeros((tile_h + 1, len(blocked) * tile_w + 1), np.uint8)
    for k, (r0, c0, dh, dw) in enumerate(zip(row_edges[i].tolist(), col_edges[j].tolist(),
                                             heights.tolist(), widths.tolist(), strict=True)):
        canvas[1 : 1 + dh, 1 + k * tile_w : 1 + k * tile_w + dw] = mask[r0 : r0 + dh, c0 : c0 + dw]
    dist = cv2.distanceTransform(canvas, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    local_r, local_c = np.arange(tile_h - 1), np.arange(tile_w - 1)
    tiles = dist[1:tile_h, 1 : 1 + len(blocked) * tile_w].reshape(
        tile_h - 1, len(blocked), tile_w)[:, :, : tile_w - 1].transpose(1, 0, 2)  # (K, th, tw)
    off_centre = np.hypot(local_r[None, :, None] - (heights // 2)[:, None, None],
                          local_c[None, None, :] - (widths // 2)[:, None, None])
    inside = ((local_r[None, :, None] < heights[:, None, None])
              & (local_c[None, None, :] < widths[:, None, None]))
    score = np.where(inside, tiles - 1e-3 * off_centre, -np.inf).reshape(len(blocked), -1)
    r, c = np.divmod(np.argmax(score, axis=1), tile_w - 1)
    return np.stack([row_edges[i] + r, col_edges[j] + c], axis=1).astype(float)


def _cell_edges(lo: int, hi: int, spacing_px: float) -> np.ndarray:
    count = max(1, math.ceil((hi - lo + 1) / spacing_px))
    edges = lo + np.floor(np.arange(count + 1) * spacing_px).astype(int)
    edges[-1] = max(edges[-1], hi + 1)
    return edges


def _cell_centre(cell: np.ndarray) -> tuple[int, int] | None:
    """Centre pixel of a cell patch if free, else its most central free pixel, else None."""
    h, w = cell.shape
    if cell[h // 2, w // 2]:
        return h // 2, w // 2
    if not cell.any():
        return None
    padded = np.pad(cell.astype(np.uint8), 1)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    rows, cols = np.indices(cell.shape)
    off_centre = np.hypot(rows - h // 2, cols - w // 2)
    r, c = np.unravel_index(int(np.argmax(dist - 1e-3 * off_centre)), dist.shape)  # ties: central
    return int(r), int(c)


def grid_points(
    mask: np.ndarray, *, spacing_px: float, horizontal_spacing_px: float | None = None
) -> np.ndarray:
    """(N, 2) int cell centres on an (already eroded) mask, in boustrophedon order.

    Rows of cells from top to bottom; each row is walked left-to-right, then right-to-left.
    """
    lattice = cell_lattice(mask, spacing_px=spacing_px, horizontal_spacing_px=horizontal_spacing_px)
    ordered = []
    for i in range(lattice.free.shape[0]):
        row = lattice.centres[i][lattice.free[i]]
        ordered.append(row if i % 2 == 0 else row[::-1])
    if not ordered:
        return np.zeros((0, 2), int)
    return np.concatenate(ordered).astype(int)


# ---------------------------------------------------------------------------------------------
# Straight lines and grid paths
# ---------------------------------------------------------------------------------------------


def straight_line_free(mask: np.ndarray, a_rc, b_rc) -> bool:
    """True when every pixel the segment a→b passes (sampled every ≤ 0.25 px) is in ``mask``."""
    return bool(lines_free(mask, np.reshape(a_rc, (1, 2)), np.reshape(b_rc, (1, 2)))[0])


def lines_free(
    mask: np.ndarray, a_rc: np.ndarray, b_rc: np.ndarray, *, step_px: float = 0.25,
    blocked_sums: np.ndarray | None = None,
) -> np.ndarray:
    """Vectorised ``straight_line_free`` for (P, 2) segment ends; returns (P,) bool.

    Samples every ``step_px`` along each segment, rounded to pixels; an end off the grid is blocked.

    ``blocked_sums``: ``blocked_sums_of(mask)``, with which a segment between integer pixels
    whose bounding box holds no blocked pixel is free without sampling: every sample lies in
    that box (a + t·(b − a) stays between the ends, rounding keeps it there).
    """
    a, b = np.asarray(a_rc, float).reshape(-1, 2), np.asarray(b_rc, float).reshape(-1, 2)
    h, w = mask.shape
    ra, rb = np.rint(a), np.rint(b)
    on_grid = ((ra[:, 0] >= 0) & (ra[:, 0] < h) & (ra[:, 1] >= 0) & (ra[:, 1] < w)
               & (rb[:, 0] >= 0) & (rb[:, 0] < h) & (rb[:, 1] >= 0) & (rb[:, 1] < w))
    result = np.zeros(len(a), bool)
    if blocked_sums is not None:
        whole = on_grid & np.all(ra == a, axis=1) & np.all(rb == b, axis=1)
        if whole.any():
            box_free = _box_free(blocked_sums, ra[whole], rb[whole])
            result[np.flatnonzero(whole)[box_free]] = True
            on_grid[np.flatnonzero(whole)[box_free]] = False  # decided
    todo = np.flatnonzero(on_grid)
    if len(todo) == 0:
        return result
    step = b[todo] - a[todo]
    steps = np.ceil(np.abs(step).max(axis=1) / step_px).astype(int) + 1
    flat_mask = np.ascontiguousarray(mask).reshape(-1)
    for chunk in _length_buckets(steps):
        if len(chunk) == 0:
            continue
        idx = todo[chunk]
        # each segment's own samples k / (n − 1), whatever else shares the chunk
        t = np.arange(float(steps[chunk].max()))[None, :] / np.maximum(steps[chunk, None] - 1, 1)
        np.minimum(t, 1.0, out=t)
        # a + t·step + 0.5 per coordinate, rounded down: the same operations in place
        coord = np.multiply(t, step[chunk, 0, None])
        coord += a[idx, 0, None]
        coord += 0.5
        flat = coord.astype(np.intp)
        flat *= w
        np.multiply(t, step[chunk, 1, None], out=coord)
        coord += a[idx, 1, None]
        coord += 0.5
        flat += coord.astype(np.intp)
        result[idx] = flat_mask[flat].all(axis=1)
    return result


def blocked_sums_of(mask: np.ndarray) -> np.ndarray:
    """(H + 1, W + 1) int32 summed-area table of the pixels not in ``mask`` (for ``lines_free``)."""
    return cv2.integral((~np.asarray(mask, bool)).astype(np.uint8))


def _box_free(blocked_sums: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) bool: the box spanned by the integer pixels a[k], b[k] holds no blocked pixel."""
    lo = np.minimum(a, b).astype(np.intp)
    hi = np.maximum(a, b).astype(np.intp) + 1
    total = (blocked_sums[hi[:, 0], hi[:, 1]] - blocked_sums[lo[:, 0], hi[:, 1]]
             - blocked_sums[hi[:, 0], lo[:, 1]] + blocked_sums[lo[:, 0], lo[:, 1]])
    return np.asarray(total == 0)


def _length_buckets(steps: np.ndarray, *, budget: int = 1_000_000) -> list[np.ndarray]:
    """Index groups of segments of similar sample counts (within 2×), each of ≤ ``budget``
    padded samples, so that a long segment does not pad the many short ones."""
    if int(steps.max()) * len(steps) <= 4096:
        return [np.arange(len(steps))]
    octave = np.log2(steps).astype(int)
    groups = []
    for value in np.unique(octave):
        members = np.flatnonzero(octave == value)
        per_chunk = max(1, budget // int(steps[members].max()))
        groups += [members[i : i + per_chunk] for i in range(0, len(members), per_chunk)]
    return groups


def _grid_graph(mask: np.ndarray, *, step_px: float = 1.0) -> tuple[csr_matrix, np.ndarray]:
    """8-connected symmetric graph over True pixels: (graph, node index image with −1 = none).

    Diagonal steps are kept only where both pixels beside them are True, so that every step is a
    free straight segment for ``lines_free``. Both directions of every edge are stored (Dijkstra
    then runs with directed=True, which spares scipy the transpose it makes of an undirected
    graph at every call). The CSR arrays are built directly, each row's columns ascending (the
    steps in raster order): the canonical form a COO → CSR conversion would sort into.
    """
    mask = np.asarray(mask, bool)
    h, w = mask.shape
    padded = np.zeros((h + 2, w + 2), bool)
    padded[1:-1, 1:-1] = mask
    flat_padded = padded.reshape(-1)
    nodes = np.flatnonzero(flat_padded)  # raster order = node order
    n = len(nodes)
    index = np.full((h + 2) * (w + 2), -1, np.int32)
    index[nodes] = np.arange(n, dtype=np.int32)
    offsets = _STEPS_ROW * (w + 2) + _STEPS_COL
    if n <= 65536:  # one (n, 8) gather
        valid = flat_padded.take(nodes[:, None] + offsets[None, :])
    else:  # a step at a time: no (n, 8) index temporary
        valid = np.empty((n, 8), bool)
        for k in range(8):
            valid[:, k] = flat_padded.take(nodes + offsets[k])
    # no corner cutting: a diagonal step needs both orthogonal pixels
    valid[:, _DIAGONALS] &= valid[:, _DIAGONAL_ROWS] & valid[:, _DIAGONAL_COLS]
    edges = np.flatnonzero(valid.reshape(-1))  # node · 8 + step, ascending
    steps = edges & 7
    tails = index.take(nodes.take(edges >> 3) + offsets.take(steps))
    indptr = np.zeros(n + 1, np.int32)
    np.cumsum(_count_true_rows(valid), out=indptr[1:])
    graph = csr_matrix((step_px * _STEP_LENGTHS.take(steps), tails, indptr), shape=(n, n))
    graph.has_sorted_indices = True
    return graph, index.reshape(h + 2, w + 2)[1:-1, 1:-1]


def _count_true_rows(flags: np.ndarray) -> np.ndarray:
    """Number of True values in each row of an (n, 8) C-contiguous bool array."""
    if hasattr(np, "bitwise_count"):  # numpy ≥ 2: one popcount per row's 8 bytes
        return np.bitwise_count(flags.view(np.uint64).reshape(-1))
    return np.count_nonzero(flags, axis=1)


class GridPaths:
    """Shortest 8-connected paths and path lengths on a bool traversable mask (pixels).

    Reachability is exact: 4-connected components at full resolution, which are the graph's
    components (a diagonal step needs both orthogonal pixels free, so two pixels that touch only
    at a corner are not joined; 8-connected labels would call them connected). Lengths are the straight
    distance when the segment is free (tested for pairs up to ``sight_px`` apart), else the length
    of a Dijkstra path on the mask downsampled by ``coarse_factor`` (ipa: 0.25), never less than
    the straight distance. The coarse cells are free if any pixel is: the mask must not hold
    walls thinner than ``coarse_factor`` px between parts of one component (true for
    ``centre_free``, whose obstacles are inflated by the robot radius). Building-size tables
    take their far pairs from a graph of 2 × 2 coarse pieces (``_distances_two_level``).
    ``path`` returns a real full-resolution path through the mask, string-pulled to straight
    free links.
    """

    def __init__(
        self, traversable: np.ndarray, *, coarse_factor: int = 4, sight_px: float = math.inf,
        is_one_piece: bool = False, far_graph: bool | None = None,
    ) -> None:
        """``is_one_piece``: the caller knows the mask is one 4-connected piece (label 1).
        ``far_graph``: take the far pairs of large tables from ``_far_graph`` (None: on
        building-size graphs, ``_uses_far_graph``)."""
        self.mask = np.asarray(traversable, bool)
        self.coarse_factor = int(coarse_factor)
        self.far_graph = far_graph  # None: by size (``_uses_far_graph``)
        self.sight_px = float(sight_px)  # ``distances`` tests straight links only up to this
        if is_one_piece:
            self.labels = np.where(self.mask, np.int32(1), np.int32(-1))
        else:
            _, labels = cv2.connectedComponents(self.mask.astype(np.uint8), connectivity=4)
            self.labels = np.where(self.mask, labels, -1)

    @cached_property
    def blocked_sums(self) -> np.ndarray:
        """``blocked_sums_of(mask)``: lets ``lines_free`` pass links whose box is all free."""
        return blocked_sums_of(self.mask)

    @cached_property
    def _coarse(self) -> tuple[csr_matrix, np.ndarray]:
        k = self.coarse_factor
        h, w = self.mask.shape
        padded = np.zeros((-(-h // k) * k, -(-w // k) * k), np.uint8)
        padded[:h, :w] = self.mask
        # any pixel of each k × k block: OR over the block's rows, then over its columns
        rows = np.bitwise_or.reduce(padded.reshape(padded.shape[0] // k, k, -1), axis=1)
        coarse = np.bitwise_or.reduce(rows.reshape(rows.shape[0], -1, k), axis=2) > 0
        return _grid_graph(coarse, step_px=float(k))

    def _coarse_nodes(self, rc: np.ndarray) -> np.ndarray:
        cells = np.asarray(rc, float).reshape(-1, 2).round().astype(int) // self.coarse_factor
        return self._coarse[1][cells[:, 0], cells[:, 1]]

    def label_of(self, rc: np.ndarray) -> np.ndarray:
        """(N,) component label of each point (−1 when outside the mask)."""
        pts = np.asarray(rc, float).reshape(-1, 2).round().astype(int)
        h, w = self.mask.shape
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < h) & (pts[:, 1] >= 0) & (pts[:, 1] < w)
        labels = np.full(len(pts), -1)
        labels[inside] = self.labels[pts[inside, 0], pts[inside, 1]]
        return labels

    def distances(self, sources_rc: np.ndarray, targets_rc: np.ndarray, *,
                  out: np.ndarray | None = None) -> np.ndarray:
        """(S, T) path lengths in px; inf where unreachable or off the mask.

        ``out``: an (S, T) float array (a view is fine) to write them into."""
        src = np.asarray(sources_rc, float).reshape(-1, 2)
        dst = np.asarray(targets_rc, float).reshape(-1, 2)
        src_nodes, dst_nodes = self._coarse_nodes(src), self._coarse_nodes(dst)
        src_label, dst_label = self.label_of(src), self.label_of(dst)
        if len(src) == 1 and src_nodes[0] >= 0 and out is None:
            return self._distances_from(src, dst, int(src_nodes[0]), dst_nodes, int(src_label[0]),
                                        dst_label)
        result = np.empty((len(src), len(dst))) if out is None else out
        one_piece = len(src_label) and len(dst_label) and src_label.min() >= 0 and (
            src_label.min() == src_label.max() == dst_label.min() == dst_label.max())
        if self._uses_far_graph(len(src) * len(dst)):
            self._distances_two_level(src, dst, src_nodes, dst_nodes, result)
            if not one_piece:
                for lo in range(0, len(src), 256):
                    block = src_label[lo : lo + 256, None]
                    same = (block == dst_label[None, :]) & (block >= 0)
                    result[lo : lo + 256][~same] = np.inf
            return result
        # the pairs that may take the straight link: within sight (a k-d tree, not an (S, T)
        # scan; the radius has a pixel of slack, the exact test is on cdist's value below);
        # a small table is scanned (the same pairs: each is tested on its own)
        near_pairs = cKDTree(src).sparse_distance_matrix(
            cKDTree(dst), self.sight_px + 1.0, output_type="ndarray") if math.isfinite(
            self.sight_px) and len(src) * len(dst) > 4096 else None
        # sources sorted by coarse node, so that each chunk runs Dijkstra once per node that
        # the whole set of sources holds there (not once per chunk it appears in)
        order = np.argsort(src_nodes, kind="stable")
        if near_pairs is not None:  # each pair's row within its chunk, the pairs by chunk
            rank = np.empty(len(src), np.intp)
            rank[order] = np.arange(len(src))
            pair_rank = rank[near_pairs["i"]]
            by_rank = np.argsort(pair_rank, kind="stable")
            pair_rank, pair_dst = pair_rank[by_rank], near_pairs["j"][by_rank]
            bounds = np.searchsorted(pair_rank, np.arange(0, len(src) + 256, 256))
        # in chunks of sources, each chunk's whole computation at once: no (sources × coarse
        # nodes) table and no (S, T) temporaries, which on a building map (S = T ≈ 8000) would
        # take hundreds of MB each
        # buffers reused by every chunk: fresh ones would each be page-faulted in again
        gather_buf, straight_buf, chunk_buf = (np.empty((min(256, len(src)), len(dst)))
                                               for _ in range(3))
        for lo in range(0, len(src), 256):
            rows = order[lo : lo + 256]
            unique_src, inverse = np.unique(src_nodes[rows], return_inverse=True)
            full = dijkstra(self._coarse[0], directed=True, indices=unique_src)
            coarse = np.take(full, dst_nodes, axis=1, out=gather_buf[: len(unique_src)])
            straight = cdist(src[rows], dst, out=straight_buf[: len(rows)])
            chunk = np.take(coarse, inverse, axis=0, out=chunk_buf[: len(rows)])
            np.maximum(chunk, straight, out=chunk)
            if near_pairs is None:
                pairs = np.argwhere(np.isfinite(chunk) & (straight <= self.sight_px))
            else:
                at = slice(bounds[lo // 256], bounds[lo // 256 + 1])
                pairs = np.stack([pair_rank[at] - lo, pair_dst[at]], axis=1)
                keep = np.isfinite(chunk[pairs[:, 0], pairs[:, 1]]) & (
                    straight[pairs[:, 0], pairs[:, 1]] <= self.sight_px)
                pairs = pairs[keep]
            visible = lines_free(self.mask, src[rows][pairs[:, 0]], dst[pairs[:, 1]], step_px=1.0,
                                 blocked_sums=self.blocked_sums)
            seen_r, seen_c = pairs[visible, 0], pairs[visible, 1]
            chunk[seen_r, seen_c] = straight[seen_r, seen_c]
            if not one_piece:
                same = (src_label[rows, None] == dst_label[None, :]) & (src_label[rows, None] >= 0)
                chunk[~same] = np.inf
            result[rows] = chunk
        return result

    def _uses_far_graph(self, pairs: int) -> bool:
        """Whether ``distances`` takes its far pairs from ``_far_graph``: building-map tables
        only (the HouseExpo plans keep the one-level lengths)."""
        if self.far_graph is not None:
            return self.far_graph
        return pairs > FAR_GRAPH_MIN_PAIRS and self._coarse[0].shape[0] > FAR_GRAPH_MIN_NODES

    @cached_property
    def _far_graph(self) -> tuple[csr_matrix, np.ndarray, np.ndarray]:
        """The coarse graph contracted 2 × 2, for the lengths of far pairs on building maps.

        Its nodes are the pieces of each 2 × 2 group of coarse cells that the coarse graph joins
        inside the group (a group that a wall splits gives two pieces, so no wall is crossed
        that the coarse graph does not cross); two pieces are joined where a coarse edge joins
        their cells, weighted by the straight distance between the pieces' centroids.
        Returns (graph, piece of each coarse node, (P, 2) centroids in px)."""
        graph, index = self._coarse
        k = self.coarse_factor
        cells = np.argwhere(index >= 0)  # raster order, the node order of ``_grid_graph``
        group = (cells[:, 0] // 2) * (index.shape[1] // 2 + 1) + cells[:, 1] // 2
        coo = graph.tocoo()
        inside = group[coo.row] == group[coo.col]
        n = graph.shape[0]
        within = csr_matrix((np.ones(np.count_nonzero(inside)),
                             (coo.row[inside], coo.col[inside])), shape=(n, n))
        count, piece = connected_components(within, directed=False)
        centres = cells * k + (k - 1) / 2.0
        members = np.bincount(piece, minlength=count)
        centroid = np.stack([np.bincount(piece, centres[:, 0], minlength=count),
                             np.bincount(piece, centres[:, 1], minlength=count)],
                            axis=1) / members[:, None]
        a, b = piece[coo.row], piece[coo.col]
        joined = np.unique(np.stack([a[a != b], b[a != b]], axis=1), axis=0)
        weight = np.hypot(*(centroid[joined[:, 0]] - centroid[joined[:, 1]]).T)
        far = csr_matrix((weight, (joined[:, 0], joined[:, 1])), shape=(count, count))
        return far, piece, centroid

    def _distances_two_level(self, src: np.ndarray, dst: np.ndarray, src_nodes: np.ndarray,
                             dst_nodes: np.ndarray, result: np.ndarray) -> None:
        """``distances`` of a building-size table: every pair as the longer of its straight
        distance and the length between the two points' pieces of ``_far_graph`` (one Dijkstra
        per source piece on a graph a quarter the size: about 1/16 of the coarse graph's
        all-pairs work), then the pairs within ``near_px`` as the one-level rule has them
        (coarse Dijkstra bounded by ``NEAR_LIMIT`` · near_px, straight where in sight).
        Near pairs are the ones a tour's neighbour lists and moves compare; far ones match the
        one-level lengths in the median, 0.86–1.18 × them for 98 % of the pairs 2.4–5 m apart
        and 0.97–1.05 × beyond 20 m (lab_ipa, lab_intel; ``test_grid_paths_far``). Labels are
        the caller's."""
        far, piece, _ = self._far_graph
        src_piece = piece[np.maximum(src_nodes, 0)]
        dst_piece = piece[np.maximum(dst_nodes, 0)]
        pieces, inverse = np.unique(src_piece, return_inverse=True)
        # (office_a: 2,565², 1/37 of the result; in the result's dtype, so tiles take from it)
        table = np.empty((len(pieces), far.shape[0]), result.dtype)
        for lo in range(0, len(pieces), 256):
            table[lo : lo + 256] = dijkstra(far, directed=True, indices=pieces[lo : lo + 256])
        # the result in tiles that stay in cache: a tile's gather, then its straight bound
        cols = _FILL_COLUMNS
        straight_buf = np.empty(_FILL_ROWS * cols)  # (cdist writes only C-contiguous arrays)
        for lo in range(0, len(src), _FILL_ROWS):
            rows = slice(lo, lo + _FILL_ROWS)
            by_row = table[inverse[rows]]
            for c in range(0, len(dst), cols):
                tile = result[rows, c : c + cols]
                np.take(by_row, dst_piece[c : c + cols], axis=1, out=tile, mode="clip")
                straight = cdist(src[rows], dst[c : c + cols],
                                 out=straight_buf[: tile.size].reshape(tile.shape))
                np.maximum(tile, straight, out=tile)
        near_px = max(self.sight_px if math.isfinite(self.sight_px) else 0.0,
                      NEAR_CELLS * self.coarse_factor)
        pairs = cKDTree(src).sparse_distance_matrix(cKDTree(dst), near_px,
                                                    output_type="ndarray")
        i, j = pairs["i"].astype(np.intp), pairs["j"].astype(np.intp)
        on_graph = (src_nodes[i] >= 0) & (dst_nodes[j] >= 0)  # (the rest: off the mask)
        i, j = i[on_graph], j[on_graph]
        step = src[i] - dst[j]
        straight = np.sqrt(step[:, 0] * step[:, 0] + step[:, 1] * step[:, 1])  # = cdist's
        # the pairs by chunk of 256 source nodes (a 16-bit key: numpy's radix sort)
        nodes, node_rank = np.unique(src_nodes[i], return_inverse=True)
        chunk_of = (node_rank // 256).astype(np.uint16)
        by_chunk = np.argsort(chunk_of, kind="stable")
        i, j, straight = i[by_chunk], j[by_chunk], straight[by_chunk]
        bounds = np.searchsorted(chunk_of[by_chunk], np.arange(-(-len(nodes) // 256) + 1))
        graph = self._coarse[0]
        for lo in range(0, len(nodes), 256):
            chunk_nodes = nodes[lo : lo + 256]
            at = slice(bounds[lo // 256], bounds[lo // 256 + 1])
            bounded = dijkstra(graph, directed=True, indices=chunk_nodes,
                               limit=NEAR_LIMIT * near_px)
            rank = np.searchsorted(chunk_nodes, src_nodes[i[at]])
            coarse = bounded[rank, dst_nodes[j[at]]]
            near = np.isfinite(coarse)
            pi, pj = i[at][near], j[at][near]
            length = np.maximum(coarse[near], straight[at][near])
            sight = straight[at][near] <= self.sight_px
            seen = np.flatnonzero(sight)[lines_free(
                self.mask, src[pi[sight]], dst[pj[sight]], step_px=1.0,
                blocked_sums=self.blocked_sums)]
            length[seen] = straight[at][near][seen]
            result[pi, pj] = length

    def _distances_from(self, src: np.ndarray, dst: np.ndarray, src_node: int,
                        dst_nodes: np.ndarray, src_label: int,
                        dst_label: np.ndarray) -> np.ndarray:
        """``distances`` from one source (a walk's jump): the same steps without the chunks,
        the sorting and the buffers that many sources need."""
        coarse = dijkstra(self._coarse[0], directed=True, indices=src_node)[dst_nodes]
        straight = cdist(src, dst)[0]
        row = np.maximum(coarse, straight)
        pairs = np.flatnonzero(np.isfinite(row) & (straight <= self.sight_px))
        visible = pairs[lines_free(self.mask, np.broadcast_to(src, (len(pairs), 2)), dst[pairs],
                                   step_px=1.0, blocked_sums=self.blocked_sums)]
        row[visible] = straight[visible]
        if not (src_label >= 0 and np.all(dst_label == src_label)):
            row[(dst_label != src_label) | (src_label < 0)] = np.inf
        return row[None, :]

    def distance(self, a_rc, b_rc) -> float:
        return float(self.distances(np.reshape(a_rc, (1, 2)), np.reshape(b_rc, (1, 2)))[0, 0])

    def path(self, a_rc, b_rc, *, is_blocked: bool = False) -> np.ndarray | None:
        """(K, 2) int pixels a … b, each link a free straight segment; None if unreachable.

        ``is_blocked``: the caller has found the straight link between the (integer) ends
        blocked, so it is not tested again."""
        a = np.rint(np.asarray(a_rc, float)).astype(int)
        b = np.rint(np.asarray(b_rc, float)).astype(int)
        la, lb = self._label_at(a), self._label_at(b)
        if la < 0 or la != lb:
            return None
        if not is_blocked and straight_line_free(self.mask, a, b):
            return np.stack([a, b])
        pixels = None
        corridor = self._corridor(a, b)
        if corridor is not None:
            crop, offset = corridor
            pixels = _dijkstra_pixels(crop, a - offset, b - offset, is_cropped=True)
            pixels = None if pixels is None else pixels + offset
        if pixels is None:
            pixels = _dijkstra_pixels(self.labels == la, a, b)
        return None if pixels is None else _string_pull(self.mask, pixels)

    def _label_at(self, px: np.ndarray) -> int:
        """``label_of`` of one int pixel, without the arrays."""
        r, c = int(px[0]), int(px[1])
        h, w = self.labels.shape
        return int(self.labels[r, c]) if 0 <= r < h and 0 <= c < w else -1

    @cached_property
    def _coarse_flat(self) -> np.ndarray:
        """Flat coarse-cell index of each coarse graph node."""
        return np.flatnonzero(self._coarse[1] >= 0)

    def _corridor(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Mask pixels within one coarse cell of the coarse shortest path a→b, cropped to their
        bounding box: (crop, (row, col) offset of the crop)."""
        graph, index = self._coarse
        k = self.coarse_factor
        na, nb = int(index[a[0] // k, a[1] // k]), int(index[b[0] // k, b[1] // k])  # int pixels
        # a search bounded by a generous detour first: it explores a disc, not the whole map
        limit = 3.0 * float(np.hypot(*(b - a))) + 8.0 * k
        _, pred = dijkstra(graph, directed=True, indices=na, return_predecessors=True, limit=limit)
        if pred[nb] < 0 and na != nb:
            _, pred = dijkstra(graph, directed=True, indices=na, return_predecessors=True)
            if pred[nb] < 0:
                return None
        node, chain = nb, []
        while node >= 0:
            chain.append(node)
            node = int(pred[node])
        rows, cols = np.divmod(self._coarse_flat[chain], index.shape[1])
        r0, c0 = max(int(rows.min()) - 1, 0), max(int(cols.min()) - 1, 0)
        r1, c1 = min(int(rows.max()) + 2, index.shape[0]), min(int(cols.max()) + 2, index.shape[1])
        cells = np.zeros((r1 - r0, c1 - c0), np.uint8)
        cells[rows - r0, cols - c0] = 1
        cells = cv2.dilate(cells, _RING_3X3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        crop = self.mask[r0 * k : r1 * k, c0 * k : c1 * k]
        # each corridor cell as its k × k pixels (nearest-neighbour upscaling by k, exactly)
        up = cv2.resize(cells, (cells.shape[1] * k, cells.shape[0] * k),
                        interpolation=cv2.INTER_NEAREST)[: crop.shape[0], : crop.shape[1]]
        return crop & up.view(bool), np.array([r0 * k, c0 * k])


def _bounding_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """(r0, r1, c0, c1), half-open, of the True pixels; None when there is none."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _dijkstra_pixels(mask: np.ndarray, a: np.ndarray, b: np.ndarray, *,
                     is_cropped: bool = False) -> np.ndarray | None:
    """Shortest 8-connected pixel chain a→b inside ``mask`` (both ends must be in it).

    The graph is built on the bounding box of ``mask`` only (a corridor is a small part of it);
    ``is_cropped``: the mask is already a small crop, taken whole. Both build the same graph
    (its nodes are the True pixels in raster order, which empty border rows and columns do
    not change), so the same chain.
    """
    box = (0, mask.shape[0], 0, mask.shape[1]) if is_cropped else _bounding_box(mask)
    if box is None:
        return None
    r0, r1, c0, c1 = box
    (ar, ac), (br, bc) = (int(a[0]) - r0, int(a[1]) - c0), (int(b[0]) - r0, int(b[1]) - c0)
    crop = mask[r0:r1, c0:c1]
    if not (0 <= ar < crop.shape[0] and 0 <= ac < crop.shape[1]
            and 0 <= br < crop.shape[0] and 0 <= bc < crop.shape[1]):
        return None
    graph, index = _grid_graph(crop)
    ia, ib = int(index[ar, ac]), int(index[br, bc])
    if ia < 0 or ib < 0:
        return None
    _, pred = dijkstra(graph, directed=True, indices=ia, return_predecessors=True)
    if ib != ia and pred[ib] < 0:
        return None
    chain, node = [], ib
    while node >= 0:
        chain.append(node)
        node = int(pred[node])
    rows, cols = np.divmod(np.flatnonzero(crop)[chain[::-1]], crop.shape[1])
    return np.stack([rows + r0, cols + c0], axis=1)


def _string_pull(mask: np.ndarray, pixels: np.ndarray, *, probes: int = 16) -> np.ndarray:
    """Keep few pixels of a chain such that every link is a free straight segment.

    From each kept pixel the next one is the last of the leading run of chain pixels it sees: a
    search over up to ``probes`` evenly spaced candidates per round (the first blocked probe
    bounds the run), so each kept pixel costs a few short ``lines_free`` calls, not one per
    pixel ahead. On a shortest pixel chain what a pixel sees ahead is nearly always one run.
    The probes' bookkeeping is plain Python (``_probe_indices``): chains are short.
    """
    kept, i, n = [0], 0, len(pixels)
    chain = np.asarray(pixels, float)
    flat_mask, width = np.ascontiguousarray(mask).reshape(-1), mask.shape[1]
    while i < n - 1:
        lo, hi = i + 1, n  # chain[i] sees chain[lo] (a neighbour); chain[hi] unknown/blocked
        while hi - lo > 1:
            cand = _probe_indices(lo + 1, hi - 1, min(probes, hi - lo - 1))
            free = _sees_from(flat_mask, width, chain[i], chain[cand]).tolist()
            first = free.index(False) if False in free else -1
            if first < 0:
                lo = cand[-1]
                if hi == n:
                    break  # sees the far end of the chain
            else:
                hi = cand[first]
                lo = cand[first - 1] if first > 0 else lo
        kept.append(lo)
        i = lo
    return pixels[kept]


def _probe_indices(lo: int, hi: int, count: int) -> list[int]:
    """``np.unique(np.linspace(lo, hi, count).astype(int))`` for ints lo ≤ hi, in plain Python:
    the same float steps (j·step + lo, the last one exactly hi), truncated, deduplicated."""
    if count <= 1 or hi == lo:
        return [lo]
    step = float(hi - lo) / (count - 1)
    values = [int(j * step + lo) for j in range(count - 1)] + [hi]
    return sorted(set(values))


def _sees_from(flat_mask: np.ndarray, width: int, origin: np.ndarray, targets: np.ndarray,
               *, step_px: float = 0.25) -> np.ndarray:
    """``lines_free`` from one origin to (K, 2) targets, all pixels of the mask (no grid check,
    no length buckets: the few probes of ``_string_pull``); the same samples, the same answer."""
    step = targets - origin
    steps = np.ceil(np.abs(step).max(axis=1) / step_px).astype(int) + 1
    t = np.minimum(np.arange(int(steps.max()))[None, :] / np.maximum(steps[:, None] - 1, 1), 1.0)
    rows = (origin[0] + t * step[:, 0, None] + 0.5).astype(np.intp)
    cols = (origin[1] + t * step[:, 1, None] + 0.5).astype(np.intp)
    return flat_mask[rows * width + cols].all(axis=1)


# ---------------------------------------------------------------------------------------------
# Points → connected points → poses (ipa transformPointPathToPosePath)
# ---------------------------------------------------------------------------------------------


def connect(points_rc: np.ndarray, paths: GridPaths) -> np.ndarray:
    """Insert grid-path points wherever a straight link between consecutive points leaves the mask.

    Raises ValueError if two consecutive points are not connected in ``paths.mask``.
    """
    pts = np.asarray(points_rc, float).reshape(-1, 2)
    if len(pts) < 2:
        return pts.copy()
    straight = lines_free(paths.mask, pts[:-1], pts[1:], blocked_sums=paths.blocked_sums)
    integral = np.all(pts == np.rint(pts), axis=1)  # then ``path`` would test the same link
    out, start = [], 0
    for k in np.flatnonzero(~straight).tolist():  # the runs of free links stay as they are
        via = paths.path(pts[k], pts[k + 1], is_blocked=bool(integral[k] and integral[k + 1]))
        if via is None:
            raise ValueError(f"points {pts[k]} and {pts[k + 1]} are not connected")
        out += [pts[start : k + 1], via[1:-1].astype(float)]
        start = k + 1
    out.append(pts[start:])
    return np.concatenate(out)


def poses_from_points(rc: np.ndarray) -> np.ndarray:
    """(N, 2) points → (M, 3) ``[row, col, yaw_rad]``; repeats dropped, yaw = heading of arrival.

    The first pose faces the second point; a single point gets yaw 0.
    """
    pts = np.asarray(rc, float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((0, 3))
    keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
    pts = pts[keep]
    if len(pts) == 1:
        return np.array([[pts[0, 0], pts[0, 1], 0.0]])
    step = np.diff(pts, axis=0)
    yaw = image_yaw_to_world(step[:, 0], step[:, 1])
    return np.column_stack([pts, np.concatenate([yaw[:1], yaw])])


# ---------------------------------------------------------------------------------------------
# Steps every grid planner shares
# ---------------------------------------------------------------------------------------------


def params_from(cls: type[P], params: Mapping[str, Any]) -> P:
    """Build the frozen parameter dataclass ``cls`` from a request mapping (unknown key → error)."""
    known = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise InvalidRequest(f"unknown parameter(s) {unknown}; known: {sorted(known)}")
    values = {}
    for name, value in params.items():
        kind: Any = type(known[name].default)
        try:
            values[name] = kind(value)
        except (TypeError, ValueError) as exc:
            raise InvalidRequest(f"parameter {name}={value!r} is not a {kind.__name__}") from exc
        if kind is float and not math.isfinite(values[name]):
            raise InvalidRequest(f"parameter {name} must be finite")
    return cls(**values)


def checked_target(problem: CoverageProblem) -> np.ndarray:
    """Validate the problem, return ``coverable_target``; InvalidRequest / NoCoverableArea."""
    if problem.free.ndim != 2 or problem.free.shape != problem.target.shape:
        raise InvalidRequest("free and target must be 2-D masks of the same shape")
    sizes = (problem.resolution_m, problem.robot_radius_m, problem.coverage_radius_m)
    if not all(math.isfinite(v) and v > 0 for v in sizes):
        raise InvalidRequest("resolution, robot radius and coverage radius must be positive")
    if not all(math.isfinite(v) for v in problem.start_rc):
        raise InvalidRequest("start must be finite")
    target = coverable_target(problem)
    if not target.any():
        raise NoCoverableArea("no target cell can be touched by a footprint in free space")
    return target


def start_pixel(problem: CoverageProblem) -> np.ndarray:
    """The ``centre_free`` pixel nearest the start (StartUnreachable beyond a robot radius)."""
    centre_free = problem.centre_free
    if not centre_free.any():
        raise StartUnreachable("free space is narrower than the robot everywhere")
    h, w = centre_free.shape
    r, c = (int(round(v)) for v in problem.start_rc)
    if not (0 <= r < h and 0 <= c < w):
        raise StartUnreachable(f"start {problem.start_rc} lies outside the grid")
    if centre_free[r, c]:
        return np.array([r, c])  # its own nearest pixel: no labelled distance transform needed
    snapped, dist_px = snap_into(centre_free, np.array([[r, c]]))
    if dist_px[0] > max(problem.robot_radius_m / problem.resolution_m, 1.5):
        raise StartUnreachable(f"start {problem.start_rc} is {dist_px[0]:.0f} px from free space")
    return snapped[0]


def snap_into(mask: np.ndarray, rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest True pixel of ``mask`` for each point: ((N, 2) int pixels, (N,) distance px)."""
    return NearestPixel.of(mask).snap(rc)


@dataclass(frozen=True)
class NearestPixel:
    """The nearest True pixel of a mask for every pixel (one labelled distance transform)."""

    dist: np.ndarray  # float32 (H, W): distance to the nearest True pixel
    labels: np.ndarray  # int32 (H, W): 1-based index into ``zero_flat``
    zero_flat: np.ndarray  # int (K,): raster index of the True pixels, in the order of ``labels``

    @classmethod
    def of(cls, mask: np.ndarray) -> NearestPixel:
        dist, labels = cv2.distanceTransformWithLabels(
            (~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE,
            labelType=cv2.DIST_LABEL_PIXEL,
        )
        return cls(dist, labels, np.flatnonzero(mask))  # not argwhere: the few snapped only

    def snap(self, rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.rint(np.asarray(rc, float).reshape(-1, 2)).astype(int)
        pts = np.clip(pts, 0, np.array(self.dist.shape) - 1)
        label = self.labels[pts[:, 0], pts[:, 1]]
        nearest = np.stack(np.divmod(self.zero_flat[label - 1], self.dist.shape[1]), axis=1)
        return nearest, self.dist[pts[:, 0], pts[:, 1]].astype(float)


def start_piece(centre_free: np.ndarray, start_rc: np.ndarray) -> np.ndarray:
    """bool (H, W): the piece of ``centre_free`` holding ``start_rc`` (a pixel of it).

    4-connected, as ``GridPaths``: its paths never cut a corner. A flood fill from the start,
    not a labelling of every piece: the same pixels, without the other pieces (nor OpenCV's
    parallel labelling, whose idle worker threads spin on the CPU after it).
    """
    r, c = int(start_rc[0]), int(start_rc[1])
    if not centre_free[r, c]:
        return np.zeros_like(centre_free, dtype=bool)
    filled = np.zeros((centre_free.shape[0] + 2, centre_free.shape[1] + 2), np.uint8)
    cv2.floodFill(centre_free.astype(np.uint8), filled, (c, r), 2, 0, 0,
                  4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    return filled[1:-1, 1:-1] > 0


def _distance_to_mask(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance (px) of every pixel to the nearest True pixel of ``mask``."""
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def within_reach(points_rc: np.ndarray, cells_rc: np.ndarray, radius_px: float,
                 shape: tuple[int, int]) -> np.ndarray:
    """(M,) bool: the cell lies within ``radius_px`` of one of the (int) points, on an (H, W) grid.

    The same answer as ``distance transform from the points <= radius_px`` read at the cells,
    by stamping each point's disc (``_disc_offsets``: the transform's own float32 values of
    the offsets) on a canvas padded by the disc radius: a few points cost their discs' pixels,
    not a transform of the whole grid. Many points (their discs more than ~2.5 grids: a disc
    pixel costs about 2 ns, a transformed one about 5.5) take the transform.
    """
    canvas = _DiscCanvas.of(shape, radius_px)
    cells = np.asarray(cells_rc).astype(np.intp).reshape(-1, 2)
    return canvas.reached(points_rc, canvas.index(cells[:, 0], cells[:, 1]))


@dataclass(frozen=True)
class _DiscCanvas:
    """An (H, W) grid padded by a disc's radius, for ``within_reach`` on raster indices."""

    shape: tuple[int, int]
    radius_px: float
    pad: int
    width: int  # W + 2·pad
    flat_offsets: np.ndarray  # (K,) the disc's offsets as raster steps of the padded grid

    @classmethod
    def of(cls, shape: tuple[int, int], radius_px: float) -> _DiscCanvas:
        offsets = _disc_offsets(float(radius_px))
        pad = int(np.abs(offsets).max(initial=0))
        width = shape[1] + 2 * pad
        return cls(shape, float(radius_px), pad, width, offsets[:, 0] * width + offsets[:, 1])

    def index(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Raster index in the padded grid of the (rows, cols) pixels."""
        return (rows + self.pad) * self.width + (cols + self.pad)

    def blank(self) -> np.ndarray:
        """A padded canvas with no disc stamped on it (flat)."""
        return np.zeros((self.shape[0] + 2 * self.pad) * self.width, bool)

    def reached(self, points_rc: np.ndarray, cells: np.ndarray, *,
                stamps: np.ndarray | None = None) -> np.ndarray:
        """(M,) bool per cell (``index``): within the radius of one of the points.

        ``stamps``: a ``blank()`` canvas to stamp on and keep, for calls on cells that no
        earlier call's points reached (their earlier stamps then change no answer)."""
        pts = np.rint(np.asarray(points_rc, float)).astype(np.intp).reshape(-1, 2)
        h, w = self.shape
        if len(pts) * len(self.flat_offsets) > 2.5 * h * w:
            seeds = np.ones(self.shape, np.uint8)
            seeds[pts[:, 0], pts[:, 1]] = 0
            dist = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            rows, cols = np.divmod(cells, self.width)
            return np.asarray(dist[rows - self.pad, cols - self.pad] <= self.radius_px)
        canvas = self.blank() if stamps is None else stamps
        canvas[(self.index(pts[:, 0], pts[:, 1])[:, None] + self.flat_offsets).reshape(-1)] = True
        return canvas[cells]


@functools.lru_cache(maxsize=16)
def _disc_offsets(radius_px: float) -> np.ndarray:
    """(K, 2) int (row, col) offsets whose exact distance transform value (float32, as
    ``cv2.distanceTransform`` gives it) is ≤ ``radius_px``, compared as the callers compare."""
    r = max(int(math.floor(radius_px)) + 1, 1)
    seeds = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    seeds[r, r] = 0
    dist = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    offsets = np.argwhere(dist <= radius_px) - r
    offsets.setflags(write=False)
    return offsets


FAR_GRAPH_MIN_PAIRS = 10_000_000  # a (S, T) table beyond this (about 3200²) ...
FAR_GRAPH_MIN_NODES = 4_000  # ... on a coarse graph beyond this takes far pairs two-level
NEAR_CELLS = 6  # pairs within this many coarse cells (or sight) get one-level lengths
NEAR_LIMIT = 2.5  # their coarse Dijkstra stops at this × the near radius (beyond: far graph)
_FILL_ROWS, _FILL_COLUMNS = 32, 4096  # a tile of the two-level fill (1 MB)

COARSE_NODES_MAX = 6_000  # coarse cells of a 4× downsampled piece beyond which it is 8×


def coarse_factor_for(piece: np.ndarray, problem: CoverageProblem) -> int:
    """ipa's 4× downsampling for path lengths, or 8× on building-size maps (more than
    ``COARSE_NODES_MAX`` coarse cells) where the distance matrix would dominate the plan.

    8× keeps ``GridPaths``' rule (no wall thinner than the factor inside one component) when the
    robot radius is ≥ 4 px: the walls of ``centre_free`` are inflated by it on both sides.
    """
    if np.count_nonzero(piece) / 16 <= COARSE_NODES_MAX:
        return 4
    return 8 if problem.robot_radius_m / problem.resolution_m >= 4 else 4


@dataclass(frozen=True)
class GridSetup:
    """What every grid planner derives from a problem before it places its points."""

    coverable: np.ndarray  # bool (H, W): ``coverable_target`` cells the start's piece reaches
    start_rc: np.ndarray  # int (2,): the ``centre_free`` pixel nearest the start
    paths: GridPaths  # on the start's piece of ``centre_free``
    rotation: RotatedGrid  # that piece rotated to the room's main direction
    reach_px: float  # coverage radius in pixels

    @classmethod
    def of(cls, problem: CoverageProblem) -> GridSetup:
        """Plan only within the start's connected piece of ``centre_free``: the rest is
        unreachable, and points placed there could not be joined to the walk."""
        start = start_pixel(problem)
        target = checked_target(problem)
        piece = start_piece(problem.centre_free, start)
        reach_px = problem.coverage_radius_px
        if np.count_nonzero(piece) < np.count_nonzero(problem.centre_free):
            target = target & (_distance_to_mask(piece) <= reach_px)
        # else the piece is all of ``centre_free``: ``coverable_target`` already kept just the
        # cells within reach of it
        if not target.any():
            raise StartUnreachable("no coverable target cell can be reached from the start")
        angle = main_direction_rad(problem.free, resolution_m=problem.resolution_m)
        return cls(
            coverable=target,
            start_rc=start,
            paths=GridPaths(piece, sight_px=4 * problem.grid_spacing_px,
                            coarse_factor=coarse_factor_for(piece, problem), is_one_piece=True),
            rotation=RotatedGrid.of(piece, angle),
            reach_px=reach_px,
        )

    @cached_property
    def _nearest_piece_pixel(self) -> NearestPixel:
        return NearestPixel.of(self.paths.mask)

    @cached_property
    def _distance_to_coverable(self) -> np.ndarray:
        not_target = (~self.coverable).astype(np.uint8)
        return cv2.distanceTransform(not_target, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    def snap(self, rc: np.ndarray) -> np.ndarray:
        """(N, 2) int: the nearest pixel of the start's piece of ``centre_free``."""
        return self._nearest_piece_pixel.snap(rc)[0]

    def to_original(self, rotated_rc: np.ndarray) -> np.ndarray:
        """Rotated-frame points → (N, 2) int pixels of the start's piece (snapped into it)."""
        return self.snap(self.rotation.to_original(rotated_rc))

    def useful(self, points_rc: np.ndarray) -> np.ndarray:
        """(N,) bool: the point reaches a coverable cell and can be driven to from the start."""
        pts = np.asarray(points_rc, float).reshape(-1, 2)
        if len(pts) == 0:
            return np.zeros(0, bool)
        px = np.rint(pts).astype(int)
        # a coverable point is at distance 0: only the others need their discs looked at
        near = self.coverable[px[:, 0], px[:, 1]]
        if not near.all():
            rest = np.flatnonzero(~near)
            near[rest] = self._reaches_coverable(px[rest])
        same = self.paths.label_of(pts) == self.paths.label_of(self.start_rc)[0]
        return near & same

    def _reaches_coverable(self, px: np.ndarray) -> np.ndarray:
        """(N,) bool: a coverable cell lies within ``reach_px`` of the pixel (the distance
        transform of ``~coverable`` ≤ reach, read only at these pixels: their discs)."""
        offsets = _disc_offsets(self.reach_px)
        if len(px) * len(offsets) > self.coverable.size:
            return np.asarray(self._distance_to_coverable[px[:, 0], px[:, 1]] <= self.reach_px)
        pad = int(np.abs(offsets).max(initial=0))
        padded = np.pad(self.coverable, pad)
        width = padded.shape[1]
        centres = (px[:, 0] + pad) * width + px[:, 1] + pad
        flat = padded.reshape(-1)
        return flat[centres[:, None] + (offsets[:, 0] * width + offsets[:, 1])[None, :]].any(axis=1)

    def gap_points(
        self, points_rc: np.ndarray, *, tolerance_px: float, rounds: int = 6,
        is_walk: bool = False,
    ) -> np.ndarray:
        """(M, 2) extra ``centre_free`` pixels so that every reachable coverable cell is in reach.

        Coverable cells farther than coverage radius + ``tolerance_px`` from every point (with
        ``is_walk``: from the path the footprint sweeps along the free straight links between
        consecutive points, see ``_distance_to_walk``) are sampled on a lattice that halves each
        round (the last round takes every such cell); each sample adds the admissible centre
        nearest to it, which reaches it by the definition of ``coverable``. The tolerance keeps
        the wall band from needing one point per pixel: the path between neighbouring points
        sweeps the last pixels.
        """
        chosen = np.asarray(points_rc, float).reshape(-1, 2)
        near = self._distance_to_walk(chosen) if is_walk else self._distance_to(chosen)
        reach = self.reach_px + tolerance_px
        h, w = self.coverable.shape
        rows, cols = np.divmod(np.flatnonzero(self.coverable & (near > reach)), w)  # raster order
        canvas = _DiscCanvas.of((h, w), reach)  # ``within_reach`` on the missed cells' indices
        cells = canvas.index(rows, cols)
        stamps = canvas.blank()  # the rounds' discs, kept: a cell they reached is dropped
        extra = [np.zeros((0, 2), int)]
        for k in range(rounds):
            if len(rows) == 0:
                break  # every later round would find nothing either
            step = 1 if k == rounds - 1 else max(1, int(self.reach_px / 2**k))
            on_lattice = ((np.arange(h) % step == 0)[rows] & (np.arange(w) % step == 0)[cols]
                          if step > 1 else np.ones(len(rows), bool))
            if on_lattice.any():
                snapped = self.snap(np.stack([rows[on_lattice], cols[on_lattice]], axis=1))
                # np.unique(snapped, axis=0), through the raster index (the same order)
                flat = np.unique(snapped[:, 0] * w + snapped[:, 1])
                added = np.stack(np.divmod(flat, w), axis=1)
                extra.append(added)
                keep = ~canvas.reached(added, cells, stamps=stamps)
                rows, cols, cells = rows[keep], cols[keep], cells[keep]
        return np.concatenate(extra)

    def _distance_to(self, points_rc: np.ndarray) -> np.ndarray:
        """Euclidean distance (px) of every pixel to the nearest of the points."""
        seeds = np.ones(self.coverable.shape, np.uint8)
        px = np.rint(points_rc).astype(int).reshape(-1, 2)
        seeds[px[:, 0], px[:, 1]] = 0
        return cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    def _distance_to_walk(self, points_rc: np.ndarray) -> np.ndarray:
        """Distance (px) of every pixel to the straight links between consecutive points that
        stay in the start's piece (the others become grid paths; their ends still count).

        The links are rasterised (8-connected, OpenCV), so the distance may read up to about
        half a pixel short of the exact one; the gap tolerance is larger than that.
        """
        seeds = np.ones(self.coverable.shape, np.uint8)
        pts = np.rint(np.asarray(points_rc, float).reshape(-1, 2)).astype(np.int32)
        seeds[pts[:, 0], pts[:, 1]] = 0
        if len(pts) > 1:
            free = lines_free(self.paths.mask, pts[:-1], pts[1:],
                              blocked_sums=self.paths.blocked_sums)
            runs = np.split(np.arange(len(pts)), np.flatnonzero(~free) + 1)
            lines = [pts[r][:, ::-1].reshape(-1, 1, 2) for r in runs if len(r) > 1]
            if lines:
                cv2.polylines(seeds, lines, isClosed=False, color=0, thickness=1,
                              lineType=cv2.LINE_8)
        return cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    def start_region(self) -> np.ndarray:
        """Cells a footprint can touch from the start's piece of ``centre_free``."""
        return _distance_to_mask(self.paths.mask) <= self.reach_px

    def nearest_to_start(self, points_rc: np.ndarray) -> int:
        """Index of the point nearest the start along grid paths (StartUnreachable if none).

        Shortcut, same answer: a path is never shorter than the straight distance, so when the
        straight-nearest point is the only one at that distance and ``distances`` would take
        the straight link to it (seen within ``sight_px``, same piece), it is the answer.
        """
        pts = np.asarray(points_rc, float).reshape(-1, 2)
        if len(pts):
            straight = np.hypot(*(pts - self.start_rc).T)
            k = int(np.argmin(straight))
            paths = self.paths
            if (np.count_nonzero(straight <= straight[k]) == 1 and straight[k] <= paths.sight_px
                    and paths.label_of(pts[k])[0] == paths.label_of(self.start_rc)[0] >= 0
                    and lines_free(paths.mask, self.start_rc[None], pts[k : k + 1], step_px=1.0)[0]):
                return k
        dist = self.paths.distances(self.start_rc, points_rc)[0]
        if len(dist) == 0 or not np.isfinite(dist).any():
            raise StartUnreachable("no coverage point can be reached from the start")
        return int(np.argmin(dist))

    def poses(self, points_rc: np.ndarray) -> np.ndarray:
        """Visiting-order points → (N, 3) poses, joined by grid paths where straight links fail."""
        return poses_from_points(connect(points_rc, self.paths))

    def with_gaps(
        self, points_rc: np.ndarray, *, tolerance_px: float, is_inserted: bool = False,
        rounds: int = 3,
    ) -> np.ndarray:
        """The walk ``points_rc`` and its wall-band ``gap_points``, measured against the path the
        walk sweeps (``gap_points(is_walk=True)``).

        By default the gap points follow the walk in straight-line nearest-neighbour order (the
        walk's own links and turns stay as they are). With ``is_inserted`` each goes into the
        link where it adds the least straight length (``insert_cheapest``): shorter, but every
        insertion bends a link into a spike with two turns, and may uncover cells the straight
        link swept, so the walk is checked again, up to ``rounds`` times, before the rest is
        appended.
        """
        walk = np.asarray(points_rc, float).reshape(-1, 2)
        for _ in range(rounds if is_inserted else 0):
            gaps = self.gap_points(walk, tolerance_px=tolerance_px, is_walk=True)
            if len(gaps) == 0:
                return walk
            walk = insert_cheapest(walk, gaps.astype(float), self.paths.mask)
        gaps = self.gap_points(walk, tolerance_px=tolerance_px, is_walk=True).astype(float)
        return np.concatenate([walk, gaps[nearest_neighbour_order(walk[-1], gaps)]])


def nearest_neighbour_order(origin_rc: np.ndarray, points_rc: np.ndarray, *,
                            block: int = 1024) -> np.ndarray:
    """Visiting order of the points by greedy straight-line nearest neighbour from ``origin_rc``
    (ties: the lowest index).

    The distances come from one (N, N) table of ``np.hypot`` (the same values as row by row),
    so each step is one ``argmin`` over a row plus the visited points' infinite penalty; with
    more than ``block`` points the rows are computed one by one, which keeps the table within
    ``block``² entries.
    """
    pts = np.asarray(points_rc, float).reshape(-1, 2)
    n = len(pts)
    order = np.empty(n, np.intp)
    if n == 0:
        return order
    here = np.hypot(*(pts - np.asarray(origin_rc, float)).T)
    table = (np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
             if n <= block else None)
    penalty = np.zeros(n)  # 0 (adds nothing to a distance) or inf once visited
    for step in range(n):
        k = int(here.argmin())
        order[step] = k
        penalty[k] = np.inf
        row = table[k] if table is not None else np.hypot(*(pts - pts[k]).T)
        here = row + penalty
    return order


def insert_cheapest(walk: np.ndarray, extra: np.ndarray, mask: np.ndarray, *,
                    n_tried: int = 4) -> np.ndarray:
    """``walk`` (N, 2) with every ``extra`` point inserted where it adds the least straight
    length: into a link between two consecutive points, or after the last (the first stays).

    All points are placed against the given walk at once: of the ``n_tried`` cheapest places
    of a point, the cheapest whose two new links are free in ``mask`` wins (else the cheapest).
    Points that share a link are visited in their order along it; points after the last one
    by increasing distance from it.
    """
    walk = np.asarray(walk, float).reshape(-1, 2)
    extra = np.asarray(extra, float).reshape(-1, 2)
    if len(extra) == 0 or len(walk) == 0:
        return np.concatenate([walk, extra])
    to_point = np.linalg.norm(walk[None, :, :] - extra[:, None, :], axis=2)  # (M, N)
    base = np.linalg.norm(np.diff(walk, axis=0), axis=1)
    cost = np.concatenate([to_point[:, :-1] + to_point[:, 1:] - base[None], to_point[:, -1:]],
                          axis=1)  # place k: after walk[k]
    n_tried = min(n_tried, cost.shape[1])
    if n_tried < cost.shape[1]:
        tried = np.argpartition(cost, n_tried - 1, axis=1)[:, :n_tried]
    else:
        tried = np.broadcast_to(np.arange(cost.shape[1]), cost.shape)
    rank = np.argsort(np.take_along_axis(cost, tried, axis=1), axis=1, kind="stable")
    tried = np.take_along_axis(tried, rank, axis=1)  # (M, n_tried), cheapest first
    chosen = tried[:, 0].copy()
    undecided = np.arange(len(extra))
    for j in range(n_tried):  # the cheapest place first; the next only where its links are blocked
        place = tried[undecided, j]
        before = walk[np.minimum(place + 1, len(walk) - 1)]
        free = lines_free(mask, walk[place], extra[undecided])
        free &= (place == len(walk) - 1) | lines_free(mask, extra[undecided], before)
        chosen[undecided[free]] = place[free]
        undecided = undecided[~free]
        if len(undecided) == 0:
            break
    # order along the link: the projection on it (or the distance from the last point)
    link = walk[np.minimum(chosen + 1, len(walk) - 1)] - walk[chosen]
    along = np.einsum("ij,ij->i", extra - walk[chosen], link)
    along = np.where(chosen == len(walk) - 1, np.linalg.norm(extra - walk[chosen], axis=1), along)
    order = np.lexsort((along, chosen))
    # np.unique gives each link's first index in ``order``; split the ordered points by link
    links, first = np.unique(chosen[order], return_index=True)
    groups = np.split(extra[order], first[1:])
    pieces, start = [], 0
    for k, group in zip(links, groups, strict=True):
        pieces += [walk[start : k + 1], group]
        start = k + 1
    pieces.append(walk[start:])
    return np.concatenate(pieces)


LATTICE_STEPS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])


@dataclass(frozen=True)
class LatticeNodes:
    """Nodes of a cell lattice on the rotated ``centre_free`` (ipa's neurons / energy nodes).

    Node k sits at ``points[k]`` (original frame, in ``centre_free``, reachable from the start) and
    at lattice index ``ij[k]``. ``neighbours[k, d]`` is the node one step ``LATTICE_STEPS[d]`` away
    when the straight link is free, else −1. ``useful[k]``: it reaches a coverable cell.
    """

    points: np.ndarray  # int (N, 2)
    ij: np.ndarray  # int (N, 2)
    node_of: np.ndarray  # int (I, J), −1 = obstacle cell
    neighbours: np.ndarray  # int (N, 8)
    useful: np.ndarray  # bool (N,)

    @classmethod
    def of(cls, setup: GridSetup, *, spacing_px: float) -> LatticeNodes:
        lattice = cell_lattice(setup.rotation.mask, spacing_px=spacing_px)
        ij = np.argwhere(lattice.free)
        points = setup.to_original(lattice.centres[lattice.free]) if len(ij) else ij
        reachable = setup.paths.label_of(points) == setup.paths.label_of(setup.start_rc)[0]
        ij, points = ij[reachable], points[reachable]
        node_of = np.full(lattice.free.shape, -1)
        node_of[ij[:, 0], ij[:, 1]] = np.arange(len(ij))
        return cls(points, ij, node_of, _lattice_links(node_of, ij, points, setup.paths),
                   setup.useful(points))


def _lattice_links(node_of, ij, points, paths: GridPaths) -> np.ndarray:
    """(N, 8) neighbour node per lattice step, −1 where absent or the straight link is blocked."""
    h, w = node_of.shape
    nb = ij[:, None, :] + LATTICE_STEPS[None]
    inside = (nb[..., 0] >= 0) & (nb[..., 0] < h) & (nb[..., 1] >= 0) & (nb[..., 1] < w)
    nb = np.clip(nb, 0, [h - 1, w - 1])
    found = np.where(inside, node_of[nb[..., 0], nb[..., 1]], -1)
    has = np.argwhere(found >= 0)
    free = lines_free(paths.mask, points[has[:, 0]], points[found[has[:, 0], has[:, 1]]],
                      blocked_sums=paths.blocked_sums)
    found[has[~free, 0], has[~free, 1]] = -1
    return found
