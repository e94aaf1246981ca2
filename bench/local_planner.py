"""Benchmark of one local-planner cycle: ``python -m bench.local_planner``.

Scene: a 6 m × 6 m room (walls as points every ``--spacing`` m, like a voxel-downsampled scan)
with a 0.6 m box in the middle; robot poses drawn with a seeded generator over the free space,
velocities inside the limits, goals 1–3 m ahead within ±0.6 rad (so DWA takes its sampling
branch, the expensive one). Prints the median and 90th-percentile time per cycle in ms for the
DWA at default sampling (``DwaConfig``: v × ω target grid plus the current velocity and
ω = 0, 1.5 s rollouts at 0.1 s), the pure-pursuit planner and the safety check; then the
virtual boundary (the room as the area of interest: 360-ray scan and merge with the cloud) and
the DWA on the merged cloud, which is what one service cycle costs with the boundary on.
``--out FILE`` also writes the table as markdown (docs/results_local_planner_cycle.md).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from common.grid import GridSpec
from services.local_planner.dwa import DwaConfig, dwa_control
from services.local_planner.footprint import pose_clearances_m
from services.local_planner.motion import Command, GoalPose, Reason, RobotState
from services.local_planner.pure_pursuit import PurePursuitConfig, pure_pursuit_control
from services.local_planner.safety import SafetyConfig, limit_command
from services.local_planner.virtual_boundary import VirtualBoundary, merge_with_cloud


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="covnav bench local_planner",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=300, help="timed control cycles per case")
    parser.add_argument("--spacing", type=float, default=0.05, help="cloud point spacing (m)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the randomised cases")
    parser.add_argument("--out", help="also write the figures to this markdown file")
    args = parser.parse_args(argv)
    world = _scene_points(args.spacing)
    cases = _cases(world, cycles=args.cycles, rng=np.random.default_rng(args.seed))
    mean_points = np.mean([len(points) for _, _, points in cases])
    print(
        f"scene: 6 m room + box, {len(world)} points, {mean_points:.0f} within 8 m on average, "
        f"{len(cases)} cycles"
    )
    dwa_cfg, pp_cfg, safety_cfg = DwaConfig(), PurePursuitConfig(), SafetyConfig()
    reasons: dict[str, int] = {}

    def dwa(state: RobotState, goal: GoalPose, points: np.ndarray) -> None:
        reason = dwa_control(state, goal, points, prev_waypoint=None, cfg=dwa_cfg).reason.value
        reasons[reason] = reasons.get(reason, 0) + 1

    grid = f"{dwa_cfg.v_samples}x{dwa_cfg.w_samples}+, {dwa_cfg.sim_time_s} s"
    rows = [_report(f"dwa_control ({grid})", cases, dwa)]
    print(f"  dwa branches: {dict(sorted(reasons.items()))}")
    straight_reasons: dict[str, int] = {}

    def dwa_straight(state: RobotState, goal: GoalPose, points: np.ndarray) -> None:
        """The same goal flagged ``straight`` (a wall lane), its line from 1 m behind the robot."""
        dx, dy = goal.x_m - state.x_m, goal.y_m - state.y_m
        norm = math.hypot(dx, dy)
        prev = (state.x_m - dx / norm, state.y_m - dy / norm)
        reason = dwa_control(state, replace(goal, straight=True), points, prev_waypoint=prev,
                             cfg=dwa_cfg).reason.value
        straight_reasons[reason] = straight_reasons.get(reason, 0) + 1

    rows.append(_report("dwa_control, straight goal", cases, dwa_straight))
    print(f"  straight-goal branches: {dict(sorted(straight_reasons.items()))}")
    rows.append(_report(
        "pure_pursuit_control",
        cases,
        lambda s, g, p: pure_pursuit_control(s, g, p, prev_waypoint=None, cfg=pp_cfg),
    ))
    rows.append(_report(
        "limit_command (safety)",
        cases,
        lambda s, g, p: limit_command(
            Command(s.v_mps, s.w_radps, Reason.TRACKING), p, cfg=safety_cfg
        ),
    ))
    boundary = _room_boundary()

    def merged(s: RobotState, p: np.ndarray) -> np.ndarray:
        return merge_with_cloud(boundary.scan(s.x_m, s.y_m, s.yaw_rad), p)

    rows.append(_report("virtual boundary (scan+merge)", cases, lambda s, g, p: merged(s, p)))
    rows.append(_report(
        "dwa_control + virtual boundary",
        cases,
        lambda s, g, p: dwa_control(s, g, merged(s, p), prev_waypoint=None, cfg=dwa_cfg),
    ))
    if args.out:
        _write(args.out, rows, len(world), len(cases), args)


def _report(
    name: str,
    cases: list[tuple[RobotState, GoalPose, np.ndarray]],
    call: Callable[[RobotState, GoalPose, np.ndarray], object],
) -> tuple[str, float, float, float]:
    times_ms, cpu_ms = [], []
    for state, goal, points in cases:
        start, start_cpu = time.perf_counter(), time.process_time()
        call(state, goal, points)
        times_ms.append((time.perf_counter() - start) * 1e3)
        cpu_ms.append((time.process_time() - start_cpu) * 1e3)
    median, p90 = float(np.median(times_ms)), float(np.percentile(times_ms, 90))
    cpu = float(np.median(cpu_ms))
    print(f"{name:30s} median {median:6.2f} ms   p90 {p90:6.2f} ms   (CPU median {cpu:6.2f} ms)")
    return name, median, p90, cpu


def _room_boundary() -> VirtualBoundary:
    spec = GridSpec(0.05, -0.5, -0.5, 140, 140)
    x, y = spec.cell_to_world(*np.indices((spec.height, spec.width)))
    return VirtualBoundary((x > 0) & (x < 6) & (y > 0) & (y < 6), spec)


def _write(path: str, rows: list[tuple[str, float, float, float]], points: int, cycles: int,
           args: argparse.Namespace) -> None:
    load = os.getloadavg()[0]
    lines = [
        "# Local planner cycle time (issue 6: DWA <= 10 ms at default sampling)",
        "",
        f"Command: `covnav bench local_planner --cycles {args.cycles} --out {path}`; "
        f"scene: 6 m room + box, {points} points, {cycles} cycles; load average {load:.1f} "
        f"when written, on {time.strftime('%Y-%m-%d')}.",
        "",
        "| step | median ms | p90 ms | CPU median ms |",
        "| --- | --- | --- | --- |",
        *(f"| {name} | {median:.2f} | {p90:.2f} | {cpu:.2f} |" for name, median, p90, cpu in rows),
        "",
        "Wall-clock figures move with the machine's load (the shared 2-core machine); the CPU",
        "column is the process's own CPU time per cycle. Target: DWA <= 10 ms per cycle.",
        "",
    ]
    Path(path).write_text("\n".join(lines))
    print(f"wrote {path}")


def _scene_points(spacing_m: float) -> np.ndarray:
    ticks = np.arange(0.0, 6.0 + 1e-9, spacing_m)
    zeros, sixes = np.zeros_like(ticks), np.full_like(ticks, 6.0)
    walls = [(ticks, zeros), (ticks, sixes), (zeros, ticks), (sixes, ticks)]
    side = np.arange(-0.3, 0.3 + 1e-9, spacing_m)
    box = [
        (3 + side, np.full_like(side, 2.7)),
        (3 + side, np.full_like(side, 3.3)),
        (np.full_like(side, 2.7), 3 + side),
        (np.full_like(side, 3.3), 3 + side),
    ]
    return np.concatenate([np.stack(p, axis=1) for p in walls + box]).astype(np.float32)


def _cases(
    world: np.ndarray, *, cycles: int, rng: np.random.Generator
) -> list[tuple[RobotState, GoalPose, np.ndarray]]:
    """Random collision-free robot states with a goal ahead, and the cloud in their base frame."""
    cases: list[tuple[RobotState, GoalPose, np.ndarray]] = []
    while len(cases) < cycles:
        x, y, yaw = rng.uniform(0.6, 5.4), rng.uniform(0.6, 5.4), rng.uniform(-math.pi, math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = world[:, 0] - x, world[:, 1] - y
        points = np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1).astype(np.float32)
        points = points[np.hypot(points[:, 0], points[:, 1]) <= 8.0]
        clearance = pose_clearances_m(
            points, np.zeros((1, 3)), footprint=DwaConfig().footprint, cap_m=1.0
        )[0]
        if clearance < 0.05:
            continue
        state = RobotState(x, y, yaw, rng.uniform(0.0, 0.8), rng.uniform(-0.5, 0.5))
        bearing, distance = yaw + rng.uniform(-0.6, 0.6), rng.uniform(1.0, 3.0)
        goal = GoalPose(x + distance * math.cos(bearing), y + distance * math.sin(bearing), 0.1)
        cases.append((state, goal, points))
    return cases


if __name__ == "__main__":
    main()
