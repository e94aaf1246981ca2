"""``covnav bench cpp``: the thesis' coverage-planner benchmark (§5.1, Table 5.2).

For every map (ROS YAML, PNG/PGM/JPG, HouseExpo JSON; see ``services/cpp_planner/maps.py``) that
passes the ``--max-px`` filter, and every algorithm asked for, it plans once and computes the
§5.1.1 metrics (``services/cpp_planner/metrics.py``).
Maps with the same file stem are loaded once (the first path given wins), so
``--maps json_original json_reconstructed`` prefers the original HouseExpo JSONs.

Before planning, ipa's map correction (``services/cpp_planner/map_correction.py``;
``--map-correction N``, default 2, 0 = off) opens the free space and keeps its largest component;
metrics count that free space. The start pose of every map is the admissible centre cell
(``problem.centre_free``; ``services/cpp_planner/selection.py``) nearest the centroid of the free
space (the free cell nearest it if no centre is admissible). The compute time
``time_s`` is the wall time of ``plan(problem)`` on a freshly built problem, so the robot-radius
erosion counts when an algorithm uses it; ``cpu_time_s`` is the CPU time of the worker process over
the same call (less sensitive to other load on the machine; threads add up). A planner failure
is recorded as its error code in the CSV and the run goes on; ``--timeout-s`` bounds the CPU time
of each plan (SIGPROF in the worker → TIMEOUT).

Every plan is then smoothed as the planner service smooths it (``services/cpp_planner/smoothing.py``
with the service's ``HandlerConfig`` limits; ``--no-smooth``: not) and measured again: the
``smoothed_*`` columns, ``smooth_time_s`` / ``smooth_cpu_time_s`` its cost; the plain columns stay
the planner's own plan (the thesis' Table 5.2 compares those).

One process per map (``ProcessPoolExecutor``, ``--jobs`` default = all cores); a plain-text progress
bar on stderr. Outputs in ``--out`` (default ``out/bench_cpp/``): ``per_map.csv`` (one row per map ×
algorithm), ``summary.md`` (Table 5.2 layout, ours beside the thesis, targets, smoothing, scale
slope), ``figures/<map>__<algorithm>.png`` (and ``…__smoothed.png``) for the first ``--figures``
maps. ``--results FILE`` also writes the summary there. With ``--json`` the last stdout line is
``{"maps": N, "algorithms": {name: {metric: {"mean", "std", "median"}}}}``.

``--scale`` is the building-map run: default maps ``../shared/data/ipa_maps`` beside the
repository (ipa's maps are LGPL for non-commercial use and not in it; without them give ``--maps``,
e.g. the generated buildings of ``python -m bench.fixtures.building_map --out DIR``),
ground-truth segmentation images excluded, 0.05 m/px, no size filter; the summary reports compute
time against free area and the log-log slope per algorithm.
"""

from __future__ import annotations

import argparse
import csv
import fnmatch
import json
import math
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from services.cpp_planner import figures, maps
from services.cpp_planner.budget import CpuBudget
from services.cpp_planner.handler import HandlerConfig, smoothing_params
from services.cpp_planner.map_correction import MapCorrectionParams, correct_free_space
from services.cpp_planner.metrics import PlanMetrics, plan_metrics, swept_disc_mask
from services.cpp_planner.problem import (
    Algorithm,
    CoverageProblem,
    PlanningError,
    UnknownAlgorithm,
)
from services.cpp_planner.selection import ALGORITHM_NAMES, resolve_algorithms, start_cell
from services.cpp_planner.smoothing import smooth_plan

SMOOTHED_METRICS = ("coverage_path_pct", "coverage_pose_pct", "path_length_m", "rotation_rad",
                    "n_poses", "n_poses_outside", "n_links_blocked")
METRIC_NAMES = (tuple(f.name for f in fields(PlanMetrics)) + ("cpu_time_s",)
                + tuple(f"smoothed_{name}" for name in SMOOTHED_METRICS)
                + ("smooth_time_s", "smooth_cpu_time_s"))
CSV_MAP_COLUMNS = ("map", "source", "height_px", "width_px", "resolution_m", "free_area_m2",
                   "start_row", "start_col", "algorithm", "status", "message")

