"""Benchmark of one local-planner cycle: ``python -m services.local_planner.bench``.

Scene: a 6 m × 6 m room (walls as points every ``--spacing`` m, like a voxel-downsampled scan)
with a 0.6 m box in the middle; robot poses drawn with a seeded generator over the free space,
velocities inside the limits, goals 1–3 m ahead within ±0.6 rad (so DWA takes its sampling
branch, the expensive one). Prints the median and 90th-percentile time per cycle in ms for the
DWA at default sampling (``DwaConfig``: v × ω target grid plus the current velocity and
ω = 0, 1.5 s rollouts at 0.1 s), the pure-pursuit planner and the safety check.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np

from services.local_planner.dwa import DwaConfig, dwa_control
from services.local_planner.footprint import pose_clearances_m
from services.local_planner.motion import Command, GoalPose, Reason, RobotState
from services.local_planner.pure_pursuit import PurePursuitConfig, pure_pursuit_control
from services.local_planner.safety import SafetyConfig, limit_command


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=300)
    parser.add_argument("--spacing", type=float, default=0.05, help="cloud point spacing (m)")
    parser.add_argument("--seed", type=int, default=0)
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
    _report(f"dwa_control ({grid})", cases, dwa)
    print(f"  dwa branches: {dict(sorted(reasons.items()))}")
    _report(
        "pure_pursuit_control",
        cases,
        lambda s, g, p: pure_pursuit_control(s, g, p, prev_waypoint=None, cfg=pp_cfg),
    )
    _report(
        "limit_command (safety)",
        cases,
        lambda s, g, p: limit_command(
            Command(s.v_mps, s.w_radps, Reason.TRACKING), p, cfg=safety_cfg
        ),
    )


def _report(
    name: str,
    cases: list[tuple[RobotState, GoalPose, np.ndarray]],
    call: Callable[[RobotState, GoalPose, np.ndarray], object],
) -> None:
    times_ms = []
    for state, goal, points in cases:
        start = time.perf_counter()
        call(state, goal, points)
        times_ms.append((time.perf_counter() - start) * 1e3)
    print(
        f"{name:30s} median {np.median(times_ms):6.2f} ms   "
        f"p90 {np.percentile(times_ms, 90):6.2f} ms"
    )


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
