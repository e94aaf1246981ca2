"""The navigation core: a live costmap, and paths round what the map lacks, for the local planner.

As move_base / Nav2's planner server, after them in what it does, not in its code: one costmap
(``costmap.Costmap``: the a-priori map, the obstacle cloud marked at the pose and cleared by ray
tracing, inflated for the rectangle) lives in this service, beside the global planner
(``global_planner.plan``) that reads it; the local planner keeps its own robot-frame view of the
live cloud for control and collision checks.

Inputs: the obstacle cloud (the trigger, stepped at ``update_hz``: each step marks it at the
newest pose), the pose, the executive's goals and the local planner's goal statuses (which goal
is being driven to; in continuous execution, which waypoint of the window the planner is on).
Outputs: ``nav_path`` for the goal being driven to, and the costmap (``costmap_hz``) for viewers.

What is planned, and when (the map is the coverage planner's: only what the map lacks counts):

- A goal whose position has an unmapped obstacle cell within ``goal_clearance_m`` gets BLOCKED
  at once (the local planner ends it IN_OBSTACLE, the executive moves on).
- A goal whose straight line from the robot is drivable, or blocked on the a-priori map alone
  (a link the coverage planner laid along a wall), gets no path: the local planner drives at it
  as it does without this service. Wall lanes and reverse excursions are never planned.
- A goal whose straight line only the unmapped obstacles block gets a planned path (OK), or
  UNREACHABLE when they cut every path that the a-priori map alone would allow.
- While a goal is driven to, the goal and the rest of its path (the straight line, or the
  planned one) are checked every ``replan_min_s``: a goal that a face seen since covers gets
  BLOCKED; a path that unmapped obstacles now block is planned again, and the new path goes out
  under a higher ``revision``.

Hits within ``wall_margin_m`` of a mapped wall do not mark (they only clear): they are the wall
itself seen through the localisation error, and marking them would block lanes along walls.
The map is asked for through ``ports`` at the first step, and again every ``map_retry_s`` until
it answers; until then nothing is published. Map frame, metres, sim seconds.
"""

from __future__ import annotations

import logging
import math
from concurrent.futures import Future
from dataclasses import dataclass

import cv2
import numpy as np

from common import messages as m
from common.mapclient import decode_map
from common.runner import Input, Inputs, Out, Ports, Spec
from common.timesanity import Every
from services.navigation.config import NavigationConfig
from services.navigation.costmap import Costmap, base_to_map
from services.navigation.global_planner import first_blocked_segment, plan

log = logging.getLogger("covnav.navigation")

TERMINAL = {s.value for s in m.GoalState} - {m.GoalState.ACTIVE.value}
FINISHED_MEMORY = 256


@dataclass
class Tracked:
    """The goal being driven to: where it is and the path the robot is on (straight or planned)."""

    goal_id: str
    x_m: float
    y_m: float
    path_xy_m: np.ndarray | None = None  # None: not decided yet
    revision: int = 0  # of the last NavPath sent for it
    planned_s: float = -math.inf
    ended: bool = False  # BLOCKED / UNREACHABLE sent: nothing more to say


def make_core(cfg: NavigationConfig, ports: Ports) -> NavigationCore:
    return NavigationCore(cfg, ports)