# Thesis Table 5.2 (mean, std) per algorithm: C% (poses only), Tc [s], P_len [m], θ_T [rad], ρ_path.
THESIS_TABLE_5_2 = {
    "grid_tsp": {"coverage_pose_pct": (98.93, 1.29), "time_s": (3.47, 3.82),
                 "path_length_m": (56.045, 35.47), "rotation_rad": (68.01, 31.01),
                 "density": (1.30, 0.1)},
    "boustrophedon": {"coverage_pose_pct": (86.56, 5.57), "time_s": (1.34, 0.73),
                      "path_length_m": (54.25, 35.24), "rotation_rad": (29.89, 12.21),
                      "density": (0.19, 0.02)},
    "neural_network": {"coverage_pose_pct": (96.04, 2.65), "time_s": (0.03, 0.03),
                       "path_length_m": (205.12, 174.65), "rotation_rad": (57.94, 52.51),
                       "density": (1.46, 0.09)},
    "convex_spp": {"coverage_pose_pct": (98.93, 0.01), "time_s": (3.37, 3.75),
                   "path_length_m": (61.80, 33.82), "rotation_rad": (67.39, 30.82),
                   "density": (1.30, 0.07)},
    "energy_functional": {"coverage_pose_pct": (96.27, 2.54), "time_s": (0.008, 0.004),
                          "path_length_m": (75.88, 49.12), "rotation_rad": (38.51, 14.69),
                          "density": (1.45, 0.10)},
    "contour_lines": {"coverage_pose_pct": (62.72, 11.16), "time_s": (0.06, 0.02),
                      "path_length_m": (69.35, 36.55), "rotation_rad": (52.01, 19.12),
                      "density": (2.22, 0.85)},
}


@dataclass(frozen=True)
class BenchConfig:
    """Every benchmark setting, with its default (the CLI reads its defaults from here)."""

    maps: tuple[str, ...] = ()
    algorithms: str = "all"
    resolution_m: float = 0.015
    robot_radius_m: float = 0.3
    coverage_radius_m: float = 0.3
    max_px: int = 700
    out_dir: str = "out/bench_cpp"
    results_md: str | None = None
    is_json: bool = False
    jobs: int = 0  # 0 = all cores
    limit: int | None = None
    timeout_s: float = 120.0
    n_figure_maps: int = 3
    exclude: tuple[str, ...] = ()
    is_scale: bool = False
    map_correction: int = MapCorrectionParams.closing_neighborhood_size  # ipa's; 0 = off
    params: tuple[str, ...] = ()  # "algorithm.name=value": a planner parameter for every map
    smooth: bool = True  # also smooth every plan and measure it again


def scale_defaults(cfg: BenchConfig, *, repo_root: Path) -> BenchConfig:
    """The ``--scale`` run: ipa building maps at 0.05 m/px, no size filter, no segmentations.
    ValueError when no ``--maps`` is given and the default ipa folder is missing."""
    ipa_maps = (repo_root / ".." / "shared" / "data" / "ipa_maps").resolve()
    if not cfg.maps and not ipa_maps.is_dir():
        raise ValueError(
            f"--scale reads the ipa building maps from {ipa_maps} by default, and that folder "
            "does not exist (the ipa maps are LGPL for non-commercial use, so the repository does "
            "not hold them). Give --maps PATH: the ipa test maps, or generated buildings from "
            "`python -m bench.fixtures.building_map --out out/buildings`")
    maps_given = cfg.maps or (str(ipa_maps),)
    return replace(cfg, maps=maps_given, resolution_m=0.05, max_px=10_000,
                   exclude=cfg.exclude + ("*_gt_segmentation*",),
                   out_dir=cfg.out_dir if cfg.out_dir != BenchConfig.out_dir
                   else "out/bench_cpp_scale")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        cfg = config_from_args(argv)
        algorithms, skipped = resolve_algorithms(cfg.algorithms)
        map_paths = select_maps(cfg)
    except (ValueError, maps.MapLoadError, UnknownAlgorithm) as exc:
        print(f"bench: {exc}", file=sys.stderr)
        return 2
    for message in skipped:
        print(f"bench: skipping {message}", file=sys.stderr)
    if not algorithms or not map_paths:
        print("bench: nothing to run (no algorithm available or no map selected)", file=sys.stderr)
        return 1
    started = (f"{time.strftime('%Y-%m-%d %H:%M:%S')} at {_git_revision()} (load average at "
               f"the start {os.getloadavg()[0]:.1f})")
    rows = run_all(cfg, algorithms=algorithms, map_paths=map_paths)
    out_dir = Path(cfg.out_dir)
    write_csv(out_dir / "per_map.csv", rows)
    command = "python -m bench.cpp_planner " + shlex.join(argv)
    summary = summary_markdown(cfg, rows, algorithms=list(algorithms), skipped=skipped,
                               command=command, started=started)
    for target in [out_dir / "summary.md"] + ([Path(cfg.results_md)] if cfg.results_md else []):
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(summary)
    print(summary)
    if cfg.is_json:
        print(json.dumps(summary_json(rows, algorithms=list(algorithms))))
    return 0


