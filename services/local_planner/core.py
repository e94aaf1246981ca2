"""The local planner's core: one control step per pose, on the runner (``common.runner``).

Inputs: the pose (the trigger: its stamps are the core's time, stepped at ``control_hz``), the
obstacle cloud (stale past ``max_input_age_s``), the odometry (the measured velocity), goals (every
one, queued), the mission's area of interest (the virtual boundary) and the navigation service's
paths (every one, queued; none when that service does not run).
Outputs: the velocity command, goal statuses (at once on a change, an ACTIVE heartbeat at
``status_hz``) and the virtual boundary scan for the viewer (``virtual_scan_hz``).
With the pose invalid or the cloud stale, it holds still (a zero command) and says so once.
"""

from __future__ import annotations

import logging
import time

from common import messages as m
from common.runner import Input, Inputs, Out, Ports, Spec
from common.timesanity import Every
from services.local_planner.config import LocalPlannerConfig
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.local_planner.virtual_boundary import AreaBoundary, VirtualBoundaryConfig, VirtualScan

log = logging.getLogger("covnav.local_planner")


def make_core(cfg: LocalPlannerConfig, _ports: Ports) -> LocalPlannerCore:
    return LocalPlannerCore(cfg)


class LocalPlannerCore:
    def __init__(self, cfg: LocalPlannerConfig) -> None:
        self.cfg = cfg
        self.spec = Spec(
            inputs=(Input("pose"), Input("cloud2d", max_age_s=cfg.max_input_age_s),
                    Input("odom", max_age_s=0), Input("goal", queue=64), Input("area"),
                    Input("nav_path", queue=16)),
            trigger="pose", rate_hz=cfg.control_hz,
            outputs=("cmd_vel", "goal_status", "virtual_scan"))
        self.boundary = AreaBoundary(
            VirtualBoundaryConfig(beams=cfg.virtual_beams, max_range_m=cfg.virtual_range_m),
            enabled=cfg.virtual_boundary)
        self.goals = GoalRunner(cfg.planner, forward_only=cfg.planner == "pure_pursuit",
                                collision_margin_m=cfg.collision_margin_m)
        self.beat = Every(1.0 / cfg.status_hz)
        self.vscan_due = Every(1.0 / cfg.virtual_scan_hz)
        self.last_cmd: m.CmdVel | None = None
        self.stale_warned = False
        self.outside_warned = False

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        pose: m.PoseEstimate = inputs.latest("pose")
        state = robot_state(pose, inputs.latest("odom"), self.last_cmd, self.cfg)
        out: list[Out] = []
        for area in inputs.new("area"):
            self._on_area(area, inputs)
        for goal in inputs.new("goal"):
            status = self._offer(goal, now_s, state, inputs)
            if status is not None:
                out.append(("goal_status", status))
        for path in inputs.new("nav_path"):
            self.goals.take_path(path)
        cloud: m.Cloud2D | None = inputs.latest("cloud2d")
        if not pose.valid or cloud is None or not inputs.ok("cloud2d"):
            if self.goals.active and not self.stale_warned:
                log.warning("pose or obstacle cloud stale/invalid: holding still")
                self.stale_warned = True
            return [*out, self._command(m.CmdVel(stamp=now_s))]
        self.stale_warned = False
        started_s = time.perf_counter()
        points, vscan = self.boundary.apply(pose.x_m, pose.y_m, pose.yaw_rad, cloud.points)
        out.extend(self._virtual_scan(vscan, now_s))
        command, status = self.goals.step(now_s, state, points)
        log.debug("t %.2f pose (%.2f %.2f %.2f) vel (%.2f %.2f) cmd (%.2f %.2f) %s %d pts %.1f ms",
                  now_s, state.x_m, state.y_m, state.yaw_rad, state.v_mps, state.w_radps,
                  command.v_mps, command.w_radps, command.reason.value, len(points),
                  (time.perf_counter() - started_s) * 1e3)
        out.append(self._command(m.CmdVel(stamp=now_s, v_mps=command.v_mps,
                                          w_radps=command.w_radps)))
        if status is not None:
            log.info("goal %s %s at (%.2f, %.2f, %.2f): %s", status.goal_id, status.state,
                     state.x_m, state.y_m, state.yaw_rad, status.reason)
            out.append(("goal_status", status))
        elif self.beat.due(now_s):
            heartbeat = self.goals.heartbeat(now_s)
            if heartbeat is not None:
                out.append(("goal_status", heartbeat))
        return out

    def _command(self, cmd: m.CmdVel) -> Out:
        self.last_cmd = cmd
        return ("cmd_vel", cmd)

    def _on_area(self, area: m.AreaOfInterest, inputs: Inputs) -> None:
        was = self.boundary.enabled
        error = self.boundary.update(area)
        if error:
            inputs.reject("area", error)
            return
        if self.boundary.enabled != was:
            log.info("virtual boundary %s (mission %s)", "on" if self.boundary.enabled else "off",
                     self.boundary.mission_id)
        limit = min(area.max_speed_mps, self.cfg.max_speed_mps)
        if limit != self.goals.max_speed_mps:
            log.info("speed limit %.2f m/s (mission %s)", limit, area.mission_id)
            self.goals.set_speed_limit(limit)

    def _offer(self, goal: m.Goal, now_s: float, state: RobotState,
               inputs: Inputs) -> m.GoalStatus | None:
        if not goal.cancel and not self.boundary.admits(goal.x_m, goal.y_m):
            inputs.reject("goal", f"goal {goal.goal_id} outside the area of interest")
            return self.goals.reject(goal, now_s, "goal outside the area of interest (virtual "
                                     "boundary on)", failure=m.GoalFailure.OUTSIDE_AREA)
        return self.goals.offer(goal, now_s, state)

    def _virtual_scan(self, scan: VirtualScan | None, now_s: float) -> list[Out]:
        """The virtual scan at ``virtual_scan_hz``; a warning once per excursion out of the area."""
        if scan is None:
            return []
        if scan.outside and not self.outside_warned:
            log.warning("robot centre outside the area of interest: virtual boundary suspended")
        self.outside_warned = scan.outside
        if not self.vscan_due.due(now_s):
            return []
        step = float(scan.angles_rad[1] - scan.angles_rad[0])
        return [("virtual_scan", m.LaserScan(
            stamp=now_s, ranges=scan.ranges_m, angle_min_rad=float(scan.angles_rad[0]),
            angle_increment_rad=step, range_max_m=self.cfg.virtual_range_m))]


def robot_state(pose: m.PoseEstimate, odom: m.Odometry | None, last: m.CmdVel | None,
                cfg: LocalPlannerConfig) -> RobotState:
    """The pose with the velocity the planner's window starts from (see ``velocity_from_command``)."""
    if cfg.velocity_from_command and last is not None:
        if 0.0 <= pose.stamp - last.stamp <= cfg.command_memory_s:
            return RobotState(pose.x_m, pose.y_m, pose.yaw_rad, last.v_mps, last.w_radps)
    v_mps, w_radps = (odom.v_mps, odom.w_radps) if odom is not None else (0.0, 0.0)
    return RobotState(pose.x_m, pose.y_m, pose.yaw_rad, v_mps, w_radps)
