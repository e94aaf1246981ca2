"""``covnav bench costmap``: the costmap's update time and the global planner's plan time.

Update: a 360° synthetic scan (``--beams`` beams, 5 m, hits plus no-return endpoints) from poses
along a line, on the indoor_square map and on a generated 40 × 28 m building; once with a static
scene (nothing changes, so nothing is re-inflated) and once with a 0.6 m box that appears and
vanishes on alternate updates (every update re-inflates round it). Plan: a ~10 m path on the
indoor map round a 4 m partition, the indoor box on the start-goal line, and building pairs whose
paths are 9–11 m long. Medians over ``--repeats``; wall time and process CPU time (on a shared,
loaded machine the CPU time is what the code costs, the wall time what a caller waits). Targets
(issue 14): update ≤ 5 ms, a 10 m plan on the indoor map ≤ 50 ms. Writes docs/results_costmap.md.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench.fixtures.building_map import BuildingSpec, building_map
from bench.fixtures.navigation import lidar_returns
from common.grid import OCCUPIED_PX, GridSpec, OccupancyMap, polygon_mask
from common.messages import PlanStatus
from services.navigation.costmap import Costmap
from services.navigation.global_planner import plan
from services.sim.maps import build_map
from services.sim.world import load_world

UPDATE_TARGET_MS = 5.0
PLAN_TARGET_MS = 50.0
PARTITION = [(2.9, -0.1), (3.1, -0.1), (3.1, 4.2), (2.9, 4.2)]
BOX = [(2.7, 2.7), (3.3, 2.7), (3.3, 3.3), (2.7, 3.3)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="covnav bench costmap", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--beams", type=int, default=3000, help="beams per scan")
    parser.add_argument("--repeats", type=int, default=100, help="updates / plans timed per row")
    parser.add_argument("--pairs", type=int, default=5, help="building start-goal pairs")
    parser.add_argument("--results", default="docs/results_costmap.md",
                        help="markdown output ('' = none)")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    indoor = build_map(load_world("indoor_square"))
    building = _building()
    rows = [_update_row("indoor_square, static scene", indoor, args, moving_box=False),
            _update_row("indoor_square, box comes and goes", indoor, args, moving_box=True),
            _update_row("building 40x28 m, static scene", building, args, moving_box=False)]
    plans = [_plan_row("indoor_square round a 4 m partition", Costmap(_with(indoor, PARTITION)),
                       [((1.2, 0.8), (4.8, 0.8))], args.repeats),
             _plan_row("indoor_square, 0.6 m box on the line", Costmap(_with(indoor, BOX)),
                       [((1.0, 1.0), (5.0, 5.0))], args.repeats),
             _plan_row(f"building 40x28 m, {args.pairs} pairs", Costmap(building),
                       _building_pairs(building, args.pairs), max(1, args.repeats // args.pairs))]
    load_after = os.getloadavg()
    table = _table(rows, plans)
    print(table)
    print(f"load average (1, 5, 15 min): before {_load(load_before)}, after {_load(load_after)}")
    if args.results:
        path = Path(args.results)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            "# Costmap update and global plan times\n\n"
            f"`covnav bench costmap --beams {args.beams} --repeats {args.repeats} --pairs {args.pairs}` "
            "(0.05 m/px, Panther 0.80 x 0.84 m, 5 m scans; medians; wall and process CPU time; "
            f"load average before {_load(load_before)}, after {_load(load_after)}, on a shared "
            f"{os.cpu_count()}-core machine):\n\n" + table + "\n")
    return 0


def _update_row(name: str, occ: OccupancyMap, args: argparse.Namespace, *, moving_box: bool):
    spec = occ.spec
    box = polygon_mask(spec, BOX) if moving_box else np.zeros_like(occ.occupied)  # indoor only
    x0, y0 = _first_free(occ)
    scans = []
    for k in range(8):
        origin = (x0 + 0.1 * k, y0)
        truth = occ.occupied | (box if k % 2 else False)
        hits, far = lidar_returns(truth, spec, origin, n_beams=args.beams)
        scans.append((origin, hits, far))
    cm = Costmap(occ)
    counter = iter(range(10**9))

    def one() -> None:
        k = next(counter)
        origin, hits, far = scans[k % len(scans)]
        cm.update(hits, origin, 0.1 * k, clear_endpoints_in_map=far)

    wall, cpu = _time(one, args.repeats)
    n_hits = int(np.mean([len(h) for _, h, _ in scans]))
    return name, f"{spec.width}x{spec.height}", f"{n_hits} hits + {args.beams - n_hits} no-return", \
        wall, cpu


def _plan_row(name: str, cm: Costmap, pairs: list, repeats: int):
    lengths = []
    for start, goal in pairs:
        result = plan(cm, start, goal)
        if result.status is not PlanStatus.OK:
            raise RuntimeError(f"bench {name}: {start} -> {goal}: {result.status} {result.detail}")
        lengths.append(result.length_m)
    counter = iter(range(10**9))

    def one() -> None:
        start, goal = pairs[next(counter) % len(pairs)]
        plan(cm, start, goal)

    wall, cpu = _time(one, repeats * len(pairs))
    size = f"{cm.spec.width}x{cm.spec.height}"
    return name, size, f"{min(lengths):.1f}–{max(lengths):.1f} m", wall, cpu


def _time(fn: Callable[[], None], n: int) -> tuple[float, float]:
    """Median wall and CPU milliseconds of ``fn`` over n calls (after one warm-up call)."""
    fn()
    wall, cpu = [], []
    for _ in range(n):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)) * 1e3, float(np.median(cpu)) * 1e3


def _table(updates: list, plans: list) -> str:
    lines = ["| what | map px | input | median wall ms | median CPU ms | target | "
             "wall / target | CPU / target |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, size, what, wall, cpu in updates:
        lines.append(f"| update: {name} | {size} | {what} | {wall:.2f} | {cpu:.2f} | "
                     f"≤ {UPDATE_TARGET_MS:g} ms | {wall / UPDATE_TARGET_MS:.2f} | "
                     f"{cpu / UPDATE_TARGET_MS:.2f} |")
    for name, size, what, wall, cpu in plans:
        indoor = name.startswith("indoor")
        target = f"≤ {PLAN_TARGET_MS:g} ms" if indoor else "none set"
        ratios = (f"{wall / PLAN_TARGET_MS:.2f} | {cpu / PLAN_TARGET_MS:.2f}" if indoor
                  else "— | —")
        lines.append(f"| plan: {name} | {size} | path {what} | {wall:.1f} | {cpu:.1f} | {target} | "
                     f"{ratios} |")
    return "\n".join(lines)


def _building() -> OccupancyMap:
    image = building_map(BuildingSpec())
    return OccupancyMap(image, GridSpec(0.05, 0.0, 0.0, image.shape[1], image.shape[0]), "building")


def _building_pairs(occ: OccupancyMap, n: int) -> list:
    """n start-goal pairs on open floor whose planned paths are 9–11 m (seeded, so fixed)."""
    cm = Costmap(occ)
    free = np.argwhere(cm.costs == 0)
    rng = np.random.default_rng(0)
    pairs: list = []
    while len(pairs) < n:
        a, b = free[rng.integers(len(free), size=2)]
        start, goal = _cell_xy(occ.spec, a), _cell_xy(occ.spec, b)
        if not 6.0 < math.dist(start, goal) < 10.0:
            continue
        result = plan(cm, start, goal)
        if result.status is PlanStatus.OK and 9.0 <= result.length_m <= 11.0:
            pairs.append((start, goal))
    return pairs


def _cell_xy(spec: GridSpec, cell: np.ndarray) -> tuple[float, float]:
    x, y = spec.cell_to_world(cell[0], cell[1])
    return float(x), float(y)


def _with(occ: OccupancyMap, polygon: list) -> OccupancyMap:
    image = occ.image.copy()
    image[polygon_mask(occ.spec, polygon)] = OCCUPIED_PX
    return OccupancyMap(image, occ.spec, occ.name)


def _first_free(occ: OccupancyMap) -> tuple[float, float]:
    """The indoor start, or for a bigger map the open cell nearest the map's centre."""
    if occ.spec.width * occ.spec.height < 200_000:
        return 1.0, 1.0
    cm = Costmap(occ)
    free = np.argwhere(cm.costs == 0)
    centre = np.array([occ.spec.height / 2, occ.spec.width / 2])
    r, c = free[np.argmin(np.hypot(*(free - centre).T))]
    x, y = occ.spec.cell_to_world(r, c)
    return float(x), float(y)


def _load(avg: tuple[float, float, float]) -> str:
    return ", ".join(f"{v:.1f}" for v in avg)


if __name__ == "__main__":
    raise SystemExit(main())