class NavigationCore:
    def __init__(self, cfg: NavigationConfig, ports: Ports) -> None:
        self.cfg = cfg
        self.ports = ports
        self.spec = Spec(
            inputs=(Input("cloud2d", max_age_s=cfg.max_input_age_s),
                    Input("pose", max_age_s=cfg.max_input_age_s),
                    Input("goal", queue=64), Input("goal_status", queue=64)),
            trigger="cloud2d", rate_hz=cfg.update_hz, outputs=("nav_path", "costmap"))
        self.costmap: Costmap | None = None
        self.static: Costmap | None = None  # the a-priori map alone, never updated
        self.near_wall: np.ndarray | None = None  # bool (H, W): within wall_margin_m of a wall
        self.map_request: Future | None = None
        self.map_retry = Every(cfg.map_retry_s)
        self.publish_due = Every(1.0 / cfg.costmap_hz)
        self.active: Tracked | None = None
        self.window: list[str] = []  # the latest goal's id and its ahead ids, in order
        self.window_at = 0  # index in the window of the waypoint the planner is at
        self.where: dict[str, tuple[float, float]] = {}  # waypoint id -> position
        self.finished: dict[str, None] = {}  # ids that ended (insertion-ordered, bounded)

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        for goal in inputs.new("goal"):
            self._on_goal(goal)
        for status in inputs.new("goal_status"):
            self._on_status(status)
        if self.costmap is None and not self._load_map(now_s):
            return []
        assert self.costmap is not None
        out: list[Out] = []
        pose: m.PoseEstimate | None = inputs.latest("pose")
        cloud: m.Cloud2D | None = inputs.latest("cloud2d")
        if pose is not None and cloud is not None and inputs.ok("pose") and inputs.ok("cloud2d"):
            self._mark(cloud, pose, now_s)
            path = self._navigate(now_s, (pose.x_m, pose.y_m))
            if path is not None:
                out.append(("nav_path", path))
        if self.publish_due.due(now_s):
            spec = self.costmap.spec
            out.append(("costmap", m.CostGrid(stamp=now_s, costs_png=self.costmap.costs_png(),
                                              resolution_m=spec.resolution_m,
                                              origin_x_m=spec.origin_x_m,
                                              origin_y_m=spec.origin_y_m)))
        return out

    def on_time_restart(self) -> None:
        """Sim time started again: the marks and the goals belong to the old run."""
        if self.costmap is not None:
            self.costmap.clear_obstacles()
        self.active, self.window, self.window_at = None, [], 0
        self.where.clear()
        self.finished.clear()
        self.map_retry.restart()
        self.publish_due.restart()

    # --- goals ---------------------------------------------------------------------------------

    def _on_goal(self, goal: m.Goal) -> None:
        if goal.cancel:
            if self.active is not None and goal.goal_id in (self.active.goal_id, *self.window):
                self.active = None
            return
        if goal.goal_id in self.finished:
            return
        self.where[goal.goal_id] = (goal.x_m, goal.y_m)
        for ahead in goal.ahead:
            self.where[ahead.goal_id] = (ahead.x_m, ahead.y_m)
        while len(self.where) > FINISHED_MEMORY:
            self.where.pop(next(iter(self.where)))
        self.window = [goal.goal_id, *(a.goal_id for a in goal.ahead)]
        self.window_at = 0
        if self.active is not None and self.active.goal_id == goal.goal_id:
            return  # re-sent (with a longer window, in continuous execution)
        plannable = not (goal.reverse or goal.straight)  # wall lanes: tracked as lines, as sent
        self.active = Tracked(goal.goal_id, goal.x_m, goal.y_m) if plannable else None

    def _on_status(self, status: m.GoalStatus) -> None:
        at = self.window.index(status.goal_id) if status.goal_id in self.window else -1
        if status.state in TERMINAL:
            self.finished[status.goal_id] = None
            while len(self.finished) > FINISHED_MEMORY:
                self.finished.pop(next(iter(self.finished)))
            if self.active is not None and self.active.goal_id == status.goal_id:
                self.active = None
            self.window_at = max(self.window_at, at)
            return
        # continuous execution: the planner moved on to a later waypoint of the window
        if at > self.window_at and status.goal_id not in self.finished \
                and status.goal_id in self.where:
            self.window_at = at
            self.active = Tracked(status.goal_id, *self.where[status.goal_id])

    # --- costmap -------------------------------------------------------------------------------

    def _load_map(self, now_s: float) -> bool:
        """Whether the costmap exists (built here from the map's reply once it has come)."""
        if self.map_request is None:
            if self.map_retry.due(now_s):
                self.map_request = self.ports.submit(self.ports.request, "map",
                                                     m.MapRequest(stamp=now_s))
            return False
        if not self.map_request.done():
            return False
        request, self.map_request = self.map_request, None
        try:
            known = decode_map(request.result())
        except Exception as exc:  # RequestError, a reply that does not decode: asked again
            log.warning("no usable map yet (%s); asking again", exc)
            return False
        self.costmap = Costmap(known.occupancy)
        self.static = Costmap(known.occupancy)
        reach = max(1, math.ceil(self.cfg.wall_margin_m / known.spec.resolution_m))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach + 1, 2 * reach + 1))
        self.near_wall = cv2.dilate(known.occupancy.occupied.astype(np.uint8), kernel) > 0
        log.info("costmap of map %s: %dx%d cells at %.3f m", known.occupancy.name,
                 known.spec.width, known.spec.height, known.spec.resolution_m)
        return True

    def _mark(self, cloud: m.Cloud2D, pose: m.PoseEstimate, now_s: float) -> None:
        assert self.costmap is not None and self.near_wall is not None
        points = base_to_map(cloud.points, pose.x_m, pose.y_m, pose.yaw_rad)
        spec = self.costmap.spec
        rows, cols = spec.world_to_cell(points[:, 0], points[:, 1])
        rows, cols = np.floor(rows + 0.5).astype(np.intp), np.floor(cols + 0.5).astype(np.intp)
        inside = (rows >= 0) & (rows < spec.height) & (cols >= 0) & (cols < spec.width)
        wall = np.zeros(len(points), bool)
        wall[inside] = self.near_wall[rows[inside], cols[inside]]
        self.costmap.update(points[~wall], (pose.x_m, pose.y_m), now_s,
                            clear_endpoints_in_map=points[wall])

    # --- paths ---------------------------------------------------------------------------------

    def _navigate(self, now_s: float, robot_xy: tuple[float, float]) -> m.NavPath | None:
        """What to tell the local planner about the active goal this step, if anything."""
        goal = self.active
        if goal is None or goal.ended:
            return None
        if goal.path_xy_m is not None:
            if now_s - goal.planned_s < self.cfg.replan_min_s:
                return None
            goal.planned_s = now_s
            in_obstacle = self._in_unmapped_obstacle((goal.x_m, goal.y_m))  # a face seen late
            if not in_obstacle and not self._blocked_by_unmapped(
                    _remaining(goal.path_xy_m, robot_xy)):
                return None
        return self._plan(goal, now_s, robot_xy)

    def _plan(self, goal: Tracked, now_s: float, robot_xy: tuple[float, float]) -> m.NavPath | None:
        assert self.costmap is not None and self.static is not None
        first = goal.path_xy_m is None
        goal.planned_s = now_s
        target = (goal.x_m, goal.y_m)
        if self._in_unmapped_obstacle(target):
            goal.ended = True
            return self._send(goal, now_s, m.PlanStatus.BLOCKED,
                              detail="an obstacle the map lacks covers the goal")
        straight = np.array([robot_xy, target], dtype=float)
        if not self._blocked_by_unmapped(straight):
            goal.path_xy_m = straight
            # nothing to say the first time; after a detour, the straight line is the new path
            return None if first else self._send(goal, now_s, m.PlanStatus.OK, straight)
        result = plan(self.costmap, robot_xy, target)
        if result.status is m.PlanStatus.OK:
            goal.path_xy_m = result.path_xy_m
            log.info("goal %s: path round an unmapped obstacle, %d vertices, %.2f m (%s)",
                     goal.goal_id, len(result.path_xy_m), result.length_m,
                     self._nearest_mark(robot_xy))
            return self._send(goal, now_s, m.PlanStatus.OK, result.path_xy_m)
        if result.status is m.PlanStatus.UNREACHABLE and \
                plan(self.static, robot_xy, target).status is m.PlanStatus.OK:
            goal.ended = True
            return self._send(goal, now_s, m.PlanStatus.UNREACHABLE, detail=result.detail)
        # the a-priori map or the robot's own cell is the trouble: the local planner copes
        log.debug("goal %s: no plan (%s: %s)", goal.goal_id, result.status, result.detail)
        goal.path_xy_m = straight
        return None

    def _send(self, goal: Tracked, now_s: float, status: m.PlanStatus,
              path_xy_m: np.ndarray | None = None, *, detail: str = "") -> m.NavPath:
        goal.revision += 1
        if status is not m.PlanStatus.OK:
            log.info("goal %s: %s (%s)", goal.goal_id, status.value, detail)
        return m.NavPath(stamp=now_s, goal_id=goal.goal_id, status=status,
                         path_xy_m=np.zeros((0, 2)) if path_xy_m is None else path_xy_m,
                         revision=goal.revision, detail=detail)

    def _blocked_by_unmapped(self, path_xy_m: np.ndarray) -> bool:
        """Blocked on the live costmap, though drivable on the a-priori map alone."""
        assert self.costmap is not None and self.static is not None
        return first_blocked_segment(path_xy_m, self.costmap) is not None and \
            first_blocked_segment(path_xy_m, self.static) is None

    def _nearest_mark(self, xy_m: tuple[float, float]) -> str:
        """For people: how many unmapped cells are marked, and the one nearest ``xy_m``."""
        assert self.costmap is not None and self.near_wall is not None
        rows, cols = np.nonzero(self.costmap.obstacles() & ~self.near_wall)
        if rows.size == 0:
            return "no unmapped mark"
        xs, ys = self.costmap.spec.cell_to_world(rows, cols)
        k = int(np.argmin(np.hypot(xs - xy_m[0], ys - xy_m[1])))
        return f"{rows.size} unmapped cells marked, the nearest at ({xs[k]:.2f}, {ys[k]:.2f})"

    def _in_unmapped_obstacle(self, xy_m: tuple[float, float]) -> bool:
        """Whether a marked cell away from the mapped walls lies within goal_clearance_m."""
        assert self.costmap is not None and self.near_wall is not None
        spec = self.costmap.spec
        if not spec.contains(*xy_m):
            return False
        row, col = spec.world_to_index(*xy_m)
        reach = math.ceil(self.cfg.goal_clearance_m / spec.resolution_m)
        r0, c0 = max(0, row - reach), max(0, col - reach)
        r1, c1 = min(spec.height, row + reach + 1), min(spec.width, col + reach + 1)
        marks = self.costmap.obstacles()[r0:r1, c0:c1] & ~self.near_wall[r0:r1, c0:c1]
        rr, cc = np.nonzero(marks)
        if rr.size == 0:
            return False
        d_m = np.hypot(rr + r0 - row, cc + c0 - col) * spec.resolution_m
        return bool(d_m.min() <= self.cfg.goal_clearance_m)


def _remaining(path_xy_m: np.ndarray, robot_xy: tuple[float, float]) -> np.ndarray:
    """The path from the robot on: the robot's projection onto the segment it is nearest, then
    the vertices after it (the stretch the robot strays over, avoiding, is the local planner's:
    only what now blocks the path itself makes a replan)."""
    a, b = path_xy_m[:-1], path_xy_m[1:]
    d = b - a
    p = np.asarray(robot_xy, dtype=float)
    t = np.clip(((p - a) * d).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12), 0.0, 1.0)
    foot = a + t[:, None] * d
    nearest = int(np.argmin(np.hypot(*(foot - p).T)))
    return np.vstack([foot[nearest], path_xy_m[nearest + 1:]])
