"""Coverage problems for the Panther and the plan checks the planner tests share."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.cpp_planner.geometry import start_pixel
from services.cpp_planner.metrics import plan_metrics
from services.cpp_planner.problem import CoverageProblem

RES_M = 0.05
HOUSEEXPO = Path(__file__).resolve().parents[1] / "data" / "houseexpo"
HOUSEEXPO_ID = "1f99717550c31ae321ca2313edceedcc"  # 6.3 m × 4.7 m, 2 rooms


def room(kind: str) -> np.ndarray:
    """6 m × 6 m free square at 0.05 m/px with a 1-px wall border; 'L' and 'pillar' variants."""
    n = int(6 / RES_M) + 2
    free = np.zeros((n, n), bool)
    free[1:-1, 1:-1] = True
    if kind == "L":
        free[1 : n // 2, n // 2 : -1] = False
    elif kind == "pillar":
        c = n // 2
        free[c - 8 : c + 8, c - 8 : c + 8] = False
    return free


def problem(free, *, target=None, start_rc=(100.0, 20.0), **params) -> CoverageProblem:
    """The Panther: robot radius 0.58 m, coverage radius 0.40 m."""
    return CoverageProblem(free=free, target=free if target is None else target,
                           resolution_m=RES_M, robot_radius_m=0.58, coverage_radius_m=0.40,
                           start_rc=start_rc, params=params)


def assert_valid_plan(prob: CoverageProblem, poses: np.ndarray, *, min_coverage_pct: float):
    metrics = plan_metrics(prob, poses, time_s=0.0)
    assert poses.ndim == 2 and poses.shape[1] == 3
    assert metrics.n_poses_outside == 0
    assert metrics.n_links_blocked == 0
    assert np.allclose(poses[0, :2], start_pixel(prob))
    assert metrics.coverage_path_reachable_pct >= min_coverage_pct
    return metrics
