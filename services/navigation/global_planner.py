"""Global planner: cost-weighted Dijkstra on the inflated costmap, then line-of-sight shortcuts.

The search is Nav2 NavFn's: Dijkstra over the costmap, each step costing its length times
``1 + cost_weight · cost / INSCRIBED``, so paths keep away from walls where there is room, on the
8-connected grid of cells below INSCRIBED (no corner cutting), run by
``scipy.sparse.csgraph.dijkstra`` (compiled; scipy has no A*). Building the graph costs more than
searching it, so the graph is a window: the box round start and goal grown by a margin (at first
the start-goal distance, at least ``first_margin_m``), searched up to a cost of twice the margin.
Every step costs at least its length and a path that leaves the window goes more than the margin
out and as far back, so a path found within that limit is optimal on the whole map; when none
is, the margin doubles, up to the whole map searched without a limit, which alone says
UNREACHABLE.

The 8-connected cell path is then pulled taut (A* with post-smoothing, Daniel, Nash, Koenig &
Felner, "Theta*: Any-Angle Path Planning on Grids", JAIR 2010): from each vertex, a far path cell
reachable in a straight line becomes the next vertex (found by galloping then bisecting along
the path, so the farthest one unless visibility along the path comes and goes), provided that
the line crosses no cell costlier than both the worst cell of the stretch it replaces and the
cost at the circumscribed radius plus ``shortcut_clearance_m`` (a shortcut trades clearance for
length only where clearance is ample), and that where it enters the band the rectangle hits at
some heading (cost ≥ ``Costmap.circumscribed_cost``) the rectangle oriented along the line stays
off every obstacle cell. ``first_blocked_segment`` applies the same line and rectangle tests to a
path later, when the costmap has changed, to decide on a replan.

Points are map-frame metres; a path is float64 (K, 2), start first, goal last.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from common.config import option
from common.messages import PlanStatus
from services.navigation.costmap import INSCRIBED, LETHAL, UNKNOWN, Costmap

Cell = tuple[int, int]


@dataclass(frozen=True)
class PlannerConfig:
    cost_weight: float = option(3.0, "step cost = length · (1 + cost_weight · cost / 253)")
    allow_unknown: bool = option(False, "plan through UNKNOWN cells")
    first_margin_m: float = option(3.0, "the first search window is the start-goal box grown "
                                   "by this or by the start-goal distance, if longer [m]")
    shortcut_clearance_m: float = option(0.15, "a shortcut may pass closer to obstacles than the "
                                         "stretch it replaces, down to the circumscribed radius "
                                         "plus this [m]")

    def __post_init__(self) -> None:
        if not (self.cost_weight >= 0 and self.first_margin_m > 0):
            raise ValueError("PlannerConfig: cost_weight must be >= 0, first_margin_m > 0")


@dataclass(frozen=True)
class PlanResult:
    status: PlanStatus
    path_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (K, 2); empty unless OK
    length_m: float = 0.0
    detail: str = ""  # for people


def plan(costmap: Costmap, start_xy_m: tuple[float, float], goal_xy_m: tuple[float, float],
         cfg: PlannerConfig = PlannerConfig()) -> PlanResult:
    """A footprint-respecting, shortcut path from start to goal, or why there is none."""
    spec = costmap.spec
    for name, (x, y) in (("start", start_xy_m), ("goal", goal_xy_m)):
        if not (math.isfinite(x) and math.isfinite(y) and spec.contains(x, y)):
            return PlanResult(PlanStatus.OFF_MAP, detail=f"{name} ({x:.2f}, {y:.2f}) is off the map")
    start, goal = spec.world_to_index(*start_xy_m), spec.world_to_index(*goal_xy_m)
    passable = _passable(costmap.costs, cfg)
    if not passable[goal]:
        return PlanResult(PlanStatus.BLOCKED, detail=f"goal cell cost {costmap.costs[goal]}")
    if costmap.costs[start] >= LETHAL and not (cfg.allow_unknown and costmap.costs[start] == UNKNOWN):
        return PlanResult(PlanStatus.START_BLOCKED, detail=f"start cell cost {costmap.costs[start]}")
    _allow_escape(passable, costmap, start)
    cells = _search(passable, costmap, start, goal, cfg)
    if cells is None:
        return PlanResult(PlanStatus.UNREACHABLE, detail="no path joins start and goal")
    vertices = _shortcut(cells, costmap, cfg)
    xs, ys = spec.cell_to_world(vertices[:, 0], vertices[:, 1])
    path = np.stack([xs, ys], axis=1)
    path[0], path[-1] = start_xy_m, goal_xy_m
    if len(path) == 1:
        path = np.array([start_xy_m, goal_xy_m], dtype=float)
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    return PlanResult(PlanStatus.OK, path, length)


def path_blocked(path_xy_m: np.ndarray, costmap: Costmap,
                 cfg: PlannerConfig = PlannerConfig()) -> bool:
    """True when some segment of the path is no longer drivable on the current costmap."""
    return first_blocked_segment(path_xy_m, costmap, cfg) is not None


def first_blocked_segment(path_xy_m: np.ndarray, costmap: Costmap,
                          cfg: PlannerConfig = PlannerConfig()) -> int | None:
    """Index i of the first segment path[i] → path[i+1] that crosses an impassable cell, or
    whose oriented rectangle hits an obstacle cell; None when the whole path is clear."""
    passable = _passable(costmap.costs, cfg)
    spec = costmap.spec
    rows, cols = spec.world_to_cell(path_xy_m[:, 0], path_xy_m[:, 1])
    rc = np.stack([rows, cols], axis=1)
    for i in range(len(rc) - 1):
        r, c = _line_cells(rc[i], rc[i + 1])
        inside = (r >= 0) & (r < spec.height) & (c >= 0) & (c < spec.width)
        if not inside.all() or not passable[r, c].all():
            return i
        if costmap.costs[r, c].max() >= costmap.circumscribed_cost and _rectangle_hits(
                costmap, rc[i], rc[i + 1]):
            return i
    return None


# --- search -----------------------------------------------------------------------------------

def _passable(costs: np.ndarray, cfg: PlannerConfig) -> np.ndarray:
    passable = costs < INSCRIBED
    if cfg.allow_unknown:
        passable |= costs == UNKNOWN
    return passable


def _allow_escape(passable: np.ndarray, costmap: Costmap, start: Cell) -> None:
    """Let a robot that stands in the INSCRIBED band plan out of it: the non-lethal cells
    within the inscribed radius of the start are passable."""
    reach = math.ceil(costmap.inscribed_radius_m / costmap.spec.resolution_m)
    r0, c0 = max(0, start[0] - reach), max(0, start[1] - reach)
    r1, c1 = min(passable.shape[0], start[0] + reach + 1), min(passable.shape[1], start[1] + reach + 1)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    near = (rr - start[0]) ** 2 + (cc - start[1]) ** 2 <= reach**2
    passable[r0:r1, c0:c1] |= near & (costmap.costs[r0:r1, c0:c1] < LETHAL)


def _search(passable: np.ndarray, costmap: Costmap, start: Cell, goal: Cell,
            cfg: PlannerConfig) -> np.ndarray | None:
    """(K, 2) int cells of an optimal 8-connected path, by windowed Dijkstra (module doc)."""
    res = costmap.spec.resolution_m
    h, w = passable.shape
    margin_m = max(cfg.first_margin_m, res * math.hypot(goal[0] - start[0], goal[1] - start[1]))
    while True:
        pad = math.ceil(margin_m / res)
        win = (max(0, min(start[0], goal[0]) - pad), min(h, max(start[0], goal[0]) + pad + 1),
               max(0, min(start[1], goal[1]) - pad), min(w, max(start[1], goal[1]) + pad + 1))
        whole = win == (0, h, 0, w)
        limit = math.inf if whole else 2.0 * pad * res  # a costlier path might leave the window
        found = _dijkstra(passable, costmap.costs, win, start, goal, res, cfg.cost_weight, limit)
        if found is not None or whole:
            return found
        margin_m *= 2.0


NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def _dijkstra(passable: np.ndarray, costs: np.ndarray, win: tuple[int, int, int, int],
              start: Cell, goal: Cell, res: float, cost_weight: float,
              limit: float) -> np.ndarray | None:
    """(K, 2) cells of the cheapest path inside ``win`` costing at most ``limit``, or None.

    The graph is built straight into CSR form, eight slots per cell in ``NEIGHBOURS`` order
    (no sorting); a slot whose move is not allowed holds an infinite weight.
    """
    r0, r1, c0, c1 = win
    h, w = r1 - r0, c1 - c0
    ok = np.zeros((h + 2, w + 2), bool)  # one cell of impassable border round the window
    ok[1:-1, 1:-1] = passable[r0:r1, c0:c1]
    factor = np.ones((h + 2, w + 2))
    factor[1:-1, 1:-1] += cost_weight * costs[r0:r1, c0:c1] / INSCRIBED
    centre = (slice(1, h + 1), slice(1, w + 1))
    idx = np.arange(h * w, dtype=np.int32).reshape(h, w)
    data = np.empty((h, w, 8))
    cols = np.empty((h, w, 8), np.int32)
    for k, (dr, dc) in enumerate(NEIGHBOURS):
        there = (slice(1 + dr, h + 1 + dr), slice(1 + dc, w + 1 + dc))
        move = ok[centre] & ok[there]
        if dr and dc:  # diagonal: both cells it squeezes between must be passable too
            move &= ok[there[0], centre[1]] & ok[centre[0], there[1]]
        step = 0.5 * res * math.hypot(dr, dc) * (factor[centre] + factor[there])
        data[:, :, k] = np.where(move, step, np.inf)
        cols[:, :, k] = idx + (dr * w + dc)
    np.clip(cols, 0, h * w - 1, out=cols)
    graph = csr_matrix((data.ravel(), cols.ravel(), np.arange(0, 8 * h * w + 1, 8)),
                       shape=(h * w, h * w))
    s = (start[0] - r0) * w + (start[1] - c0)
    g = (goal[0] - r0) * w + (goal[1] - c0)
    dist, pred = dijkstra(graph, indices=s, return_predecessors=True, limit=limit)
    if not np.isfinite(dist[g]):
        return None
    chain = [g]
    while chain[-1] != s:
        chain.append(int(pred[chain[-1]]))
    flat = np.array(chain[::-1])
    return np.stack([flat // w + r0, flat % w + c0], axis=1)


# --- shortcuts and footprint ---------------------------------------------------------------------

def _shortcut(cells: np.ndarray, costmap: Costmap, cfg: PlannerConfig) -> np.ndarray:
    """(V, 2) int vertices: the cell path pulled taut under the clearance rule (module doc)."""
    costs = costmap.costs
    passable = _passable(costs, cfg)
    cell_cost = costs[cells[:, 0], cells[:, 1]].astype(int)
    floor = costmap.cost_at(costmap.circumscribed_radius_m + cfg.shortcut_clearance_m)
    vertices = [0]
    i, last = 0, len(cells) - 1
    while i < last:
        i = _farthest_visible(costmap, passable, cells, cell_cost, i, floor)
        vertices.append(i)
    return cells[vertices]


def _farthest_visible(costmap: Costmap, passable: np.ndarray, cells: np.ndarray,
                      cell_cost: np.ndarray, i: int, floor: int) -> int:
    """Gallop along the path from cell i, doubling the reach while the line holds, then bisect."""
    def ok(j: int) -> bool:
        worst = max(floor, int(cell_cost[i:j + 1].max()))
        return _line_ok(costmap, passable, cells[i], cells[j], worst)

    last = len(cells) - 1
    good, step = i + 1, 1
    while good + step <= last and ok(good + step):
        good, step = good + step, 2 * step
    bad = min(last + 1, good + step)
    while bad - good > 1:
        mid = (good + bad) // 2
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good


def _line_ok(costmap: Costmap, passable: np.ndarray, a: np.ndarray, b: np.ndarray,
             worst: int) -> bool:
    r, c = _line_cells(a.astype(float), b.astype(float))
    if not passable[r, c].all():
        return False
    top = int(costmap.costs[r, c].max())
    if top > worst:
        return False
    return top < costmap.circumscribed_cost or not _rectangle_hits(costmap, a, b)


def _line_cells(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integer cells under the segment between fractional cells a and b, sampled every ¼ cell."""
    n = max(1, math.ceil(4 * float(np.abs(b - a).max())))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    pts = np.floor(a + t * (b - a) + 0.5).astype(np.intp)
    return pts[:, 0], pts[:, 1]


