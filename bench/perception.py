"""Benchmark: median milliseconds per perception stage on synthetic OS0-like clouds.

Run: ``covnav bench perception [--repeats N] [--out docs/results_perception.md]``. Each stage is
timed alone on the output of the previous one (the same calls ``pipeline.process`` makes);
``process`` is also timed end to end, which is the figure the ≤ 5 ms target (64 × 1024) is about.
``--out`` also writes the figures as markdown, with the load they were measured under.
"""

from __future__ import annotations

import argparse
import datetime
import os
import time
from collections.abc import Callable

import numpy as np

from bench.fixtures.perception import os0_cloud
from services.perception.filters import (
    SensorMount,
    finite_mask,
    radial_mask,
    sensor_to_base,
    z_band_mask,
)
from services.perception.outliers import statistical_inlier_mask
from services.perception.pipeline import PerceptionConfig, outside_robot_mask, process
from services.perception.scan import points_to_scan
from services.perception.voxel import voxel_downsample

SIZES = ((16, 512), (32, 512), (64, 1024))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="covnav bench perception",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed runs per stage (median)")
    parser.add_argument("--out", help="also write the figures to this markdown file")
    args = parser.parse_args(argv)
    mount, cfg = SensorMount(), PerceptionConfig()
    print(f"median ms over {args.repeats} runs; {cfg}")
    rows: list[tuple[str, dict[str, float]]] = []
    for n_rings, n_columns in SIZES:
        rng = np.random.default_rng(0)
        points, _ = os0_cloud(
            n_rings=n_rings, n_columns=n_columns, mount=mount, rng=rng, spurious_fraction=0.002
        )
        stage_ms = _time_stages(points, mount=mount, cfg=cfg, repeats=args.repeats)
        cells = "  ".join(f"{name} {ms:.3f}" for name, ms in stage_ms.items())
        print(f"{n_rings:>2} x {n_columns:<4} ({points.shape[0]} pts): {cells}")
        rows.append((f"{n_rings} x {n_columns} ({points.shape[0]} pts)", stage_ms))
    if args.out:
        _write(args.out, rows, repeats=args.repeats)


def _write(path: str, rows: list[tuple[str, dict[str, float]]], *, repeats: int) -> None:
    stages = list(rows[0][1])
    lines = [
        "# Perception pipeline cost (issue 5: <= 5 ms per 64 x 1024 cloud)", "",
        f"Command: `covnav bench perception --repeats {repeats} --out {path}`; synthetic OS0-like "
        f"clouds (bench/fixtures/perception.py), the default PerceptionConfig; median wall ms "
        f"over {repeats} runs; load average {os.getloadavg()[0]:.1f} when written, on "
        f"{datetime.date.today().isoformat()} (the machine is shared: the figures move with it).", "",
        "| cloud | " + " | ".join(stages) + " |",
        "|---" * (len(stages) + 1) + "|",
        *(f"| {label} | " + " | ".join(f"{ms[s]:.3f}" for s in stages) + " |" for label, ms in rows),
        "", "Target: `TOTAL process()` <= 5 ms on the 64 x 1024 cloud.", "",
    ]  # fmt: skip
    with open(path, "w", encoding="utf-8") as stream:
        stream.write("\n".join(lines))


def _time_stages(
    points: np.ndarray, *, mount: SensorMount, cfg: PerceptionConfig, repeats: int
) -> dict[str, float]:
    base = sensor_to_base(points, sensor_in_base=mount)
    keep = finite_mask(base)
    keep &= outside_robot_mask(base, cfg=cfg)
    keep &= z_band_mask(base, z_min_m=cfg.z_min_m, z_max_m=cfg.z_max_m)
    keep &= radial_mask(base, max_range_m=cfg.max_range_m)
    xy = base[keep, :2]
    window_m = cfg.scan_surface_window_m
    scan = points_to_scan(xy, n_bins=cfg.n_scan_bins, surface_window_m=window_m)
    hits = scan.winners_xy_m[np.isfinite(scan.ranges_m)]
    stages: dict[str, Callable[[], object]] = {
        "to_base": lambda: sensor_to_base(points, sensor_in_base=mount),
        "finite": lambda: finite_mask(base),
        "box": lambda: outside_robot_mask(base, cfg=cfg),
        "z": lambda: z_band_mask(base, z_min_m=cfg.z_min_m, z_max_m=cfg.z_max_m),
        "radial": lambda: radial_mask(base, max_range_m=cfg.max_range_m),
        "compact": lambda: base[keep, :2],
        "scan": lambda: points_to_scan(xy, n_bins=cfg.n_scan_bins, surface_window_m=window_m),
        "outliers": lambda: statistical_inlier_mask(
            hits, k=cfg.outlier_k, std_mul=cfg.outlier_std_mul
        ),
        "voxel": lambda: voxel_downsample(hits, leaf_m=cfg.voxel_leaf_m),
        "TOTAL process()": lambda: process(points, sensor_in_base=mount, cfg=cfg),
    }  # fmt: skip
    return {name: _median_ms(fn, repeats=repeats) for name, fn in stages.items()}


def _median_ms(fn: Callable[[], object], *, repeats: int) -> float:
    fn()  # warm-up
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return 1e3 * float(np.median(samples))


if __name__ == "__main__":
    main()