def _git_revision() -> str:
    """Short commit of the repository, and whether the planner package has uncommitted changes."""
    repo = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repo, text=True,
                              capture_output=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "services/cpp_planner"], cwd=repo,
                               text=True, capture_output=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown commit"
    return f"commit {head or 'unknown'}" + (" + uncommitted planner changes" if dirty else "")


def build_parser() -> argparse.ArgumentParser:
    d = BenchConfig()
    p = argparse.ArgumentParser(prog="covnav bench cpp", description=__doc__.split("\n")[0])
    p.add_argument("--maps", nargs="+", default=list(d.maps), metavar="PATH",
                   help="map files or folders (*.yaml, *.png, *.pgm, *.jpg, *.json)")
    p.add_argument("--algorithms", default=d.algorithms, help="all, or a,b,c")
    p.add_argument("--resolution", type=float, default=None, dest="resolution_m",
                   help=f"m/px for images and HouseExpo JSON (default {d.resolution_m})")
    p.add_argument("--robot-radius", type=float, default=d.robot_radius_m, dest="robot_radius_m",
                   help=f"robot radius [m] (default {d.robot_radius_m})")
    p.add_argument("--coverage-radius", type=float, default=d.coverage_radius_m,
                   dest="coverage_radius_m",
                   help=f"radius of the covering tool [m] (default {d.coverage_radius_m})")
    p.add_argument("--max-px", type=int, default=None, dest="max_px",
                   help=f"keep maps whose raster is ≤ N × N px (default {d.max_px})")
    p.add_argument("--out", default=d.out_dir, dest="out_dir",
                   help=f"folder for per-map results and figures (default {d.out_dir})")
    p.add_argument("--results", default=d.results_md, dest="results_md",
                   help="also write the summary markdown here (e.g. docs/results_cpp.md)")
    p.add_argument("--json", action="store_true", dest="is_json",
                   help="print the summary as one JSON line")
    p.add_argument("--jobs", type=int, default=d.jobs, help="worker processes (0 = all cores)")
    p.add_argument("--limit", type=int, default=d.limit, help="first N maps only")
    p.add_argument("--timeout-s", type=float, default=d.timeout_s, dest="timeout_s",
                   help="CPU seconds allowed per plan")
    p.add_argument("--figures", type=int, default=d.n_figure_maps, dest="n_figure_maps",
                   help="draw figures for the first N maps")
    p.add_argument("--exclude", action="append", default=list(d.exclude), metavar="GLOB",
                   help="skip map files whose name matches (repeatable)")
    p.add_argument("--map-correction", type=int, default=d.map_correction, metavar="N",
                   help="ipa's map correction: open the free space with N 3×3 iterations and "
                        f"keep its largest component (default {d.map_correction}; 0 = off)")
    p.add_argument("--scale", action="store_true", dest="is_scale",
                   help="ipa building maps, 0.05 m/px, compute time vs free area")
    p.add_argument("--param", action="append", default=list(d.params), dest="params",
                   metavar="ALGORITHM.NAME=VALUE",
                   help="a planner parameter instead of its ipa default, e.g. "
                        "boustrophedon.lane_spacing_m=0.57 (repeatable)")
    p.add_argument("--no-smooth", action="store_false", dest="smooth",
                   help="measure the planners' plans only, not their smoothed plans too")
    return p


def algorithm_params(cfg: BenchConfig, algorithm: str) -> dict[str, float]:
    """The ``--param`` values given for one algorithm (checked by ``config_from_args``)."""
    return {name: float(value) for key, value in (p.split("=", 1) for p in cfg.params)
            for owner, name in [key.split(".", 1)] if owner == algorithm}


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def config_from_args(argv: list[str]) -> BenchConfig:
    """Parsed and validated settings; ValueError with the reason."""
    args = vars(build_parser().parse_args(argv))
    explicit = {k: v for k, v in args.items() if v is not None}
    explicit["maps"] = tuple(args["maps"])
    explicit["exclude"] = tuple(args["exclude"])
    explicit["params"] = tuple(args["params"])
    for given in explicit["params"]:
        key, _, value = given.partition("=")
        owner, _, name = key.partition(".")
        if not (owner in ALGORITHM_NAMES and name and _is_number(value)):
            raise ValueError(f"--param {given!r}: expected ALGORITHM.NAME=NUMBER with ALGORITHM "
                             f"one of {list(ALGORITHM_NAMES)}")
    cfg = BenchConfig(**explicit)
    if cfg.is_scale:
        scaled = scale_defaults(cfg, repo_root=Path(__file__).resolve().parents[1])
        cfg = replace(scaled, **{k: explicit[k] for k in ("resolution_m", "max_px")
                                 if k in explicit})
    if not cfg.maps:
        raise ValueError("--maps is required (files or folders), unless --scale")
    sizes = (cfg.resolution_m, cfg.robot_radius_m, cfg.coverage_radius_m, cfg.timeout_s)
    if not all(math.isfinite(v) and v > 0 for v in sizes):
        raise ValueError("resolution, radii and timeout must be positive numbers")
    if cfg.max_px < 1 or cfg.jobs < 0 or (cfg.limit is not None and cfg.limit < 1):
        raise ValueError("--max-px and --limit must be ≥ 1, --jobs ≥ 0")
    if cfg.map_correction < 0:
        raise ValueError("--map-correction must be ≥ 0")
    return cfg


