"""A tiny 20 Hz unicycle world for the local-planner scenario tests (no bus, no pybullet).

The world is a 6 m × 6 m room (walls from (0, 0) to (6, 6)) drawn as dense points, plus optional
boxes. Each step the points are transformed into the robot base frame (what perception would
publish), the planner is called, and the unicycle moves along the exact arc of the command.
``drive_plan`` plays the executive for a whole plan, goal by goal or continuously.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from common import messages as m
from common.grid import FREE_PX, OCCUPIED_PX, GridSpec, OccupancyMap
from common.mapclient import KnownMap
from services.executive.config import ExecutiveConfig
from services.executive.tree import goal_for, with_ahead
from services.executive.turns import ArcRoom
from services.local_planner.dwa import dwa_control
from services.local_planner.footprint import Footprint, pose_clearances_m
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import Command, Reason, RobotState

CONTROL_PERIOD_S = 0.05


def room_points(size_m: float = 6.0, spacing_m: float = 0.05) -> np.ndarray:
    """Points on the four walls of a square room with its corner at the origin."""
    ticks = np.arange(0.0, size_m + 1e-9, spacing_m)
    zeros, fulls = np.zeros_like(ticks), np.full_like(ticks, size_m)
    walls = [(ticks, zeros), (ticks, fulls), (zeros, ticks), (fulls, ticks)]
    return np.concatenate([np.stack(w, axis=1) for w in walls]).astype(np.float32)


def box_points(
    centre_x_m: float, centre_y_m: float, size_x_m: float, size_y_m: float, spacing_m: float = 0.05
) -> np.ndarray:
    """Points on the outline of an axis-aligned box."""
    x0, x1 = centre_x_m - size_x_m / 2, centre_x_m + size_x_m / 2
    y0, y1 = centre_y_m - size_y_m / 2, centre_y_m + size_y_m / 2
    xs = np.linspace(x0, x1, max(2, round(size_x_m / spacing_m) + 1))
    ys = np.linspace(y0, y1, max(2, round(size_y_m / spacing_m) + 1))
    outline = [
        np.stack([xs, np.full_like(xs, y0)], 1),
        np.stack([xs, np.full_like(xs, y1)], 1),
        np.stack([np.full_like(ys, x0), ys], 1),
        np.stack([np.full_like(ys, x1), ys], 1),
    ]
    return np.concatenate(outline).astype(np.float32)


def to_base(world_points: np.ndarray, state: RobotState, *, range_m: float = 8.0) -> np.ndarray:
    """World points → robot base frame, limited to the sensor range."""
    dx = world_points[:, 0] - state.x_m
    dy = world_points[:, 1] - state.y_m
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    base = np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1).astype(np.float32)
    return base[np.hypot(base[:, 0], base[:, 1]) <= range_m]


def move(state: RobotState, command: Command, dt_s: float = CONTROL_PERIOD_S) -> RobotState:
    """Exact unicycle arc for one control period; the base then moves at the command."""
    v, w = command.v_mps, command.w_radps
    if abs(w) < 1e-9:
        dx, dy = v * dt_s, 0.0
    else:
        dx, dy = v / w * math.sin(w * dt_s), v / w * (1.0 - math.cos(w * dt_s))
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    return RobotState(
        state.x_m + c * dx - s * dy,
        state.y_m + s * dx + c * dy,
        math.atan2(math.sin(state.yaw_rad + w * dt_s), math.cos(state.yaw_rad + w * dt_s)),
        v,
        w,
    )


def true_clearance_m(world_points: np.ndarray, state: RobotState, footprint: Footprint) -> float:
    """Box clearance of the real rectangle at ``state`` against the world (negative = touching)."""
    base = to_base(world_points, state, range_m=3.0)
    return float(pose_clearances_m(base, np.zeros((1, 3)), footprint=footprint, cap_m=10.0)[0])


@dataclass
class Run:
    states: list[RobotState] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)
    min_clearance_m: float = math.inf


def simulate(
    planner: Callable[[RobotState, np.ndarray], Command],
    start: RobotState,
    world_points: np.ndarray,
    *,
    steps: int,
    footprint: Footprint,
    stop: Callable[[RobotState, Command], bool],
) -> Run:
    """Step the planner and the unicycle at 20 Hz until ``stop`` or ``steps``; track clearance."""
    dense = world_points
    run = Run(states=[start])
    state = start
    for _ in range(steps):
        command = planner(state, to_base(world_points, state))
        run.commands.append(command)
        if stop(state, command):
            break
        state = move(state, command)
        run.states.append(state)
        run.min_clearance_m = min(run.min_clearance_m, true_clearance_m(dense, state, footprint))
    return run


def drive_dwa(start: RobotState, goal, world: np.ndarray, *, steps: int, cfg,
              prev: tuple[float, float] | None = None):
    """Run the DWA toward ``goal`` until it reports the goal reached and the robot has stopped."""
    def planner(state, points):
        return dwa_control(state, goal, points, prev_waypoint=prev, cfg=cfg)

    def done(state, command):
        finished = command.reason in (Reason.GOAL_REACHED, Reason.YAW_BLOCKED)
        return finished and abs(state.v_mps) < 0.05

    return simulate(planner, start, world, steps=steps, footprint=cfg.footprint, stop=done)


@dataclass
class PlanRun:
    """What ``drive_plan`` saw: the robot's states, the commands, each waypoint's final status
    (by plan index) and the sim time at which the executive heard it."""

    states: list[RobotState] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)
    results: dict[int, m.GoalStatus] = field(default_factory=dict)
    heard_s: dict[int, float] = field(default_factory=dict)
    min_clearance_m: float = math.inf
    time_s: float = 0.0


def drive_plan(
    runner: GoalRunner,
    plan: np.ndarray,
    world_points: np.ndarray,
    *,
    start: RobotState,
    cfg: ExecutiveConfig,
    max_time_s: float = 300.0,
    footprint: Footprint | None = None,
    turning: ArcRoom | None = None,
    sense: Callable[[RobotState, int], np.ndarray] | None = None,
) -> PlanRun:
    """Drive ``plan`` (N, 3) with ``runner`` as the executive would: goals from ``goal_for`` (and
    ``with_ahead`` when ``cfg.execution`` is continuous), statuses read at the executive's
    10 Hz tick; the base follows each command exactly (``move``). ``sense(state, tick)`` gives
    the base-frame obstacles of each cycle (default: ``world_points`` within sensor range)."""
    footprint = footprint or Footprint()
    run = PlanRun(states=[start])
    state, t, index = start, 0.0, 0
    statuses: dict[str, m.GoalStatus] = {}
    goal: m.Goal | None = None
    tick = 0
    while index < len(plan) and t < max_time_s:
        if tick % 2 == 0:  # the executive's tick
            while index < len(plan):
                if goal is None:
                    goal = _plan_goal(plan, index, cfg, t, turning)
                    status = runner.offer(goal, t, state)
                    if status is not None:
                        statuses[status.goal_id] = status
                heard = statuses.get(goal.goal_id)
                if heard is None or heard.state == m.GoalState.ACTIVE.value:
                    break
                run.results[index], run.heard_s[index] = heard, t
                index, goal = index + 1, None
                if cfg.execution != "continuous":
                    break
        obstacles = sense(state, tick) if sense is not None else to_base(world_points, state)
        command, status = runner.step(t, state, obstacles)
        if status is not None:
            statuses[status.goal_id] = status
        run.commands.append(command)
        state = move(state, command)
        run.states.append(state)
        run.min_clearance_m = min(run.min_clearance_m,
                                  true_clearance_m(world_points, state, footprint))
        t += CONTROL_PERIOD_S
        tick += 1
    run.time_s = t
    return run


def _plan_goal(plan: np.ndarray, index: int, cfg: ExecutiveConfig, stamp: float,
               turning: ArcRoom | None = None) -> m.Goal:
    goal = goal_for(plan, index, cfg, stamp=stamp, goal_id=f"w{index}")
    if cfg.execution != "continuous":
        return goal
    return with_ahead(goal, plan, index, cfg, lambda k: f"w{k}", turning=turning)


def room_arc_room(size_m: float = 6.0) -> ArcRoom:
    """Room for arcs in ``room_points``' room, on a 5 cm grid."""
    n = round(size_m / 0.05) + 2  # the walls: a ring of occupied cells just outside the room
    image = np.full((n, n), OCCUPIED_PX, np.uint8)
    image[1:-1, 1:-1] = FREE_PX
    known = KnownMap(OccupancyMap(image, GridSpec(0.05, -0.05, -0.05, n, n)), np.ones((n, n), bool))
    return ArcRoom.of(known, None)
