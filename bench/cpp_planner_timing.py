"""Direct CPU timing of single plans on chosen maps (the scale benchmark's problem, no metrics).

``python -m bench.cpp_planner_timing --maps office_a lab_intel --algorithms grid_tsp
[--profile OUT.prof]``: builds each problem exactly as ``covnav bench cpp --scale`` does (ipa
map at 0.05 m/px, map correction, start at the centroid's nearest admissible cell) and prints one
line per plan: CPU seconds, wall seconds, pose count and the straight length of the pose chain (a
quick check that a speed-up did not change the plan). A name is a map file, a generated building
``building_<W>x<H>[_seed<N>]`` (metres; ``bench/fixtures/building_map.py``, the names its command
writes), or an ipa map in ``../shared/data/ipa_maps`` beside the repository (not in it: LGPL, non-commercial).
"""

from __future__ import annotations

import argparse
import cProfile
import re
import sys
import time
from pathlib import Path

import numpy as np

from bench.fixtures.building_map import BuildingSpec, building_free
from services.cpp_planner import maps
from services.cpp_planner.map_correction import correct_free_space
from services.cpp_planner.problem import CoverageProblem
from services.cpp_planner.selection import import_plan, start_cell

IPA_MAPS = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipa_maps"
BUILDING_NAME = re.compile(r"building_(\d+(?:\.\d+)?)x(\d+(?:\.\d+)?)(?:_seed(\d+))?")


def problem_for(name: str, *, resolution_m: float = 0.05, radius_m: float = 0.3,
                map_correction: int = 2) -> CoverageProblem:
    """The ``covnav bench cpp --scale`` problem of a named map; MapLoadError when there is no such map."""
    free, resolution_m = free_space_of(name, resolution_m=resolution_m)
    free = correct_free_space(free, closing_neighborhood_size=map_correction)
    start = start_cell(free, robot_radius_px=radius_m / resolution_m)
    return CoverageProblem(free=free, target=free, resolution_m=resolution_m,
                           robot_radius_m=radius_m, coverage_radius_m=radius_m, start_rc=start)


def free_space_of(name: str, *, resolution_m: float) -> tuple[np.ndarray, float]:
    """(free mask, m/px) of a map file, a generated building or an ipa map (module docstring)."""
    building = BUILDING_NAME.fullmatch(name)
    if building and not Path(name).exists():
        width_m, height_m, seed = building.groups()
        spec = BuildingSpec(width_m=float(width_m), height_m=float(height_m),
                            resolution_m=resolution_m, seed=int(seed or 0))
        return building_free(spec), resolution_m
    path = Path(name) if Path(name).exists() else IPA_MAPS / f"{name}.png"
    if not path.is_file():
        raise maps.MapLoadError(f"{name!r} is neither a map file, a generated building_WxH nor an "
                                f"ipa map in {IPA_MAPS} (the ipa maps are not in the repository)")
    grid = maps.load_map(path, resolution_m=resolution_m)
    return grid.free, grid.resolution_m


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.cpp_planner_timing")
    p.add_argument("--maps", nargs="+", default=["lab_intel", "office_a"])
    p.add_argument("--algorithms", default="grid_tsp,convex_spp")
    p.add_argument("--profile", default=None, help="write a cProfile dump per plan (prefix)")
    args = p.parse_args(argv)
    for name in args.maps:
        try:
            problem = problem_for(name)
        except maps.MapLoadError as exc:
            print(f"time_plans: {exc}", file=sys.stderr)
            return 2
        for algorithm in args.algorithms.split(","):
            plan = import_plan(algorithm)
            profiler = cProfile.Profile(time.process_time) if args.profile else None
            t0, cpu0 = time.perf_counter(), time.process_time()
            if profiler:
                profiler.enable()
            poses = np.asarray(plan(problem), float).reshape(-1, 3)
            if profiler:
                profiler.disable()
                profiler.dump_stats(f"{args.profile}_{Path(name).stem}_{algorithm}.prof")
            cpu, wall = time.process_time() - cpu0, time.perf_counter() - t0
            length_m = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()) * problem.resolution_m
            print(f"{Path(name).stem} {algorithm}: cpu {cpu:.2f} s wall {wall:.2f} s "
                  f"poses {len(poses)} length {length_m:.2f} m", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
