"""Unit tests of the shared planner geometry (direction, rotation, grids, grid paths, poses)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from services.cpp_planner import geometry as g


def rotated_rectangle(angle_deg: float, size=(300, 150), canvas=400) -> np.ndarray:
    """A filled rectangle whose long side points at ``angle_deg`` (map frame, CCW from +col)."""
    img = np.zeros((canvas, canvas), np.uint8)
    box = cv2.boxPoints(((canvas / 2, canvas / 2), size, -angle_deg))
    cv2.fillPoly(img, [np.rint(box).astype(np.int32)], 1)
    return img > 0


def wall_room() -> np.ndarray:
    """200×200 free square with a wall from the top down to row 150 at col 100."""
    free = np.zeros((200, 200), bool)
    free[5:195, 5:195] = True
    free[:150, 95:105] = False
    return free


@pytest.mark.parametrize("angle_deg", [0.0, 17.0, 30.0, 75.0, 120.0])
def test_main_direction_finds_long_walls(angle_deg):
    found = math.degrees(g.main_direction_rad(rotated_rectangle(angle_deg), resolution_m=0.05))
    diff = (found - angle_deg + 90) % 180 - 90
    assert abs(diff) < 3.0 or abs(abs(diff) - 90) < 3.0


def test_rotated_grid_aligns_and_round_trips():
    free = rotated_rectangle(30.0)
    rot = g.RotatedGrid.of(free, math.radians(30.0))
    rows, cols = np.nonzero(rot.mask)
    assert abs((rows.max() - rows.min() + 1) - 150) <= 3
    assert abs((cols.max() - cols.min() + 1) - 300) <= 3
    back = np.rint(rot.to_original(np.argwhere(rot.mask))).astype(int)
    assert free[back[:, 0], back[:, 1]].all()
    pts = np.array([[100.25, 150.5], [10.0, 390.0]])
    np.testing.assert_allclose(rot.to_original(rot.from_original(pts)), pts, atol=1e-9)


def test_grid_points_cover_rectangle_and_stay_inside():
    mask = np.zeros((100, 130), bool)
    mask[10:90, 10:120] = True
    pts = g.grid_points(mask, spacing_px=20.0)
    assert len(pts) == 4 * 6
    assert mask[pts[:, 0], pts[:, 1]].all()
    assert pts[0].tolist() == [20, 20]
    assert np.all(np.diff(pts[6:12, 1]) < 0)  # the second row runs right-to-left


def test_complete_cell_test_moves_blocked_centre_into_cell():
    mask = np.zeros((40, 40), bool)
    mask[0:20, 0:6] = True  # the first cell's centre (10, 10) is blocked, its left strip is free
    lattice = g.cell_lattice(mask, spacing_px=20.0)
    centre = lattice.centres[0, 0]
    assert lattice.free[0, 0]
    assert mask[int(centre[0]), int(centre[1])]
    assert 0 <= centre[1] < 6 and 5 <= centre[0] <= 15


def test_grid_paths_route_around_wall_with_free_links():
    free = wall_room()
    paths = g.GridPaths(free)
    a, b = (50, 50), (50, 150)
    assert not g.straight_line_free(free, a, b)
    route = paths.path(a, b)
    assert route is not None and len(route) >= 3
    assert route[0].tolist() == [50, 50] and route[-1].tolist() == [50, 150]
    assert all(g.straight_line_free(free, p, q) for p, q in zip(route[:-1], route[1:], strict=True))
    length = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
    shortest = 2 * math.hypot(150 - 50, 50)  # around the wall tip (≈ row 150)
    assert shortest <= length <= shortest * 1.1
    assert shortest * 0.95 <= paths.distance(a, b) <= shortest * 1.15
    assert paths.distance(a, (60, 60)) == pytest.approx(math.hypot(10, 10))


def test_grid_paths_report_unreachable():
    free = wall_room()
    free[140:, 95:105] = False  # now the wall cuts the room in two
    paths = g.GridPaths(free)
    assert paths.path((50, 50), (50, 150)) is None
    assert math.isinf(paths.distance((50, 50), (50, 150)))
    matrix = paths.distances(np.array([[50, 50], [60, 60]]), np.array([[50, 150], [70, 70]]))
    assert np.isinf(matrix[:, 0]).all() and np.isfinite(matrix[:, 1]).all()


def test_connect_inserts_detour_only_where_needed():
    free = wall_room()
    pts = np.array([[50, 50], [60, 60], [50, 150]])
    joined = g.connect(pts, g.GridPaths(free))
    assert joined[:2].tolist() == [[50, 50], [60, 60]] and joined[-1].tolist() == [50, 150]
    assert len(joined) > 3
    links = zip(joined[:-1], joined[1:], strict=True)
    assert all(g.straight_line_free(free, p, q) for p, q in links)


def test_poses_from_points_headings_and_duplicates():
    poses = g.poses_from_points(np.array([[10, 10], [10, 20], [10, 20], [0, 20], [0, 10]]))
    assert poses.shape == (4, 3)
    wrapped = np.angle(np.exp(1j * (poses[:, 2] - [0.0, 0.0, math.pi / 2, math.pi])))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-12)


def test_snap_into_finds_nearest_true_pixel():
    rng = np.random.default_rng(3)
    mask = rng.random((40, 50)) > 0.8
    pts = rng.integers(0, 40, (100, 2))
    snapped, dist = g.snap_into(mask, pts)
    assert mask[snapped[:, 0], snapped[:, 1]].all()
    true_rc = np.argwhere(mask)
    brute = np.sqrt(((pts[:, None] - true_rc[None]) ** 2).sum(axis=2)).min(axis=1)
    np.testing.assert_allclose(np.linalg.norm(snapped - pts, axis=1), brute, atol=1e-9)
    np.testing.assert_allclose(dist, brute, atol=0.1)


def test_vectorised_cell_lattice_matches_the_per_cell_rule():
    """cell_lattice = ipa's completeCellTest cell by cell (``_cell_centre``), on random masks."""
    import cv2

    rng = np.random.default_rng(7)
    for trial in range(60):
        h, w = (int(v) for v in rng.integers(5, 120, 2))
        mask = rng.random((h, w)) < rng.uniform(0.2, 0.95)
        if trial % 2:
            mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN,
                                    np.ones((3, 3), np.uint8)).astype(bool)
        spacing = float(rng.uniform(1.5, 25))
        horizontal = float(rng.uniform(1.5, 25)) if trial % 3 == 0 else None
        lattice = g.cell_lattice(mask, spacing_px=spacing, horizontal_spacing_px=horizontal)
        rows, cols = np.nonzero(mask)
        if len(rows) == 0:
            continue
        row_edges = g._cell_edges(rows.min(), rows.max(), spacing)
        col_edges = g._cell_edges(cols.min(), cols.max(), horizontal or spacing)
        for i in range(len(row_edges) - 1):
            for j in range(len(col_edges) - 1):
                r0, c0 = row_edges[i], col_edges[j]
                centre = g._cell_centre(mask[r0 : row_edges[i + 1], c0 : col_edges[j + 1]])
                assert lattice.free[i, j] == (centre is not None)
                if centre is not None:
                    assert tuple(lattice.centres[i, j]) == (r0 + centre[0], c0 + centre[1])


