"""``covnav plan``: plan one coverage path on one map from the command line.

    covnav plan --map MAP [--region MASK] --algorithm NAME [--robot-radius 0.3]
                [--coverage-radius 0.3] [--start X Y] [--resolution 0.015] [--json] [--png OUT]
                [--map-correction 2] [--no-smooth]

MAP is a ROS map YAML, a PNG/PGM/JPG (at ``--resolution``, origin 0,0) or a HouseExpo JSON
(``maps.py``). MASK is an image of the map's size whose pixels > 127 are the region to cover
(default: all free space). ``--start X Y`` is in the map frame (metres); without it the start is
the admissible centre cell nearest the free-space centroid, as in the benchmark. It prints the
§5.1.1 metrics (``metrics.py``); ``--png`` writes a Fig. 5.1-style figure; ``--json`` prints one
JSON line ``{"map", "algorithm", "status", "message", "stats", "poses": [[x_m, y_m, yaw], ...]}``
with poses in the map frame (``GridSpec.cell_to_world``; yaw in radians). Exit code 0 on a
plan, 1 when the planner fails (its error code is printed), 2 on bad arguments or an unreadable
map.

The plan is smoothed as the planner service smooths it (``smoothing.py``, the service's
``HandlerConfig`` limits) unless ``--no-smooth``; the metrics are then the smoothed plan's, and
``smooth_*`` say what smoothing did (poses, coverage and θ_T before and after, its time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from common import argtypes
from services.cpp_planner import algorithms, figures, maps
from services.cpp_planner.handler import HandlerConfig, smoothing_params
from services.cpp_planner.map_correction import MapCorrectionParams, correct_free_space
from services.cpp_planner.metrics import plan_metrics, swept_disc_mask
from services.cpp_planner.problem import CoverageProblem, PlanningError, UnknownAlgorithm
from services.cpp_planner.selection import resolve_algorithms, start_cell
from services.cpp_planner.smoothing import smooth_plan

REGION_ABOVE = 127


@dataclass(frozen=True)
class PlanConfig:
    """Settings of one ``covnav plan`` call, with their defaults."""

    map_path: str = ""
    algorithm: str = ""
    region_path: str | None = None
    robot_radius_m: float = 0.3
    coverage_radius_m: float = 0.3
    start_xy_m: tuple[float, float] | None = None
    resolution_m: float = 0.015
    is_json: bool = False
    png_path: str | None = None
    map_correction: int = MapCorrectionParams.closing_neighborhood_size  # ipa's; 0 = off
    smooth: bool = True


def main(argv: list[str] | None = None) -> int:
    cfg = config_from_args(sys.argv[1:] if argv is None else argv)
    try:
        algorithms, skipped = resolve_algorithms(cfg.algorithm)
        if cfg.algorithm not in algorithms:
            raise UnknownAlgorithm("; ".join(skipped) or f"algorithm {cfg.algorithm} not found")
        grid = maps.load_map(cfg.map_path, resolution_m=cfg.resolution_m)
        problem = build_problem(cfg, grid)
    except UnknownAlgorithm as exc:
        return _fail(cfg, exc.code, str(exc), exit_code=2)
    except (ValueError, maps.MapLoadError) as exc:
        return _fail(cfg, "INVALID_REQUEST", str(exc), exit_code=2)
    try:
        t0 = time.perf_counter()
        poses = np.asarray(algorithms[cfg.algorithm](problem), float).reshape(-1, 3)
        time_s = time.perf_counter() - t0
    except PlanningError as exc:
        return _fail(cfg, exc.code, str(exc), exit_code=1)
    smoothing: dict[str, float] = {}
    if cfg.smooth:
        t0 = time.perf_counter()
        smoothed = smooth_plan(problem, poses, smoothing_params(problem, HandlerConfig()))
        poses = smoothed.poses
        smoothing = {**smoothed.stats(), "smooth_time_s": time.perf_counter() - t0}
    stats = plan_metrics(problem, poses, time_s=time_s)
    if cfg.png_path:
        _save_figure(cfg, problem, poses, coverage_path_pct=stats.coverage_path_pct)
    if cfg.is_json:
        x_m, y_m = grid.spec.cell_to_world(poses[:, 0], poses[:, 1])
        poses_m = np.column_stack([x_m, y_m, poses[:, 2]]).round(4).tolist()
        print(json.dumps({"map": grid.name, "algorithm": cfg.algorithm, "status": "OK",
                          "message": "", "stats": {**stats.as_dict(), **smoothing},
                          "poses": poses_m}))
    else:
        print(f"{grid.name} / {cfg.algorithm}: start (row, col) = {problem.start_rc}")
        for name, value in {**stats.as_dict(), **smoothing}.items():
            print(f"  {name:28s} {value:.4g}" if isinstance(value, float) else
                  f"  {name:28s} {value}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    d = PlanConfig()
    p = argparse.ArgumentParser(prog="covnav plan", description=__doc__.split("\n")[0],
                                epilog="exit status: 0 on a plan, 1 when the planner fails, "
                                       "2 on bad arguments or an unreadable map")
    p.add_argument("--map", required=True, dest="map_path", type=argtypes.existing_file,
                   help="ROS map YAML, PNG/PGM/JPG image or HouseExpo JSON")
    p.add_argument("--algorithm", required=True, choices=algorithms.names(),
                   help="coverage planner: " + ", ".join(algorithms.names()))
    p.add_argument("--region", default=d.region_path, dest="region_path",
                   type=argtypes.existing_file,
                   help="mask image of the map's size; pixels > 127 are to be covered")
    p.add_argument("--robot-radius", type=argtypes.positive_float, default=d.robot_radius_m,
                   dest="robot_radius_m", help=f"robot radius [m] (default {d.robot_radius_m})")
    p.add_argument("--coverage-radius", type=argtypes.positive_float, default=d.coverage_radius_m,
                   dest="coverage_radius_m",
                   help=f"radius of the covering tool [m] (default {d.coverage_radius_m})")
    p.add_argument("--start", type=argtypes.finite_float, nargs=2, default=d.start_xy_m,
                   dest="start_xy_m", metavar=("X", "Y"), help="start in the map frame, metres")
    p.add_argument("--resolution", type=argtypes.positive_float, default=d.resolution_m,
                   dest="resolution_m",
                   help=f"m/px for plain images and HouseExpo JSON (default {d.resolution_m})")
    p.add_argument("--json", action="store_true", dest="is_json",
                   help="print one JSON line (status, stats and the poses) instead of the metrics")
    p.add_argument("--png", default=d.png_path, dest="png_path", type=argtypes.writable_file,
                   help="write a figure here")
    p.add_argument("--map-correction", type=argtypes.nonnegative_int, default=d.map_correction,
                   metavar="N",
                   help="ipa's map correction: open the free space with N 3×3 iterations and "
                        f"keep one component (default {d.map_correction}; 0 = off)")
    p.add_argument("--no-smooth", action="store_false", dest="smooth",
                   help="keep the planner's plan as it is (default: smooth it as the planner "
                        "service does)")
    return p


def config_from_args(argv: list[str]) -> PlanConfig:
    args = vars(build_parser().parse_args(argv))
    if args["start_xy_m"] is not None:
        args["start_xy_m"] = tuple(args["start_xy_m"])
    return PlanConfig(**args)


def build_problem(cfg: PlanConfig, grid: maps.MapGrid) -> CoverageProblem:
    """The coverage problem on ``grid``: region ∩ free as target, start from the map frame.

    The free space is first corrected (``map_correction.py``): the component kept is the one
    holding ``--start`` if given, else the largest.
    """
    keep_rc = None
    if cfg.start_xy_m is not None:
        row, col = grid.spec.world_to_cell(*cfg.start_xy_m)
        keep_rc = (float(row), float(col))
    free = correct_free_space(grid.free, closing_neighborhood_size=cfg.map_correction,
                              keep_rc=keep_rc)
    target = free & _region_mask(cfg.region_path, free.shape) if cfg.region_path else free
    if keep_rc is None:
        start_rc = start_cell(free, robot_radius_px=cfg.robot_radius_m / grid.resolution_m)
    else:
        start_rc = keep_rc
    return CoverageProblem(free=free, target=target, resolution_m=grid.resolution_m,
                           robot_radius_m=cfg.robot_radius_m,
                           coverage_radius_m=cfg.coverage_radius_m, start_rc=start_rc)


def _region_mask(path: str, shape: tuple[int, int]) -> np.ndarray:
    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ValueError(f"region mask {path} is not a readable image")
    if image.shape != shape:
        raise ValueError(f"region mask {path} is {image.shape}, the map is {shape}")
    return image > REGION_ABOVE


def _save_figure(cfg: PlanConfig, problem: CoverageProblem, poses: np.ndarray, *,
                 coverage_path_pct: float) -> None:
    covered = swept_disc_mask(problem.free.shape, poses[:, :2], is_swept=True,
                              radius_px=problem.coverage_radius_px)
    title = (f"{Path(cfg.map_path).stem} / {cfg.algorithm}  {len(poses)} poses  "
             f"C_path {coverage_path_pct:.1f}%")
    assert cfg.png_path is not None
    figures.save_plan_figure(cfg.png_path, problem.free, poses, target=problem.target,
                             covered=covered, title=title)


def _fail(cfg: PlanConfig, code: str, message: str, *, exit_code: int) -> int:
    if cfg.is_json:
        print(json.dumps({"map": Path(cfg.map_path).stem, "algorithm": cfg.algorithm,
                          "status": code, "message": message, "stats": {}, "poses": []}))
    else:
        print(f"plan failed: {code}: {message}", file=sys.stderr)
    return exit_code


if __name__ == "__main__":
    raise SystemExit(main())
