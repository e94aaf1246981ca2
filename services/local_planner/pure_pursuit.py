"""Forward-only, position-only local planner: regulated pure pursuit toward the goal.

Macenski, Singh, Martín, Ginés, "Regulated Pure Pursuit for Robot Path Tracking", Autonomous
Robots 2023 (Nav2 ``nav2_regulated_pure_pursuit_controller``; its defaults: lookahead = v · 1.5 s
clamped to [0.3, 0.9] m, rotate to heading above 0.785 rad, curvature regulation below a 0.9 m
radius with a 0.25 m/s floor, collision check of the
commanded arc over 1 s). It has the constraints of the thesis' RL planner: the linear velocity is
never negative and the goal yaw is ignored.

The path is the segment from the previous waypoint to the goal (or the straight line from the
robot when there is none); the carrot is on it, one lookahead ahead of the robot's projection.
Everything is computed in the robot base frame; obstacles are float32 (M, 2) base-frame points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.local_planner.escape import EscapeConfig, escape_to_turn
from services.local_planner.footprint import (
    Footprint,
    motion_is_free,
    pose_clearances_m,
    rotation_is_free,
)
from services.local_planner.motion import (
    ON_ARC_MIN_V_MPS,
    Command,
    GoalPose,
    Kinematics,
    Reason,
    RobotState,
    arc_poses,
    limited_command,
    rotation_rate_radps,
    to_base_frame,
    validate_inputs,
)
from services.local_planner.route import RouteConfig, Target, target_speed_mps


@dataclass(frozen=True)
class PurePursuitConfig:
    """Regulated-pure-pursuit parameters; the defaults are the only defaults."""

    kinematics: Kinematics = Kinematics()
    footprint: Footprint = Footprint()
    desired_v_mps: float = 0.8
    lookahead_time_s: float = 1.5
    min_lookahead_m: float = 0.3
    max_lookahead_m: float = 0.9
    rotate_to_heading_above_rad: float = 0.785
    rotate_until_rad: float = 0.15
    rotate_decel_radps2: float = 1.5  # in-place turns brake as if this were the limit (lag)
    rotate_to_heading_w_radps: float = 1.5
    regulated_min_radius_m: float = 0.9
    min_regulated_v_mps: float = 0.25
    approach_decel_mps2: float = 0.8  # approach speed √(v_arrive² + 2·a·(distance − tolerance))
    arrival_speed_mps: float = 0.15  # (instead of RPP's linear scaling over the last 0.6 m)
    pass_through_speed_mps: float = 0.6  # arrival speed of a pass-through goal
    slow_near_obstacle_m: float = 0.3  # clearance below which speed scales down linearly
    collision_horizon_s: float = 1.0
    collision_dt_s: float = 0.05
    collision_margin_m: float = 0.015  # as the DWA's
    collision_tolerance_m: float = 0.005
    rotate_margin_m: float = 0.01  # in-place turns: the only way out for a forward-only base
    # forward arcs only; down to a 0.22 m radius: nose into a corner with 1.6 cm to spare (seen in
    # a mission, 0.59 m and 0.65 m from two walls), nothing wider was free, and every later
    # waypoint failed with no progress
    escape: EscapeConfig = EscapeConfig(
        allow_reversing=False,
        collision_margin_m=0.01,
        curvatures_radpm=(0.0, 0.8, -0.8, 1.6, -1.6, 3.0, -3.0, 4.5, -4.5),
    )


def pure_pursuit_control(
    state: RobotState,
    goal: GoalPose,
    obstacles_base: np.ndarray,
    *,
    prev_waypoint: tuple[float, float] | None,
    cfg: PurePursuitConfig,
) -> Command:
    """One control cycle; the command always has ``v_mps >= 0``. Raises ``InvalidInputError``."""
    points = validate_inputs(state, goal, obstacles_base)
    goal_x, goal_y = to_base_frame(state, goal.x_m, goal.y_m)
    distance_m = math.hypot(goal_x, goal_y)
    if distance_m <= goal.xy_tolerance_m:
        return _forward_only(
            limited_command(state, 0.0, 0.0, reason=Reason.GOAL_REACHED, kin=cfg.kinematics)
        )
    carrot_x, carrot_y = _carrot(state, goal_x, goal_y, prev_waypoint, cfg)
    rotation = _rotate_to_heading(state, carrot_x, carrot_y, points, cfg)
    if rotation is not None:
        return _forward_only(rotation)
    arrive_mps = cfg.pass_through_speed_mps if goal.pass_through else cfg.arrival_speed_mps
    v, w = _regulated_velocity(carrot_x, carrot_y, distance_m - goal.xy_tolerance_m, points, cfg,
                               arrive_mps)
    command = _forward_only(
        limited_command(state, v, w, reason=Reason.TRACKING, kin=cfg.kinematics)
    )
    if not _arc_is_free(command, points, cfg):
        return _forward_only(
            limited_command(state, 0.0, 0.0, reason=Reason.BLOCKED, kin=cfg.kinematics)
        )
    return command


def pure_pursuit_route_control(
    state: RobotState,
    target: Target,
    obstacles_base: np.ndarray,
    *,
    cfg: PurePursuitConfig,
    route_cfg: RouteConfig,
) -> Command:
    """Continuous execution: pursue the route's carrot (``route.Route.target``) at the route's
    regulated speed, turning on the spot first when it lies far off the heading (as above).
    ``GOAL_REACHED`` (stop) when the carrot is the next stop and the robot is on it."""
    carrot = GoalPose(target.x_m, target.y_m, target.tolerance_m)
    points = validate_inputs(state, carrot, obstacles_base)
    carrot_x, carrot_y = to_base_frame(state, target.x_m, target.y_m)
    kin = cfg.kinematics
    if target.at_stop and math.hypot(carrot_x, carrot_y) <= target.tolerance_m:
        return _forward_only(limited_command(state, 0.0, 0.0, reason=Reason.GOAL_REACHED, kin=kin))
    on_arc = not target.at_stop and state.v_mps > ON_ARC_MIN_V_MPS  # as dwa._on_arc
    rotation = _rotate_to_heading(state, carrot_x, carrot_y, points, cfg, on_arc=on_arc)
    if rotation is not None:
        return _forward_only(rotation)
    v, curvature = target_speed_mps(state, target, points, cfg=route_cfg)
    w = v * curvature
    if abs(w) > kin.max_w_radps:
        v, w = v * kin.max_w_radps / abs(w), math.copysign(kin.max_w_radps, w)
    command = _forward_only(limited_command(state, v, w, reason=Reason.TRACKING, kin=kin))
    # the whole arc is checked, beyond the next stop too: a forward-only base that overshoots a
    # stop beside a wall cannot back out of where it cannot turn
    if not _arc_is_free(command, points, cfg):
        return _forward_only(limited_command(state, 0.0, 0.0, reason=Reason.BLOCKED, kin=kin))
    return command


def _forward_only(command: Command) -> Command:
    """Clamp the linear velocity at zero: this planner never reverses."""
    return Command(max(0.0, command.v_mps), command.w_radps, command.reason)


def _carrot(
    state: RobotState,
    goal_x: float,
    goal_y: float,
    prev_waypoint: tuple[float, float] | None,
    cfg: PurePursuitConfig,
) -> tuple[float, float]:
    """Lookahead point on the segment prev → goal, clamped at the goal (base frame)."""
    lookahead_m = min(
        cfg.max_lookahead_m, max(cfg.min_lookahead_m, abs(state.v_mps) * cfg.lookahead_time_s)
    )
    if prev_waypoint is None:
        start_x, start_y = 0.0, 0.0
    else:
        start_x, start_y = to_base_frame(state, float(prev_waypoint[0]), float(prev_waypoint[1]))
    seg_x, seg_y = goal_x - start_x, goal_y - start_y
    length_m = math.hypot(seg_x, seg_y)
    if length_m < 1e-6 or math.hypot(goal_x, goal_y) <= lookahead_m:
        return goal_x, goal_y
    along_m = ((0.0 - start_x) * seg_x + (0.0 - start_y) * seg_y) / length_m
    t = min(1.0, max(0.0, (along_m + lookahead_m) / length_m))
    return start_x + t * seg_x, start_y + t * seg_y


def _rotate_to_heading(
    state: RobotState, carrot_x: float, carrot_y: float, points: np.ndarray, cfg: PurePursuitConfig,
    *, on_arc: bool = False,
) -> Command | None:
    """Spin in place toward the carrot when the heading error is large and the turn is free;
    when the turn is blocked, a forward escape arc that makes room for it, else stop: creeping
    on along the pursuit arc only wedges the rectangle deeper into the corner."""
    bearing_rad = math.atan2(carrot_y, carrot_x)
    turning_in_place = (
        abs(state.v_mps) < 0.05
        and abs(state.w_radps) > 0.2
        and state.w_radps * bearing_rad > 0.0
        and abs(bearing_rad) > cfg.rotate_until_rad
    )
    above_rad = max(cfg.rotate_to_heading_above_rad, math.pi / 2) if on_arc \
        else cfg.rotate_to_heading_above_rad
    if abs(bearing_rad) <= above_rad and not turning_in_place:
        return None
    if not rotation_is_free(
        points, 0.0, bearing_rad, footprint=cfg.footprint, margin_m=cfg.rotate_margin_m
    ):
        escape = escape_to_turn(state, carrot_x, carrot_y, points, cfg=cfg.escape)
        if escape is not None:
            return escape
        return limited_command(state, 0.0, 0.0, reason=Reason.BLOCKED, kin=cfg.kinematics)
    w = rotation_rate_radps(
        bearing_rad, kin=cfg.kinematics, max_w_radps=cfg.rotate_to_heading_w_radps,
        decel_radps2=cfg.rotate_decel_radps2,
    )
    return limited_command(state, 0.0, w, reason=Reason.ROTATE_TO_HEADING, kin=cfg.kinematics)


def _regulated_velocity(
    carrot_x: float, carrot_y: float, distance_m: float, points: np.ndarray, cfg: PurePursuitConfig,
    arrive_mps: float,
) -> tuple[float, float]:
    """Pure-pursuit curvature 2y/L² and the speed regulated by curvature, obstacles and goal
    (slowing to ``arrive_mps`` on the goal's tolerance circle)."""
    curvature = 2.0 * carrot_y / max(carrot_x * carrot_x + carrot_y * carrot_y, 1e-9)
    v = cfg.desired_v_mps
    radius_m = 1.0 / max(abs(curvature), 1e-9)
    if radius_m < cfg.regulated_min_radius_m:
        v = max(cfg.min_regulated_v_mps, v * radius_m / cfg.regulated_min_radius_m)
    clearance_m = float(
        pose_clearances_m(
            points, np.zeros((1, 3)), footprint=cfg.footprint, cap_m=cfg.slow_near_obstacle_m
        )[0]
    )
    if clearance_m < cfg.slow_near_obstacle_m:
        v = max(cfg.min_regulated_v_mps, v * max(clearance_m, 0.0) / cfg.slow_near_obstacle_m)
    to_go_m = max(distance_m, 0.0)
    v = min(v, math.sqrt(arrive_mps**2 + 2.0 * cfg.approach_decel_mps2 * to_go_m))
    w = v * curvature
    max_w = cfg.kinematics.max_w_radps
    if abs(w) > max_w:
        v, w = v * max_w / abs(w), math.copysign(max_w, w)
    return v, w


def _arc_is_free(command: Command, points: np.ndarray, cfg: PurePursuitConfig) -> bool:
    """Collision check of the commanded arc over ``collision_horizon_s`` against the rectangle."""
    steps = max(1, round(cfg.collision_horizon_s / cfg.collision_dt_s))
    times_s = cfg.collision_dt_s * np.arange(0, steps + 1)
    poses = arc_poses(np.asarray(command.v_mps), np.asarray(command.w_radps), times_s)
    clearances = pose_clearances_m(
        points, poses, footprint=cfg.footprint, cap_m=cfg.collision_margin_m + 1.0
    )
    return bool(
        motion_is_free(
            clearances[1:],
            current_clearance_m=float(clearances[0]),
            margin_m=cfg.collision_margin_m,
            tolerance_m=cfg.collision_tolerance_m,
        )
    )
