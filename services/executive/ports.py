"""The behaviour tree's ports (``tree.Ports``) on the executive core's side.

What the tree reads is refreshed from each step's ``Inputs`` (the time, the newest pose, every goal
status since the last step); what it sends (goals, plans, the area of interest) is queued and
becomes the step's outputs; its planner requests go through the runner's ``Ports`` on a worker
thread (a future the tree polls). The tests of the tree use fakes with the same methods.
"""

from __future__ import annotations

import math
from concurrent.futures import Future
from dataclasses import replace

import numpy as np

from common import messages as m
from common.grid import decode_png, encode_png
from common.mapclient import KnownMap
from common.robot import PANTHER
from common.runner import Inputs, Out, Ports, RequestError
from services.executive.config import ExecutiveConfig


class TreePorts:
    def __init__(self, cfg: ExecutiveConfig, known: KnownMap, requests: Ports) -> None:
        self.cfg, self.known, self.requests = cfg, known, requests
        self.now_s = 0.0  # the newest clock stamp the core has seen
        self.pose: m.PoseEstimate | None = None
        self.latest_status: dict[str, m.GoalStatus] = {}
        self.reverses = False  # of the planner that answered last (none yet: assume not)
        self.free_png = encode_png(known.occupancy.free)
        self.area: m.AreaOfInterest | None = None
        self.mission: m.MissionCommand | None = None
        self.outbox: list[Out] = []

    def refresh(self, now_s: float, inputs: Inputs) -> None:
        """The step's time and pose, and the goal statuses new since the last step into the
        per-goal table (every step, so that none is lost while the mission is paused)."""
        self.now_s = now_s
        self.pose = inputs.latest("pose")
        for status in inputs.new("goal_status"):
            self.latest_status[status.goal_id] = status
            self.reverses = status.reverses

    def emit(self, name: str, msg: m.Message) -> None:
        self.outbox.append((name, msg))

    def take_outputs(self) -> list[Out]:
        """What was sent since the last step, in order (a query's too: a pause's cancel goal)."""
        out, self.outbox = self.outbox, []
        return out

    def set_area(self, mission_id: str, region: np.ndarray | None, *,
                 max_speed_mps: float = 0.0) -> None:
        """The mission's area (None: the map's) and speed limit (0: the map's; never above it).
        With the virtual boundary on, the planner's free space is the free space inside the
        area, as the local planner will enforce it."""
        area = self.known.region if region is None else region
        free = self.known.occupancy.free
        self.free_png = encode_png(free & area if self.cfg.virtual_boundary else free)
        spec = self.known.spec
        self.area = m.AreaOfInterest(
            stamp=self.now(), mission_id=mission_id, region_png=encode_png(area),
            resolution_m=spec.resolution_m, origin_x_m=spec.origin_x_m, origin_y_m=spec.origin_y_m,
            virtual_boundary=self.cfg.virtual_boundary,
            max_speed_mps=min(max_speed_mps or math.inf, self.known.max_speed_mps))
        self.publish_area()

    def publish_area(self) -> None:
        if self.area is not None:
            self.emit("area", replace(self.area, stamp=self.now()))

    def now(self) -> float:
        return self.now_s

    def known_map(self) -> KnownMap | None:
        return self.known

    def robot_pose(self) -> m.PoseEstimate | None:
        """The newest valid pose, however old (where a plan starts)."""
        pose = self.pose
        return pose if pose is not None and pose.valid else None

    def request_plan(self, section: np.ndarray, start: m.PoseEstimate,
                     robot_radius_m: float | None = None, algorithm: str | None = None) -> Future:
        return self.requests.submit(self._plan, section, start, robot_radius_m, algorithm)

    def planner_reverses(self) -> bool:
        return self.reverses

    def send_goal(self, goal: m.Goal) -> None:
        self.emit("goal", goal)

    def goal_status(self, goal_id: str) -> m.GoalStatus | None:
        return self.latest_status.get(goal_id)

    def publish_plan(self, poses: np.ndarray, label: str) -> None:
        self.emit("plan", m.Path(stamp=self.now(), poses=poses, label=label))

    def _plan(self, section: np.ndarray, start: m.PoseEstimate, robot_radius_m: float | None,
              algorithm: str | None) -> m.CoveragePlanReply:
        """On a worker thread: the tracker's uncovered cells of ``section``, then a plan for them."""
        status = self.requests.request("coverage_cmd", m.CoverageCommand(
            stamp=self.now(), action=m.CoverageAction.UNCOVERED, region_png=encode_png(section)),
            timeout_s=5.0)
        assert isinstance(status, m.CoverageStatus)
        if status.code != m.CoverageCode.OK:
            raise RequestError(f"coverage tracker: {status.code} {status.message}")
        target = decode_png(status.covered_png) > 127
        mission = self.mission
        assert mission is not None
        spec = self.known.spec
        # a finishing pass takes its own defaults and always needs the footprint
        footprint = self.cfg.wall_reach or algorithm is not None
        req = m.CoveragePlanRequest(
            stamp=self.now(), free_png=self.free_png, target_png=encode_png(target),
            resolution_m=spec.resolution_m, origin_x_m=spec.origin_x_m, origin_y_m=spec.origin_y_m,
            robot_radius_m=robot_radius_m or PANTHER.robot_radius_m,
            coverage_radius_m=PANTHER.coverage_radius_m,
            footprint_length_m=PANTHER.length_m if footprint else 0.0,
            footprint_width_m=PANTHER.width_m if footprint else 0.0,
            start_x_m=start.x_m, start_y_m=start.y_m, start_yaw_rad=start.yaw_rad,
            algorithm=algorithm or mission.algorithm,
            params={} if algorithm else dict(mission.params), smooth=self.cfg.smooth_plans)
        reply = self.requests.request("coverage_plan", req, timeout_s=self.cfg.plan_timeout_s)
        assert isinstance(reply, m.CoveragePlanReply)
        return reply
