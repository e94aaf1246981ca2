"""local_planner: drives to one waypoint goal at a time (or through the goal and the waypoints
streamed ahead of it: continuous execution), avoiding what the map does not show.

Reads:  covnav/<robot>/localizer/pose (PoseEstimate), covnav/<robot>/perception/cloud2d (Cloud2D),
        covnav/<robot>/sim/odom (Odometry: measured velocity), covnav/<robot>/local_planner/goal,
        covnav/<robot>/executive/area (AreaOfInterest: the virtual boundary)
Writes: covnav/<robot>/cmd_vel (CmdVel, 20 Hz sim), covnav/<robot>/local_planner/status,
        covnav/<robot>/local_planner/virtual_scan (LaserScan, for the viewer)
Paced by the pose stream (``Every``: a pose stamped back in time re-anchors the pacing, and the
Node drops poses stamped ahead of the sim clock); stops (zero command) when the pose or the
cloud is stale or invalid.
With the virtual boundary on, the area's edge is avoided like a wall and goals outside the area
are refused (ABORTED); see ``virtual_boundary``.
"""

from __future__ import annotations

import logging
import sys
import time

from common import messages as m
from common.bus import Fifo, Latest, Node
from common.service import run
from common.timesanity import Every
from services.local_planner.config import LocalPlannerConfig
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.local_planner.virtual_boundary import AreaBoundary, VirtualBoundaryConfig, VirtualScan

log = logging.getLogger("covnav.local_planner")


def make_loop(node: Node, cfg: LocalPlannerConfig):
    poses = node.subscribe("pose", Latest[m.PoseEstimate]())
    cloud = node.subscribe("cloud2d", Latest[m.Cloud2D]())
    odom = node.subscribe("odom", Latest[m.Odometry]())
    goals = node.subscribe("goal", Fifo[m.Goal](64))
    areas = node.subscribe("area", Latest[m.AreaOfInterest]())
    cmd_pub, status_pub = node.publisher("cmd_vel"), node.publisher("goal_status")
    vscan_pub = node.publisher("virtual_scan")
    boundary = AreaBoundary(
        VirtualBoundaryConfig(beams=cfg.virtual_beams, max_range_m=cfg.virtual_range_m),
        enabled=cfg.virtual_boundary,
    )
    runner = GoalRunner(cfg.planner, forward_only=cfg.planner == "pure_pursuit",
                        collision_margin_m=cfg.collision_margin_m)
    control, beat = Every(1.0 / cfg.control_hz), Every(1.0 / cfg.status_hz)
    clock = {"vscan": Every(1.0 / cfg.virtual_scan_hz), "stale_warned": False,
             "outside_warned": False}
    last_cmd: dict[str, m.CmdVel | None] = {"cmd": None}

    def step(timeout_s: float) -> bool:
        pose = poses.take_new(timeout_s)
        if pose is None or not control.due(pose.stamp):
            return False
        state = _robot_state(pose, odom.peek(), last_cmd["cmd"], cfg)
        area = areas.take_new()
        if area is not None:
            was = boundary.enabled
            error = boundary.update(area)
            if error:
                node.drops.reject("area", error)
            elif boundary.enabled != was:
                log.info("virtual boundary %s (mission %s)", "on" if boundary.enabled else "off",
                         boundary.mission_id)
        for goal in goals.drain():
            status: m.GoalStatus | None
            if not goal.cancel and not boundary.admits(goal.x_m, goal.y_m):
                status = runner.reject(goal, pose.stamp, "goal outside the area of interest "
                                       "(virtual boundary on)", failure=m.GoalFailure.OUTSIDE_AREA)
                node.drops.reject("goal", f"goal {goal.goal_id} outside the area of interest")
            else:
                status = runner.offer(goal, pose.stamp, state)
            if status is not None:
                status_pub.put(status)
        obstacles = cloud.peek()
        if (
            not pose.valid
            or obstacles is None
            or not obstacles.valid
            or pose.stamp - obstacles.stamp > cfg.max_input_age_s
        ):
            if runner.active and not clock["stale_warned"]:
                log.warning("pose or obstacle cloud stale/invalid: holding still")
                clock["stale_warned"] = True
            hold = m.CmdVel(stamp=pose.stamp)
            last_cmd["cmd"] = hold
            cmd_pub.put(hold)
            return True
        clock["stale_warned"] = False
        started_s = time.perf_counter()
        points, vscan = boundary.apply(pose.x_m, pose.y_m, pose.yaw_rad, obstacles.points)
        _note_virtual_scan(vscan, pose.stamp, clock, vscan_pub, cfg)
        command, status = runner.step(pose.stamp, state, points)
        log.debug(
            "t %.2f pose (%.2f %.2f %.2f) vel (%.2f %.2f) cmd (%.2f %.2f) %s %d pts %.1f ms",
            pose.stamp, state.x_m, state.y_m, state.yaw_rad, state.v_mps, state.w_radps,
            command.v_mps, command.w_radps, command.reason.value, len(points),
            (time.perf_counter() - started_s) * 1e3,
        )
        sent = m.CmdVel(stamp=pose.stamp, v_mps=command.v_mps, w_radps=command.w_radps)
        last_cmd["cmd"] = sent
        cmd_pub.put(sent)
        if status is not None:
            log.info("goal %s %s at (%.2f, %.2f, %.2f): %s", status.goal_id, status.state,
                     state.x_m, state.y_m, state.yaw_rad, status.reason)
            status_pub.put(status)
        elif beat.due(pose.stamp):
            heartbeat = runner.heartbeat(pose.stamp)
            if heartbeat is not None:
                status_pub.put(heartbeat)
        return True

    return step


def _note_virtual_scan(scan: VirtualScan | None, stamp_s: float, clock: dict, pub,
                       cfg: LocalPlannerConfig) -> None:
    """Publish the virtual scan at ``virtual_scan_hz``; warn once per excursion out of the area."""
    if scan is None:
        return
    if scan.outside and not clock["outside_warned"]:
        log.warning("robot centre outside the area of interest: virtual boundary suspended")
    clock["outside_warned"] = scan.outside
    if not clock["vscan"].due(stamp_s):
        return
    step = float(scan.angles_rad[1] - scan.angles_rad[0])
    pub.put(m.LaserScan(stamp=stamp_s, ranges=scan.ranges_m, angle_min_rad=float(scan.angles_rad[0]),
                        angle_increment_rad=step, range_max_m=cfg.virtual_range_m))


def _robot_state(
    pose: m.PoseEstimate, odom: m.Odometry | None, last: m.CmdVel | None, cfg: LocalPlannerConfig
) -> RobotState:
    """The pose with the velocity the planner's window starts from (see ``velocity_from_command``)."""
    if cfg.velocity_from_command and last is not None:
        if 0.0 <= pose.stamp - last.stamp <= cfg.command_memory_s:
            return RobotState(pose.x_m, pose.y_m, pose.yaw_rad, last.v_mps, last.w_radps)
    v_mps, w_radps = (odom.v_mps, odom.w_radps) if odom is not None else (0.0, 0.0)
    return RobotState(pose.x_m, pose.y_m, pose.yaw_rad, v_mps, w_radps)


def main(argv: list[str] | None = None) -> int:
    return run("local_planner", LocalPlannerConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