def _rectangle_hits(costmap: Costmap, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the robot rectangle, heading from cell a to cell b and slid along the segment one
    cell at a time, covers the centre of an obstacle cell (LETHAL or UNKNOWN), with half a cell
    of padding for the obstacle cell's own extent."""
    spec, robot = costmap.spec, costmap.robot
    reach = math.ceil(costmap.circumscribed_radius_m / spec.resolution_m) + 1
    r0 = max(0, int(min(a[0], b[0])) - reach)
    r1 = min(spec.height, int(max(a[0], b[0])) + reach + 2)
    c0 = max(0, int(min(a[1], b[1])) - reach)
    c1 = min(spec.width, int(max(a[1], b[1])) + reach + 2)
    obst = np.argwhere(costmap.costs[r0:r1, c0:c1] >= LETHAL) + (r0, c0)
    if obst.size == 0:
        return False
    d = b - a
    n = max(1, math.ceil(float(np.abs(d).max())))
    poses = a + np.linspace(0.0, 1.0, n + 1)[:, None] * d  # (P, 2) row, col
    # map frame: x = +col, y = −row (cells); heading along d
    yaw = math.atan2(-d[0], d[1]) if np.any(d) else 0.0
    cos, sin = math.cos(yaw), math.sin(yaw)
    dx = (obst[None, :, 1] - poses[:, None, 1]) * spec.resolution_m
    dy = -(obst[None, :, 0] - poses[:, None, 0]) * spec.resolution_m
    pad = 0.5 * spec.resolution_m + costmap.cfg.footprint_padding_m
    along = np.abs(cos * dx + sin * dy) < 0.5 * robot.length_m + pad
    across = np.abs(-sin * dx + cos * dy) < 0.5 * robot.width_m + pad
    return bool((along & across).any())
