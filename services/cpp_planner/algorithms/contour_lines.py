"""Contour-line coverage path: closed tracks at equal distances from the walls, nearest first.

Source: the "voronoi"/contour-line explorator of ipa320/ipa_coverage_planning (J. Hampp,
``voronoi.hpp``; Bormann et al., "Indoor coverage path planning: survey, implementation,
analysis", ICRA 2018): a wave from the obstacles gives each free pixel its distance to the
walls, and the robot follows "meander" tracks one track width apart, ordered by a 2-opt tour.

All geometry is in pixels of the problem grid, (row, col) image convention.

1. Sweep region: ``centre_free`` cells within the coverage radius of the coverable target, in the
   piece of ``centre_free`` that holds the start (shared with the boustrophedon planner).
2. Distance transform of the region; track k is the boundary of {depth > k·spacing}, spacing =
   track width = grid spacing (coverage_radius·√2, ipa). Track 0 runs along the walls at the
   robot radius, so it sweeps the wall band; it keeps its pixel runs (no simplification).
   Where the innermost track of a piece leaves a core deeper than the coverage radius, one
   more track follows that core at 0.9·radius.
3. Tracks are closed polylines (``cv2.findContours``), simplified (``cv2.approxPolyDP``) and
   split so that poses are at most ``max_pose_spacing_m`` apart.
4. Order: nearest neighbour from the start, each track entered at its vertex nearest the robot
   and driven once round, then 2-opt over the entry points (first fixed). Links that would
   leave ``centre_free`` follow grid paths; missed slivers get out-and-back excursions.

Defect of ipa fixed here: ipa ignores the start pose ("because of issue in planner"); here the
path starts at the reachable centre cell nearest the start.
Not reproduced: ipa's pixel-level track selection (local minima of a track function), kd-tree
chaining into segments, and the rotation-aware cost (0.2 rad/s, 0.3 m/s hard-coded).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.cpp_planner.algorithms.boustrophedon import SweepScope, cover_leftovers, open_tour
from services.cpp_planner.geometry import connect, params_from, poses_from_points
from services.cpp_planner.problem import CoverageProblem, InvalidRequest


@dataclass(frozen=True)
class ContourLinesParams:
    """Optional parameters (``problem.params`` keys); ipa's planner has none but the track width."""

    max_pose_spacing_m: float = 1.0  # ours; ipa downsamples to poses ≥ 3.5 px apart
    simplify_tolerance_px: float = 1.0  # ours: approxPolyDP tolerance on the pixel contours
    min_leftover_area_m2: float = 0.005  # ours: smaller missed target slivers get no excursion

    def __post_init__(self) -> None:
        if not (self.max_pose_spacing_m > 0 and self.simplify_tolerance_px >= 0):
            raise InvalidRequest("max_pose_spacing_m must be > 0, simplify_tolerance_px >= 0")
        if not self.min_leftover_area_m2 >= 0:
            raise InvalidRequest("min_leftover_area_m2 must be >= 0")


def plan(problem: CoverageProblem) -> np.ndarray:
    """(N, 3) poses [row, col, yaw_rad] along iso-distance tracks that cover the target."""
    params = params_from(ContourLinesParams, problem.params)
    scope = SweepScope.of(problem)
    tracks = contour_tracks(
        scope,
        spacing_px=problem.grid_spacing_px,
        reach_px=scope.reach_px,
        tolerance_px=params.simplify_tolerance_px,
        max_step_px=params.max_pose_spacing_m / problem.resolution_m,
    )
    points = connect(chain_tracks(tracks, start_rc=scope.start_rc), scope.paths)
    min_leftover_px = params.min_leftover_area_m2 / problem.resolution_m**2
    return poses_from_points(cover_leftovers(points, scope=scope, min_area_px=min_leftover_px))