def select_maps(cfg: BenchConfig) -> list[Path]:
    """Map files after exclusion, de-duplication by stem, the size filter and ``--limit``."""
    chosen: dict[str, Path] = {}
    for path in maps.find_map_files(list(cfg.maps)):
        if any(fnmatch.fnmatch(path.name, pattern) for pattern in cfg.exclude):
            continue
        if path.stem in chosen:
            continue
        if path.suffix.lower() == ".png" and path.with_suffix(".yaml").exists():
            continue  # the image of a ROS map YAML: the YAML carries its resolution
        if maps.fits_max_px(path, max_px=cfg.max_px, resolution_m=cfg.resolution_m):
            chosen[path.stem] = path
    selected = list(chosen.values())
    return selected[: cfg.limit] if cfg.limit else selected


def run_all(cfg: BenchConfig, *, algorithms: dict[str, Algorithm],
            map_paths: list[Path]) -> list[dict]:
    """Rows (one per map × algorithm) in map order; a progress bar on stderr."""
    figure_dir = Path(cfg.out_dir) / "figures"
    tasks = [(path, {"cfg": cfg, "algorithms": algorithms,
                     "figure_dir": figure_dir if i < cfg.n_figure_maps else None})
             for i, path in enumerate(map_paths)]
    results: dict[int, list[dict]] = {}
    progress = _Progress(len(tasks))
    for index, rows in _run_tasks(tasks, jobs=cfg.jobs or os.cpu_count() or 1):
        results[index] = rows
        progress.step(sum(r["status"] != "OK" for r in rows))
    progress.close()
    return [row for i in sorted(results) for row in results[i]]


def _run_tasks(tasks: list[tuple[Path, dict]], *, jobs: int) -> Iterator[tuple[int, list[dict]]]:
    if jobs == 1:
        for index, task in enumerate(tasks):
            yield index, bench_map(task[0], **task[1])
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks))) as pool:
        futures = {pool.submit(bench_map, path, **kwargs): i
                   for i, (path, kwargs) in enumerate(tasks)}
        for future in as_completed(futures):
            yield futures[future], future.result()


def bench_map(path: Path, *, cfg: BenchConfig, algorithms: dict[str, Algorithm],
              figure_dir: Path | None) -> list[dict]:
    """Plan one map with every algorithm; one row per algorithm (a map-level failure: one row)."""
    try:
        grid = maps.load_map(path, resolution_m=cfg.resolution_m)
    except maps.MapLoadError as exc:
        return [{"map": path.stem, "source": str(path), "algorithm": "*",
                 "status": "MAP_LOAD_ERROR", "message": str(exc)}]
    grid = replace(grid, free=correct_free_space(
        grid.free, closing_neighborhood_size=cfg.map_correction))
    start_rc = start_cell(grid.free, robot_radius_px=cfg.robot_radius_m / grid.resolution_m)
    base = {"map": grid.name, "source": str(path), "height_px": grid.free.shape[0],
            "width_px": grid.free.shape[1], "resolution_m": grid.resolution_m,
            "free_area_m2": round(grid.free_area_m2, 4),
            "start_row": start_rc[0], "start_col": start_rc[1]}
    rows = []
    for name, plan in algorithms.items():
        problem = CoverageProblem(free=grid.free, target=grid.free, resolution_m=grid.resolution_m,
                                  robot_radius_m=cfg.robot_radius_m,
                                  coverage_radius_m=cfg.coverage_radius_m, start_rc=start_rc,
                                  params=algorithm_params(cfg, name))
        row = {**base, "algorithm": name}
        row.update(_plan_and_measure(plan, problem, timeout_s=cfg.timeout_s, smooth=cfg.smooth,
                                     figure_path=figure_dir / f"{grid.name}__{name}.png"
                                     if figure_dir else None))
        rows.append(row)
    return rows


