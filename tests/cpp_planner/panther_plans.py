"""Coverage problems for the Panther and the plan checks the planner tests share."""

from __future__ import annotations

import numpy as np

from services.cpp_planner.geometry import start_pixel
from services.cpp_planner.metrics import plan_metrics
from services.cpp_planner.problem import CoverageProblem

RES_M = 0.05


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