def contour_tracks(scope: SweepScope, *, spacing_px: float, reach_px: float,
                   tolerance_px: float, max_step_px: float) -> list[np.ndarray]:
    """Closed tracks, each an (M, 2) rc polyline of region cells (first vertex not repeated).

    Points added on a simplified edge may round onto a wall pixel; they are snapped back onto
    the region.
    """
    depth = cv2.distanceTransform(scope.region.astype(np.uint8), cv2.DIST_L2,
                                  cv2.DIST_MASK_PRECISE)
    tracks = []
    levels = track_levels(depth, spacing_px=spacing_px, reach_px=reach_px, margin_px=0.0)
    for k, level in enumerate(levels):
        # the wall track has no margin: simplifying it would cut corners out of the region
        tolerance_k_px = tolerance_px if k > 0 else 0.0
        for track in level_contours(level, tolerance_px=tolerance_k_px, max_step_px=max_step_px):
            snapped = scope.snap(track).astype(float)
            keep = np.any(snapped != np.roll(snapped, 1, axis=0), axis=1)
            tracks.append(snapped[keep] if keep.any() else snapped[:1])
    return tracks


def track_levels(depth: np.ndarray, *, spacing_px: float, reach_px: float,
                 margin_px: float) -> list[np.ndarray]:
    """bool masks whose boundaries are the tracks: {depth > margin + k·spacing}, plus deep cores.

    A piece of a level with no next level inside it but cells deeper than the level + reach gets
    a core level {depth > max − 0.9·reach} of its own.
    """
    levels: list[np.ndarray] = []
    k = 0
    while True:
        at_px = margin_px + k * spacing_px
        level = depth > at_px
        if not level.any():
            return levels
        levels.append(level)
        n, pieces = cv2.connectedComponents(level.astype(np.uint8), connectivity=8)
        deepest = np.zeros(n)
        np.maximum.at(deepest, pieces[level].astype(np.intp), depth[level])
        for piece in range(1, n):
            if at_px + reach_px < deepest[piece] <= at_px + spacing_px:
                levels.append((pieces == piece) & (depth > deepest[piece] - 0.9 * reach_px))
        k += 1


def level_contours(level: np.ndarray, *, tolerance_px: float, max_step_px: float):
    """The boundaries of a level mask as closed (M, 2) rc polylines on its cells."""
    contours, _ = cv2.findContours(level.astype(np.uint8), cv2.RETR_LIST,
                                   cv2.CHAIN_APPROX_SIMPLE)
    tracks = []
    for contour in contours:
        simple = cv2.approxPolyDP(contour, tolerance_px, closed=True) if tolerance_px else contour
        tracks.append(densify_closed(simple.reshape(-1, 2)[:, ::-1].astype(float), max_step_px))
    return tracks


def densify_closed(loop_rc: np.ndarray, max_step_px: float) -> np.ndarray:
    """Split the edges of a closed polyline so that no edge is longer than ``max_step_px``."""
    ends = np.roll(loop_rc, -1, axis=0)
    points = []
    for a, b in zip(loop_rc, ends, strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / max_step_px)))
        points.append(a + np.arange(n)[:, None] / n * (b - a))
    return np.rint(np.concatenate(points))


def chain_tracks(tracks: list[np.ndarray], *, start_rc: np.ndarray) -> np.ndarray:
    """(M, 2) points: the start, then every track driven once round from its entry vertex."""
    order, entries = nearest_track_order(tracks, start_rc=np.asarray(start_rc, float))
    nodes = np.array([np.asarray(start_rc, float)] + [tracks[t][e] for t, e in
                                                      zip(order, entries, strict=True)])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=2)
    tour = open_tour(dist, first=0)[1:]
    points = [np.asarray(start_rc, float)[None]]
    for k in tour:
        track, entry = tracks[order[k - 1]], entries[k - 1]
        points.append(np.roll(track, -entry, axis=0))
        points.append(track[entry][None])
    return np.concatenate(points)


def nearest_track_order(tracks: list[np.ndarray], *, start_rc: np.ndarray):
    """Nearest-neighbour track order from the start: (track indices, entry vertex indices)."""
    vertices = np.concatenate(tracks)
    owner = np.concatenate([np.full(len(t), i) for i, t in enumerate(tracks)])
    first_vertex = np.cumsum([0] + [len(t) for t in tracks])
    open_vertex = np.ones(len(vertices), bool)
    here, order, entries = start_rc, [], []
    for _ in tracks:
        gap = np.where(open_vertex, np.sum((vertices - here) ** 2, axis=1), np.inf)
        nearest = int(np.argmin(gap))
        track = int(owner[nearest])
        order.append(track)
        entries.append(nearest - int(first_vertex[track]))
        open_vertex[owner == track] = False
        here = vertices[nearest]
    return order, entries