def _plan_and_measure(plan: Algorithm, problem: CoverageProblem, *, timeout_s: float,
                      smooth: bool, figure_path: Path | None) -> dict:
    """Status, message and metrics of one plan (and of its smoothed plan when ``smooth``);
    failures become their error code."""
    try:
        with CpuBudget(timeout_s):
            t0, cpu0 = time.perf_counter(), time.process_time()
            poses = np.asarray(plan(problem), dtype=float).reshape(-1, 3)
            time_s, cpu_time_s = time.perf_counter() - t0, time.process_time() - cpu0
    except PlanningError as exc:
        return {"status": exc.code, "message": str(exc)}
    except Exception as exc:  # noqa: BLE001 - one planner crash must not end the benchmark
        return {"status": "CRASH", "message": f"{type(exc).__name__}: {exc}"}
    result = plan_metrics(problem, poses, time_s=time_s)
    _save_figure(figure_path, problem, poses, result)
    row = {"status": "OK", "message": "", **result.as_dict(), "cpu_time_s": cpu_time_s}
    if smooth:
        row.update(_smooth_and_measure(problem, poses, timeout_s=timeout_s,
                                       figure_path=figure_path))
    return row


def _smooth_and_measure(problem: CoverageProblem, poses: np.ndarray, *, timeout_s: float,
                        figure_path: Path | None) -> dict:
    """``smoothed_*`` metrics and the smoothing's cost, or a message saying why there are none."""
    try:
        with CpuBudget(timeout_s):
            t0, cpu0 = time.perf_counter(), time.process_time()
            smoothed = smooth_plan(problem, poses, smoothing_params(problem, HandlerConfig()))
            time_s, cpu_time_s = time.perf_counter() - t0, time.process_time() - cpu0
    except PlanningError as exc:
        return {"message": f"smoothing: {exc.code} {exc}"}
    result = plan_metrics(problem, smoothed.poses, time_s=time_s)
    if figure_path is not None:
        _save_figure(figure_path.with_name(f"{figure_path.stem}__smoothed.png"), problem,
                     smoothed.poses, result)
    return {**{f"smoothed_{name}": getattr(result, name) for name in SMOOTHED_METRICS},
            "smooth_time_s": time_s, "smooth_cpu_time_s": cpu_time_s}


def _save_figure(figure_path: Path | None, problem: CoverageProblem, poses: np.ndarray,
                 result: PlanMetrics) -> None:
    if figure_path is None:
        return
    covered = swept_disc_mask(problem.free.shape, poses[:, :2], is_swept=True,
                              radius_px=problem.coverage_radius_px)
    title = (f"{figure_path.stem.replace('__', ' / ')}  {len(poses)} poses  "
             f"C_path {result.coverage_path_pct:.1f}%  C_pose {result.coverage_pose_pct:.1f}%")
    figures.save_plan_figure(figure_path, problem.free, poses, target=problem.target,
                             covered=covered, title=title)