def test_within_reach_is_the_distance_transform_test():
    """Stamped discs = ``distanceTransform(points) <= radius`` read at the cells, on both of its
    paths (few points: discs; many: the transform), radii at and off pixel distances."""
    rng = np.random.default_rng(3)
    for trial in range(40):
        h, w = (int(v) for v in rng.integers(10, 90, 2))
        n_points = int(rng.integers(1, 40)) if trial % 4 else h * w // 3
        points = np.stack([rng.integers(0, h, n_points), rng.integers(0, w, n_points)], axis=1)
        cells = np.argwhere(rng.random((h, w)) < 0.5)
        radius = float(rng.choice([5.0, 22.0, 19.999999999999996, rng.uniform(0.5, 30)]))
        seeds = np.ones((h, w), np.uint8)
        seeds[points[:, 0], points[:, 1]] = 0
        dist = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        expected = dist[cells[:, 0], cells[:, 1]] <= radius
        np.testing.assert_array_equal(g.within_reach(points, cells, radius, (h, w)), expected)


def test_nearest_neighbour_order_is_the_greedy_loop():
    """The table-based order = the row-by-row greedy loop it replaces (ties: lowest index),
    on integer points with many equal distances, on both the table and the row-by-row path."""
    rng = np.random.default_rng(5)
    for _ in range(30):
        pts = rng.integers(0, 12, (int(rng.integers(0, 60)), 2)).astype(float)
        origin = rng.integers(0, 12, 2).astype(float)
        order, here, left = [], origin, np.ones(len(pts), bool)
        for _ in range(len(pts)):
            d = np.where(left, np.hypot(*(pts - here).T), np.inf)
            k = int(np.argmin(d))
            order.append(k)
            left[k], here = False, pts[k]
        assert g.nearest_neighbour_order(origin, pts).tolist() == order
        assert g.nearest_neighbour_order(origin, pts, block=4).tolist() == order


