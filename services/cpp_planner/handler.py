"""Request → coverage problem → algorithm → reply: the planner service's pure core.

Maps every failure to one typed reply code (``common.messages.PlanCode``): INVALID_REQUEST,
TOO_LARGE, UNKNOWN_ALGORITHM, NO_COVERABLE_AREA, START_UNREACHABLE, TIMEOUT, PREEMPTED,
PLANNING_FAILED. A request over ``max_cells`` is refused from its PNG header, before anything is
decoded; a plan gets ``cpu_budget_s`` of CPU time and is dropped (PREEMPTED) as soon as a newer
request waits (``services/cpp_planner/budget.py``). The start is snapped to the nearest
admissible cell when it lies in an obstacle or too close to one, and the reply says so.

A coverage planner's plan is smoothed (``smoothing.py``) unless the request says
``smooth=False``; a finishing pass's (wall_lanes) never is. The reply's ``stats`` then carry
``smooth_*``: poses, coverage of the accessible target [%] and θ_T [rad] before smoothing and
after it, and its time.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from common import messages as m
from common.config import option
from common.grid import GridSpec, decode_png
from services.cpp_planner import algorithms
from services.cpp_planner.budget import CpuBudget
from services.cpp_planner.problem import (
    CoverageProblem,
    InvalidRequest,
    NoCoverableArea,
    PlanningError,
    StartUnreachable,
    coverable_target,
)
from services.cpp_planner.reach import ReachConfig, add_wall_reach
from services.cpp_planner.smoothing import SmoothingParams, smooth_plan

log = logging.getLogger("covnav.cpp_planner")

MAX_SIDE_PX = 10_000


@dataclass(frozen=True)
class HandlerConfig:
    min_coverable_m2: float = option(0.05, "a region with less coverable area than this is "
                                     "refused with NO_COVERABLE_AREA [m²]")
    wall_reach: bool = option(True, "add out-and-back excursions toward the walls at the plan's "
                              "turns when the request gives a footprint (the executive's wall_reach)")
    wall_clearance_m: float = option(0.05, "gap the footprint keeps from a wall at the end of an "
                                     "excursion [m]")
    max_cells: int = option(16_000_000, "refuse (TOO_LARGE) a request whose map has more cells, "
                            "before decoding it (16 M: 200 x 200 m at 5 cm)")
    cpu_budget_s: float = option(10.0, "CPU time a plan may take before it is dropped with "
                                 "TIMEOUT (0: no limit) [s]")
    smooth_max_loss_pct: float = option(0.05, "coverage of the accessible target that smoothing "
                                        "may lose, over the whole plan [percentage points]")
    smooth_max_deviation_m: float = option(0.2, "smoothing keeps the path within this of every "
                                           "waypoint it drops, so lanes stay lanes [m]")
    smooth_max_link_m: float = option(1.0, "smoothing splits a link it makes that is longer, "
                                      "evenly (the boustrophedon's max_pose_spacing_m; a "
                                      "request's max_pose_spacing_m, if smaller, wins) [m]")


def handle(req: m.CoveragePlanRequest, cfg: HandlerConfig, *,
           preempt: Callable[[], bool] | None = None) -> m.CoveragePlanReply:
    """Plan for one request within the CPU budget (``preempt``: says a newer request waits);
    never raises."""
    t0 = time.perf_counter()
    try:
        _check_size(req, cfg.max_cells)
        with CpuBudget(cfg.cpu_budget_s, preempt=preempt):
            problem, spec, note = build_problem(req, cfg)
            plan = algorithms.get(req.algorithm)
            poses_px = plan(problem)
            finishing = req.algorithm in algorithms.FINISHING_PASSES
            smoothing: dict[str, float] = {}
            if req.smooth and not finishing:
                t_smooth = time.perf_counter()
                smoothed = smooth_plan(problem, poses_px, smoothing_params(problem, cfg))
                poses_px = smoothed.poses
                smoothing = {**smoothed.stats(), "smooth_time_s": time.perf_counter() - t_smooth}
            if cfg.wall_reach and not finishing and req.footprint_length_m > 0 \
                    and req.footprint_width_m > 0:
                poses_px = add_wall_reach(poses_px, problem.free, _reach_config(req, cfg))
    except PlanningError as exc:
        return m.CoveragePlanReply(stamp=req.stamp, code=m.PlanCode(exc.code), message=str(exc),
                                   poses=np.zeros((0, 3)))
    except Exception as exc:  # a planner bug must not take the service down
        log.exception("planner %s crashed", req.algorithm)
        return m.CoveragePlanReply(stamp=req.stamp, code=m.PlanCode.PLANNING_FAILED,
                                   message=f"{type(exc).__name__}: {exc}", poses=np.zeros((0, 3)))
    x, y = spec.cell_to_world(poses_px[:, 0], poses_px[:, 1])
    poses = np.stack([x, y, poses_px[:, 2]], axis=1).astype(np.float64)
    stats = {"compute_time_s": time.perf_counter() - t0, "n_poses": float(len(poses)),
             **smoothing}
    return m.CoveragePlanReply(stamp=req.stamp, code=m.PlanCode.OK, message=note, poses=poses,
                               stats=stats)


def smoothing_params(problem: CoverageProblem, cfg: HandlerConfig) -> SmoothingParams:
    """The smoothing of a plan for ``problem``, in its pixels."""
    max_link_m = min(cfg.smooth_max_link_m,
                     float(problem.params.get("max_pose_spacing_m", cfg.smooth_max_link_m)))
    return SmoothingParams(max_loss_pct=cfg.smooth_max_loss_pct,
                           max_deviation_px=cfg.smooth_max_deviation_m / problem.resolution_m,
                           max_link_px=max_link_m / problem.resolution_m)


def admissible(req: m.CoveragePlanRequest, cfg: HandlerConfig) -> bool:
    """Whether the planner would take ``req`` on (not refuse it from its header at once)."""
    try:
        _check_size(req, cfg.max_cells)
    except TooLarge:
        return False
    return True


class TooLarge(PlanningError):
    code = "TOO_LARGE"


def _check_size(req: m.CoveragePlanRequest, max_cells: int) -> None:
    """Refuse a map of more than ``max_cells`` cells from its PNG header (width and height are
    bytes 16..24 of every PNG), so that no budget is spent decoding it."""
    for name in ("free_png", "target_png"):
        data = getattr(req, name)
        if len(data) >= 24:
            width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
            if width * height > max_cells:
                raise TooLarge(f"{name} is {width} x {height} px = {width * height:,} cells, more "
                               f"than the planner's {max_cells:,}")


def build_problem(req: m.CoveragePlanRequest, cfg: HandlerConfig):
    """Decode and validate; returns (problem, grid spec, note about start snapping)."""
    free, target = _masks(req)
    spec = GridSpec(req.resolution_m, req.origin_x_m, req.origin_y_m, free.shape[1], free.shape[0])
    if not (0 < req.coverage_radius_m <= req.robot_radius_m):
        raise InvalidRequest("need 0 < coverage_radius_m <= robot_radius_m")
    if not spec.contains(req.start_x_m, req.start_y_m):
        raise StartUnreachable(f"start ({req.start_x_m:.2f}, {req.start_y_m:.2f}) is outside the map")
    start_rc = spec.world_to_index(req.start_x_m, req.start_y_m)
    problem = CoverageProblem(free=free, target=target & free, resolution_m=req.resolution_m,
                              robot_radius_m=req.robot_radius_m,
                              coverage_radius_m=req.coverage_radius_m,
                              start_rc=(float(start_rc[0]), float(start_rc[1])),
                              params=dict(req.params),
                              footprint_length_m=max(req.footprint_length_m, 0.0),
                              footprint_width_m=max(req.footprint_width_m, 0.0))
    # a finishing pass covers what the disc model calls uncoverable (the wall band): it judges
    # its own gain
    coverable = problem.target if req.algorithm in algorithms.FINISHING_PASSES \
        else coverable_target(problem)
    if coverable.sum() * spec.cell_area_m2 < cfg.min_coverable_m2:
        raise NoCoverableArea(f"{coverable.sum() * spec.cell_area_m2:.3f} m² coverable "
                              f"(< {cfg.min_coverable_m2} m²)")
    return _snap_start(problem, spec)


def _masks(req: m.CoveragePlanRequest) -> tuple[np.ndarray, np.ndarray]:
    try:
        free = decode_png(req.free_png) > 127
        target = decode_png(req.target_png) > 127 if req.target_png else free.copy()
    except ValueError as exc:
        raise InvalidRequest(f"masks: {exc}") from exc
    if free.shape != target.shape:
        raise InvalidRequest(f"target {target.shape} and free {free.shape} differ in size")
    if max(free.shape) > MAX_SIDE_PX:
        raise InvalidRequest(f"map {free.shape} exceeds {MAX_SIDE_PX} px per side")
    if not free.any():
        raise NoCoverableArea("the map has no free cell")
    return free, target


def _snap_start(problem: CoverageProblem, spec: GridSpec):
    r, c = int(problem.start_rc[0]), int(problem.start_rc[1])
    admissible = problem.centre_free
    if admissible[r, c]:
        return problem, spec, ""
    cells = np.argwhere(admissible)
    if cells.size == 0:
        raise StartUnreachable("no cell is far enough from obstacles for the robot to stand")
    nearest = cells[np.argmin(((cells - (r, c)) ** 2).sum(axis=1))]
    shift_m = float(np.hypot(*(nearest - (r, c)))) * spec.resolution_m
    snapped = dataclasses.replace(problem, start_rc=(float(nearest[0]), float(nearest[1])))
    return snapped, spec, f"start snapped {shift_m:.2f} m to the nearest admissible cell"


def _reach_config(req: m.CoveragePlanRequest, cfg: HandlerConfig) -> ReachConfig:
    res = req.resolution_m
    return ReachConfig(half_length_px=req.footprint_length_m / 2 / res,
                       half_width_px=req.footprint_width_m / 2 / res,
                       clearance_px=cfg.wall_clearance_m / res,
                       max_reach_px=req.robot_radius_m / res,
                       min_gain_px=0.08 / res)