class _Progress:
    """A plain-text progress bar on stderr (redrawn in place on a terminal, else every 10 %)."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.t0 = time.monotonic()
        self.is_tty = sys.stderr.isatty()
        self.last_tenth = -1

    def step(self, n_failed: int) -> None:
        self.done += 1
        self.failed += n_failed
        tenth = 10 * self.done // max(self.total, 1)
        if self.is_tty or tenth != self.last_tenth or self.done == self.total:
            self.last_tenth = tenth
            sys.stderr.write(("\r" if self.is_tty else "") + self._line()
                             + ("" if self.is_tty else "\n"))
            sys.stderr.flush()

    def close(self) -> None:
        if self.is_tty:
            sys.stderr.write("\n")

    def _line(self) -> str:
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else 0.0
        filled = int(30 * self.done / max(self.total, 1))
        return (f"[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} maps"
                f"  {self.failed} failed plans  {elapsed:.0f}s elapsed  eta {eta:.0f}s")


def write_csv(path: Path, rows: list[dict]) -> Path:
    """One row per map × algorithm; metric columns empty for failed plans."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_MAP_COLUMNS + METRIC_NAMES,
                                extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def metric_stats(rows: list[dict], *, algorithm: str) -> dict[str, dict[str, float]]:
    """{metric: {mean, std, median}} over the successful plans of one algorithm."""
    ok = [r for r in rows if r["algorithm"] == algorithm and r["status"] == "OK"]
    stats = {}
    for metric in METRIC_NAMES:
        values = np.array([float(r[metric]) for r in ok if r.get(metric, "") != ""])
        if len(values) == 0:
            continue
        stats[metric] = {"mean": float(values.mean()),
                         "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                         "median": float(np.median(values))}
    return stats


def summary_json(rows: list[dict], *, algorithms: list[str]) -> dict:
    n_maps = len({r["map"] for r in rows})
    return {"maps": n_maps, "algorithms": {a: metric_stats(rows, algorithm=a) for a in algorithms}}


def summary_markdown(cfg: BenchConfig, rows: list[dict], *, algorithms: list[str],
                     skipped: list[str], command: str, started: str) -> str:
    """The whole report: settings, Table 5.2 layout, targets, failures, scale."""
    stats = {a: metric_stats(rows, algorithm=a) for a in algorithms}
    n_maps = len({r["map"] for r in rows})
    lines = [
        "# Coverage-planner benchmark (thesis §5.1, Table 5.2)", "",
        f"Run {started} on {os.cpu_count()} cores (load average at the end "
        f"{', '.join(f'{v:.1f}' for v in os.getloadavg())}; other work on the machine inflates "
        f"times), {n_maps} maps, robot radius {cfg.robot_radius_m} m, coverage radius "
        f"{cfg.coverage_radius_m} m, resolution {cfg.resolution_m} m/px for images and "
        f"HouseExpo JSON, maps ≤ {cfg.max_px} px. Start: the admissible centre cell nearest the "
        "free-space centroid. Map correction (``map_correction.py``): ipa's 3×3 opening of the "
        f"free space, {cfg.map_correction} iterations, then its largest component (0 = off). "
        "Command:", "", f"    {command}", "",
    ]
    lines += [f"- not run: {m}" for m in skipped] + ([""] if skipped else [])
    lines += _table_5_2(stats, rows, algorithms=algorithms)
    lines += _targets_table(stats, rows, algorithms=algorithms)
    lines += _smoothing_section(rows, algorithms=algorithms)
    lines += _scale_section(rows, algorithms=algorithms, is_per_map=cfg.is_scale)
    lines += _failures_section(rows)
    return "\n".join(lines) + "\n"


TABLE_METRICS = (("coverage_pose_pct", "C% poses [%]"), ("coverage_path_pct", "C% path [%]"),
                 ("coverage_pose_free_pct", "C% poses, free area [%]"),
                 ("coverage_path_free_pct", "C% path, free area [%]"),
                 ("time_s", "T_c [s]"), ("path_length_m", "P_len [m]"),
                 ("rotation_rad", "θ_T [rad]"), ("density", "ρ_path"), ("n_poses", "poses"),
                 ("smoothed_coverage_path_pct", "C% path, smoothed [%]"),
                 ("smoothed_path_length_m", "P_len, smoothed [m]"),
                 ("smoothed_rotation_rad", "θ_T, smoothed [rad]"),
                 ("smoothed_n_poses", "poses, smoothed"))


def _table_5_2(stats: dict, rows: list[dict], *, algorithms: list[str]) -> list[str]:
    """Ours (mean ± std, then median) beside the thesis' mean ± std, per algorithm."""
    header = "| # | algorithm | | " + " | ".join(t for _, t in TABLE_METRICS) + " | plans ok |"
    lines = ["## Table 5.2 layout: ours beside the thesis", "",
             "C% poses = footprint stamped at each pose only (the thesis' C%); C% path = footprint "
             "swept along the straight links (Bormann et al.). Both over the accessible area "
             "(as ipa evaluates, ``metrics.py``): the free cells within the coverage radius of "
             "the robot-centre space connected to the start (free space eroded by the robot "
             "radius), so the wall band no footprint can touch and rooms behind doorways "
             "narrower than the robot do not count; 'free area' = the same over every free "
             "cell of the map.", "", header,
             "|" + "---|" * (len(TABLE_METRICS) + 4)]
    for name in algorithms:
        number = ALGORITHM_NAMES.index(name) + 1 if name in ALGORITHM_NAMES else "-"
        ours, thesis = stats[name], THESIS_TABLE_5_2.get(name, {})
        n_ok, n_all = _count_ok(rows, name)
        mean_cells = [_mean_std(ours.get(m)) for m, _ in TABLE_METRICS]
        median_cells = [_fmt(ours[m]["median"]) if m in ours else "—" for m, _ in TABLE_METRICS]
        thesis_cells = [f"{_fmt(thesis[m][0])} ± {_fmt(thesis[m][1])}" if m in thesis else ""
                        for m, _ in TABLE_METRICS]
        lines.append(f"| {number} | {name} | ours | " + " | ".join(mean_cells)
                     + f" | {n_ok}/{n_all} |")
        lines.append("| | | ours, median | " + " | ".join(median_cells) + " | |")
        lines.append("| | | thesis | " + " | ".join(thesis_cells) + " | |")
    return lines + [""]


def _targets_table(stats: dict, rows: list[dict], *, algorithms: list[str]) -> list[str]:
    """Issue 4's targets: coverage ≥ 99 %, median time ≤ thesis mean, length ≤ 1.25 × bound."""
    lines = ["## Targets", "",
             "| algorithm | C% path mean (≥ 99) | C% path, free area | median T_c [s] | "
             "median CPU [s] | thesis mean T_c [s] | ratio | ratio, CPU | "
             "P_len / (area / 2Rc) mean (≤ 1.25) | median | same, free area: mean | "
             "poses outside | links blocked |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in algorithms:
        ours = stats[name]
        if not ours:
            lines.append(f"| {name} | no successful plan | | | | | | | | | | | |")
            continue
        thesis_time = THESIS_TABLE_5_2.get(name, {}).get("time_s", (math.nan,))[0]
        median_time = ours["time_s"]["median"]
        ok_rows = [r for r in rows if r["algorithm"] == name and r["status"] == "OK"]
        lines.append(
            f"| {name} | {_fmt(ours['coverage_path_pct']['mean'])} | "
            f"{_fmt(ours['coverage_path_free_pct']['mean'])} | {_fmt(median_time)} | "
            f"{_fmt(ours['cpu_time_s']['median'])} | {_fmt(thesis_time)} | "
            f"{_fmt(median_time / thesis_time)} | "
            f"{_fmt(ours['cpu_time_s']['median'] / thesis_time)} | "
            f"{_fmt(ours['length_ratio']['mean'])} | {_fmt(ours['length_ratio']['median'])} | "
            f"{_fmt(ours['length_ratio_free']['mean'])} | "
            f"{sum(int(r['n_poses_outside']) for r in ok_rows)} | "
            f"{sum(int(r['n_links_blocked']) for r in ok_rows)} |")
    return lines + ["", "ratio = our median compute time / the thesis' mean (≤ 1 meets the "
                    "target); ratio, CPU = the same with the worker's CPU time, which other load "
                    "on the machine inflates less; the path-length bound is the accessible area / "
                    "(2·coverage radius) (free area: every free cell's area / (2·coverage "
                    "radius)).", ""]


def _smoothing_section(rows: list[dict], *, algorithms: list[str]) -> list[str]:
    """Each algorithm's plans beside their smoothed plans, over the maps where both exist."""
    limits = HandlerConfig()
    lines = ["## Plan smoothing", "",
             "The same plans smoothed as the planner service smooths them (``smoothing.py``, "
             "the service's limits: coverage of the accessible area may drop by at most "
             f"{limits.smooth_max_loss_pct} points per plan, the path stays within "
             f"{limits.smooth_max_deviation_m} m of every waypoint dropped, new links over "
             f"{limits.smooth_max_link_m} m are split), measured again with the same metrics. "
             "Means over the maps; 'change' = smoothed / plan − 1 of the means (the median of "
             "the per-map changes in brackets); cost = CPU time of the smoothing.", "",
             "| algorithm | maps | C% path [%] | smoothed | worst change [points] | "
             "C% poses [%] | smoothed | P_len [m] | smoothed | change | θ_T [rad] | smoothed | "
             "change | poses | smoothed | median cost [ms] | cost / planning CPU (median) | "
             "poses outside, links blocked |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in algorithms:
        both = [r for r in rows if r["algorithm"] == name and r["status"] == "OK"
                and r.get("smoothed_rotation_rad", "") != ""]
        cells = _smoothing_cells(both) if both else ["0", "no smoothed plan"] + [""] * 15
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + [""]


def _smoothing_cells(rows: list[dict]) -> list[str]:
    """One algorithm's row of the smoothing table (``rows``: its plans with smoothed metrics)."""
    def column(key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in rows])

    coverage_change = column("smoothed_coverage_path_pct") - column("coverage_path_pct")
    cells = [str(len(rows)), _fmt(column("coverage_path_pct").mean()),
             _fmt(column("smoothed_coverage_path_pct").mean()), f"{coverage_change.min():+.3f}",
             _fmt(column("coverage_pose_pct").mean()),
             _fmt(column("smoothed_coverage_pose_pct").mean())]
    for metric in ("path_length_m", "rotation_rad"):
        raw, smoothed = column(metric), column(f"smoothed_{metric}")
        per_map = float(np.median(smoothed / np.maximum(raw, 1e-9) - 1.0))
        cells += [_fmt(raw.mean()), _fmt(smoothed.mean()),
                  f"{100 * (smoothed.mean() / raw.mean() - 1):+.1f} % ({100 * per_map:+.1f} %)"]
    cost = column("smooth_cpu_time_s")
    return cells + [_fmt(column("n_poses").mean()), _fmt(column("smoothed_n_poses").mean()),
                    _fmt(1000 * float(np.median(cost))),
                    _fmt(float(np.median(cost / np.maximum(column("cpu_time_s"), 1e-9)))),
                    f"{int(column('smoothed_n_poses_outside').sum())}, "
                    f"{int(column('smoothed_n_links_blocked').sum())}"]


def _scale_section(rows: list[dict], *, algorithms: list[str], is_per_map: bool) -> list[str]:
    """Compute time against free area: the log-log slope per algorithm (and per map if asked)."""
    lines = ["## Compute time vs free area", "",
             "Slope of log(time) against log(free area) over the successful plans (wall time "
             "and worker CPU time).", "",
             "| algorithm | maps | slope, wall | slope, CPU | max T_c [s] | max CPU [s] | on map |",
             "|---|---|---|---|---|---|---|"]
    for name in algorithms:
        ok = [r for r in rows if r["algorithm"] == name and r["status"] == "OK"]
        areas = np.array([float(r["free_area_m2"]) for r in ok])
        if len(np.unique(areas)) < 3:
            lines.append(f"| {name} | {len(ok)} | too few maps | | | | |")
            continue
        wall = np.array([max(float(r["time_s"]), 1e-6) for r in ok])
        cpu = np.array([max(float(r["cpu_time_s"]), 1e-6) for r in ok])
        slopes = [float(np.polyfit(np.log(areas), np.log(t), 1)[0]) for t in (wall, cpu)]
        worst = ok[int(np.argmax(wall))]
        lines.append(f"| {name} | {len(ok)} | {slopes[0]:.2f} | {slopes[1]:.2f} | "
                     f"{_fmt(wall.max())} | {_fmt(cpu.max())} | {worst['map']} |")
    lines.append("")
    if is_per_map:
        lines += _per_map_times(rows, algorithms=algorithms)
    return lines


def _per_map_times(rows: list[dict], *, algorithms: list[str]) -> list[str]:
    """One line per map: wall / CPU seconds of each algorithm, or its error code."""
    by_map: dict[str, dict[str, dict]] = {}
    for row in rows:
        by_map.setdefault(row["map"], {})[row["algorithm"]] = row
    lines = ["| map | free area [m²] | " + " | ".join(f"{a} wall / CPU [s]" for a in algorithms)
             + " |", "|---|---|" + "---|" * len(algorithms)]
    for name, per_algo in by_map.items():
        first = next(iter(per_algo.values()))
        cells = [_time_cell(per_algo.get(a)) for a in algorithms]
        lines.append(f"| {name} | {_fmt(float(first.get('free_area_m2', math.nan)))} | "
                     + " | ".join(cells) + " |")
    return lines + [""]


def _time_cell(row: dict | None) -> str:
    if row is None:
        return ""
    if row["status"] != "OK":
        return row["status"]
    return f"{_fmt(float(row['time_s']))} / {_fmt(float(row['cpu_time_s']))}"


def _failures_section(rows: list[dict], *, max_listed: int = 20) -> list[str]:
    failed = [r for r in rows if r["status"] != "OK"]
    if not failed:
        return ["No planner failure.", ""]
    lines = [f"## Failures ({len(failed)})", ""]
    for row in failed[:max_listed]:
        lines.append(f"- {row['algorithm']} on {row['map']}: {row['status']} {row['message']}")
    if len(failed) > max_listed:
        lines.append(f"- … {len(failed) - max_listed} more in per_map.csv")
    return lines + [""]


def _count_ok(rows: list[dict], name: str) -> tuple[int, int]:
    mine = [r for r in rows if r["algorithm"] == name]
    return sum(r["status"] == "OK" for r in mine), len(mine)


def _mean_std(stat: dict[str, float] | None) -> str:
    return "—" if stat is None else f"{_fmt(stat['mean'])} ± {_fmt(stat['std'])}"


def _fmt(value: float) -> str:
    return "—" if not math.isfinite(value) else f"{value:.4g}"


if __name__ == "__main__":
    raise SystemExit(main())