def test_probe_indices_are_numpys():
    for lo in range(0, 60):
        for hi in range(lo, lo + 200, 7):
            for count in range(1, 17):
                expected = np.unique(np.linspace(lo, hi, count).astype(int)).tolist()
                assert g._probe_indices(lo, hi, count) == expected


def test_lines_free_box_shortcut_gives_the_sampled_answer():
    """With ``blocked_sums`` (free boxes pass unsampled) = without, on random masks and
    segments: integer and fractional ends, ends off the grid, both sample steps."""
    rng = np.random.default_rng(9)
    for trial in range(30):
        h, w = (int(v) for v in rng.integers(5, 80, 2))
        mask = rng.random((h, w)) < rng.uniform(0.9, 1.0)
        if trial % 2:
            mask = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        a = rng.uniform(-2, [h + 1, w + 1], (300, 2))
        b = a + rng.normal(0, 8, (300, 2))
        a[::2], b[::3] = np.rint(a[::2]), np.rint(b[::3])
        for step_px in (0.25, 1.0):
            plain = g.lines_free(mask, a, b, step_px=step_px)
            boxed = g.lines_free(mask, a, b, step_px=step_px, blocked_sums=g.blocked_sums_of(mask))
            np.testing.assert_array_equal(boxed, plain)


def test_start_piece_is_the_start_pixels_4_connected_component():
    """The flood fill = the 4-connected labelling's component of the start (none off it)."""
    rng = np.random.default_rng(13)
    for _ in range(20):
        mask = rng.random(tuple(int(v) for v in rng.integers(5, 60, 2))) < 0.6
        _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
        for r, c in rng.integers(0, mask.shape, (5, 2)):
            expected = mask & (labels == labels[r, c]) if mask[r, c] else np.zeros_like(mask)
            np.testing.assert_array_equal(g.start_piece(mask, np.array([r, c])), expected)


def test_distances_from_one_source_are_the_rows_of_many():
    """The one-source shortcut = the same source's row among several (chunked) sources, with
    and without a sight limit, from inside and outside the mask."""
    free = wall_room()
    rng = np.random.default_rng(17)
    pts = np.argwhere(np.ones_like(free))[rng.integers(0, free.size, 80)].astype(float)
    for sight in (40.0, math.inf):
        paths = g.GridPaths(free, sight_px=sight)
        many = paths.distances(pts[:12], pts)
        for k in range(12):
            np.testing.assert_array_equal(paths.distances(pts[k], pts), many[k : k + 1])
