"""``covnav bench tracker``: cost of one tracker update (footprint swept from the previous pose).

Poses follow a boustrophedon-like drive at 50 Hz over indoor_square-sized grids at 0.05 m/px and
an outdoor-sized grid (34 × 55 m); prints the median and p95 per update and writes
docs/results_tracker.md. Target (issue 6): ≤ 1 ms per pose.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from common.grid import GridSpec
from common.robot import PANTHER
from services.coverage_tracker.tracker import CoverageTrack

GRIDS = {"indoor_square 7x7 m": (7.0, 7.0), "outdoor_open 34x55 m": (34.0, 55.0)}


def drive(width_m: float, height_m: float, n: int, speed_mps: float, rate_hz: float) -> np.ndarray:
    """(n, 3) poses of a zig-zag at ``speed_mps`` sampled at ``rate_hz``, turning at lane ends."""
    step = speed_mps / rate_hz
    poses, x, y, yaw = [], 1.0, 1.0, 0.0
    for _ in range(n):
        poses.append((x, y, yaw))
        x += step * math.cos(yaw)
        if not 1.0 <= x <= width_m - 1.0:
            x = min(max(x, 1.0), width_m - 1.0)
            y = 1.0 + (y + 0.6 - 1.0) % (height_m - 2.0)
            yaw = math.pi - yaw
    return np.array(poses)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="covnav bench tracker", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--poses", type=int, default=3000, help="poses per grid")
    parser.add_argument("--results", default="docs/results_tracker.md", help="markdown output ('' = none)")
    args = parser.parse_args(argv)
    rows = []
    for name, (w, h) in GRIDS.items():
        spec = GridSpec(0.05, 0.0, 0.0, int(w / 0.05), int(h / 0.05))
        track = CoverageTrack(spec, PANTHER)
        times = []
        for x, y, yaw in drive(w, h, args.poses, 1.0, 50.0):
            t0 = time.perf_counter()
            track.add_pose(float(x), float(y), float(yaw))
            times.append(time.perf_counter() - t0)
        ms = np.array(times) * 1e3
        rows.append((name, spec.width, spec.height, float(np.median(ms)), float(np.percentile(ms, 95))))
    lines = ["| grid | size px | median ms/pose | p95 ms/pose | target |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {n} | {w}×{h} | {med:.3f} | {p95:.3f} | ≤ 1 ms ({1.0 / med:.0f}× margin) |"
              for n, w, h, med, p95 in rows]
    table = "\n".join(lines)
    print(table)
    if args.results:
        Path(args.results).parent.mkdir(parents=True, exist_ok=True)
        Path(args.results).write_text(
            "# Coverage tracker update cost\n\n"
            f"`covnav bench tracker --poses {args.poses}` (1 m/s at 50 Hz, Panther footprint, "
            "0.05 m/px; shared 2-core machine, medians):\n\n" + table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
