"""Dynamic Window Approach for a skid-steer base, with the special cases that coverage needs.

Fox, Burgard, Thrun, "The Dynamic Window Approach to Collision Avoidance", IEEE RAM 1997; the
critic set follows Nav2 DWB (GoalDist, GoalAlign, PathAlign, BaseObstacle/ObstacleFootprint,
PreferForward). Departure from both: the samples are TARGET velocities spread over what the
base reaches within ``window_time_s`` (not within one control period), and each is rolled out
with the acceleration ramp from the measured velocity (``motion.ramped_poses``) instead of at
constant velocity. The command is the first control period of the chosen ramp, so it stays
inside the classic one-period dynamic window; but a fast in-place turn can now see that braking
to ω = 0 ends on the goal heading, and a full-speed run sees that it can still stop, which
one-period constant-velocity arcs cannot (they overshoot turns and creep up to speed).

One cycle (``dwa_control``), everything in the robot base frame:
1. goal within the position tolerance → rotate in place to the goal yaw (if requested and the
   swept rectangle is free), else stop: ``GOAL_REACHED``;
2. a ``straight`` goal (a wall lane) roughly on the robot's heading and ahead along its line →
   track the line from the previous waypoint, forward or backward; else a goal behind and roughly on
   the robot's axis, same heading → drive straight back to it (lane-end excursions);
3. heading error to the goal large (or an in-place turn still under way) and the rotation is
   free → rotate in place; blocked → the shortest straight or arced move (backward first) after
   which the turn is free (``escape.escape_to_turn``: a three-point turn out of a corner);
4. otherwise sample target (v, ω), roll each out for ``sim_time_s``, reject those whose
   rectangle comes too close to a point, score the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from services.local_planner.escape import EscapeConfig, escape_to_turn
from services.local_planner.footprint import (
    Footprint,
    beyond_reach_ignored,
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
    limited_command,
    ramped_poses,
    rotation_rate_radps,
    to_base_frame,
    validate_inputs,
    wrap_angle_rad,
)


@dataclass(frozen=True)
class DwaConfig:
    """All DWA parameters; the defaults are the only defaults."""

    kinematics: Kinematics = Kinematics()
    footprint: Footprint = Footprint()
    v_samples: int = 11
    w_samples: int = 15  # the current (v, ω) and ω = 0 are always added
    window_time_s: float = 1.0  # targets reachable within this time at the acceleration limits
    sim_time_s: float = 1.5
    sim_dt_s: float = 0.1
    allow_reversing: bool = True
    collision_margin_m: float = 0.015  # the cloud sits within ~5 mm of the surface (perception/scan.py)
    collision_tolerance_m: float = 0.005
    clearance_cap_m: float = 0.30
    goal_weight: float = 1.0  # per metre of closest approach to the goal
    heading_weight: float = 0.6  # per π rad of end-pose heading error to the goal
    align_weight: float = 0.3  # per metre of mean lateral offset from prev_waypoint → goal
    clearance_weight: float = 0.2  # 0 at clearance_cap_m, 1 at contact
    speed_weight: float = 0.4  # per max_v_mps of deviation from the approach speed
    reverse_weight: float = 0.5  # per max_reverse_v_mps of reversing in the sampled case
    approach_decel_mps2: float = 0.8  # approach speed √(v_arrive² + 2·a·(distance − tolerance))
    arrival_speed_mps: float = 0.15  # speed allowed on the tolerance circle of a goal
    pass_through_speed_mps: float = 0.6  # … of a goal flagged pass_through (straight runs)
    rotate_in_place_above_rad: float = 0.785  # Nav2 RPP rotate_to_heading_min_angle
    rotate_until_rad: float = 0.1  # an in-place turn under way continues down to this error
    rotate_decel_radps2: float = 1.5  # in-place turns brake as if this were the limit (lag)
    reverse_lateral_tolerance_m: float = 0.10
    reverse_max_distance_m: float = 1.5
    reverse_yaw_tolerance_rad: float = 0.35
    reverse_heading_gain: float = 1.5  # ω per rad of error while reversing
    path_step_m: float = 0.05  # sampling of straight reverse paths for the collision check
    line_w_span_radps: float = 0.4  # straight goals: ω choices ± this, half of it, … and 0 …
    line_w_samples: int = 17  # … this many in all (the smallest ±0.003 rad/s)
    line_heading_m_per_rad: float = 0.6  # straight goals: lateral offset worth 1 rad of heading
    line_approach_m: float = 0.3  # … from the heading that meets the line this far on
    # straight goals backwards (a wall lane's reverse leg, 5 m in indoor_square: 17.6 s at the
    # 0.3 m/s of reversing elsewhere); the Panther's rated speed is the same both ways
    line_reverse_v_mps: float = 0.6
    escape: EscapeConfig = EscapeConfig()  # moves that make room for a blocked turn


@dataclass(frozen=True)
class _Frame:
    """The goal and previous waypoint in the base frame, computed once per cycle."""

    goal_x_m: float
    goal_y_m: float
    prev_x_m: float | None
    prev_y_m: float | None

    @property
    def goal_distance_m(self) -> float:
        return math.hypot(self.goal_x_m, self.goal_y_m)

    @property
    def goal_bearing_rad(self) -> float:
        return math.atan2(self.goal_y_m, self.goal_x_m)


def dwa_control(
    state: RobotState,
    goal: GoalPose,
    obstacles_base: np.ndarray,
    *,
    prev_waypoint: tuple[float, float] | None,
    cfg: DwaConfig,
) -> Command:
    """One DWA control cycle: the command for ``cmd_vel`` (before the safety check).

    ``prev_waypoint`` is the map-frame (x, y) the robot came from (None for the first goal);
    ``obstacles_base`` is a float32 (M, 2) cloud in the base frame. Raises ``InvalidInputError``.
    """
    points = validate_inputs(state, goal, obstacles_base)
    frame = _base_frame(state, goal, prev_waypoint)
    if frame.goal_distance_m <= goal.xy_tolerance_m:
        return _final_rotation(state, goal, points, cfg)
    special = _follow_line(state, goal, frame, points, cfg)
    if special is None:
        special = _reverse_to_goal(state, goal, frame, points, cfg)
    if special is None:
        special = _rotate_toward_goal(state, frame, points, cfg, on_arc=_on_arc(state, goal))
    if special is not None:
        return special
    return _sample_window(state, goal, frame, points, cfg)


def _base_frame(
    state: RobotState, goal: GoalPose, prev_waypoint: tuple[float, float] | None
) -> _Frame:
    goal_x, goal_y = to_base_frame(state, goal.x_m, goal.y_m)
    if prev_waypoint is None or not all(math.isfinite(c) for c in prev_waypoint):
        return _Frame(goal_x, goal_y, None, None)
    prev_x, prev_y = to_base_frame(state, float(prev_waypoint[0]), float(prev_waypoint[1]))
    return _Frame(goal_x, goal_y, prev_x, prev_y)


def _final_rotation(
    state: RobotState, goal: GoalPose, points: np.ndarray, cfg: DwaConfig
) -> Command:
    """In position: turn to the requested yaw if the swept rectangle is free, else stop."""
    kin = cfg.kinematics
    if goal.yaw_rad is None:
        return limited_command(state, 0.0, 0.0, reason=Reason.GOAL_REACHED, kin=kin)
    error_rad = float(wrap_angle_rad(goal.yaw_rad - state.yaw_rad))
    if abs(error_rad) <= goal.yaw_tolerance_rad:
        return limited_command(state, 0.0, 0.0, reason=Reason.GOAL_REACHED, kin=kin)
    if not rotation_is_free(
        points, 0.0, error_rad, footprint=cfg.footprint, margin_m=cfg.collision_margin_m
    ):
        return limited_command(state, 0.0, 0.0, reason=Reason.YAW_BLOCKED, kin=kin)
    w = rotation_rate_radps(error_rad, kin=kin, max_w_radps=kin.max_w_radps)
    return limited_command(state, 0.0, w, reason=Reason.ROTATE_TO_GOAL_YAW, kin=kin)


def _reverse_to_goal(
    state: RobotState, goal: GoalPose, frame: _Frame, points: np.ndarray, cfg: DwaConfig
) -> Command | None:
    """Drive straight back to a goal behind the robot on its axis; None when it does not apply."""
    if not _wants_reverse(state, goal, frame, cfg):
        return None
    if not _straight_path_is_free(frame.goal_x_m, frame.goal_y_m, points, cfg):
        return None
    kin = cfg.kinematics
    speed = min(
        kin.max_reverse_v_mps, _approach_speed_mps(frame.goal_distance_m, goal, cfg)
    )
    back_error_rad = float(wrap_angle_rad(frame.goal_bearing_rad - math.pi))
    w = cfg.reverse_heading_gain * back_error_rad
    return limited_command(state, -speed, w, reason=Reason.REVERSE_TO_GOAL, kin=kin)


def _follow_line(
    state: RobotState, goal: GoalPose, frame: _Frame, points: np.ndarray, cfg: DwaConfig
) -> Command | None:
    """Track the line previous waypoint → goal, forward or (``goal.reverse``) backward, for a
    goal flagged ``straight``; None when it does not apply or every arc is blocked.

    A wall lane 4.5 cm from a wall leaves no room for the sampler's arcs (its smallest ω sample
    bends 0.24 m off within the horizon), and beside a wall any turn swings a corner toward it.
    So the speed is the approach speed and ω is chosen finely (a geometric series down from
    ``line_w_span_radps``): of the arcs that never come closer than the robot is now (once
    inside the margin) before the goal, the one nearest the line and ending most parallel to it.
    """
    if not goal.straight or frame.prev_x_m is None or frame.prev_y_m is None:
        return None
    if goal.reverse and not cfg.allow_reversing:
        return None
    seg_x, seg_y = frame.goal_x_m - frame.prev_x_m, frame.goal_y_m - frame.prev_y_m
    length_m = math.hypot(seg_x, seg_y)
    if length_m < 0.05:
        return None
    ux, uy = seg_x / length_m, seg_y / length_m
    if frame.goal_x_m * ux + frame.goal_y_m * uy <= 0.0:
        return None  # past the goal along the line: the sampler comes back to it
    heading_rad = math.atan2(uy, ux) + (math.pi if goal.reverse else 0.0)  # the robot's, on it
    if abs(float(wrap_angle_rad(heading_rad))) > cfg.rotate_in_place_above_rad:
        return None  # far off the line's heading: the other cases turn first
    # backing along a line is tracking it, not feeling for room: the base's own reverse speed
    kin = replace(cfg.kinematics, max_reverse_v_mps=cfg.line_reverse_v_mps)
    top_mps = kin.max_reverse_v_mps if goal.reverse else kin.max_v_mps
    speed = min(top_mps, _approach_speed_mps(frame.goal_distance_m, goal, cfg))
    v = -speed if goal.reverse else speed
    magnitudes = cfg.line_w_span_radps * 0.5 ** np.arange(cfg.line_w_samples // 2)
    w = np.concatenate([-magnitudes, [0.0], magnitudes[::-1]])
    steps = round(cfg.sim_time_s / cfg.sim_dt_s)
    poses = ramped_poses(state.v_mps, state.w_radps, np.full(len(w), v), w,
                         dt_s=cfg.sim_dt_s, steps=steps, kin=kin)
    clearances = pose_clearances_m(points, poses, footprint=cfg.footprint,
                                   cap_m=cfg.clearance_cap_m)
    # the robot stops at the goal: what lies beyond it (a lane ends at a wall) does not count
    travelled_m = np.cumsum(np.hypot(*np.diff(poses[..., :2], axis=1, prepend=0.0).transpose(2, 0, 1)),
                            axis=1)
    clearances = np.where(travelled_m <= frame.goal_distance_m, clearances, cfg.clearance_cap_m)
    current = pose_clearances_m(points, np.zeros((1, 3)), footprint=cfg.footprint,
                                cap_m=cfg.clearance_cap_m)
    # never closer than now once inside the margin: a best-fit choice would otherwise spend
    # the sampler's per-cycle tolerance every cycle and ratchet toward the wall
    free = clearances.min(axis=1) >= min(float(current[0]), cfg.collision_margin_m) - 1e-4
    if not free.any():
        return None
    lateral_m = _line_offsets_m(poses, frame)
    assert lateral_m is not None  # prev is set and the segment is long (checked above)
    # the heading to end on points back at the line (a line-of-sight law): aligned with it, a
    # centimetre or two off would persist (a reverse leg after a slanted join drifted 1.6 cm)
    left_m = ux * (poses[:, -1, 1] - frame.prev_y_m) - uy * (poses[:, -1, 0] - frame.prev_x_m)
    towards_rad = heading_rad - np.arctan2(left_m, cfg.line_approach_m)
    heading_error = np.abs(wrap_angle_rad(poses[:, -1, 2] - towards_rad))
    cost = lateral_m.mean(axis=1) + lateral_m[:, -1] + cfg.line_heading_m_per_rad * heading_error
    cost[~free] = np.inf
    return limited_command(state, v, float(w[int(np.argmin(cost))]), reason=Reason.FOLLOW_LINE,
                           kin=kin)


def _approach_speed_mps(distance_m: float, goal: GoalPose, cfg: DwaConfig) -> float:
    """Highest speed that still slows to the arrival speed on the goal's tolerance circle.

    A goal flagged ``pass_through`` is crossed faster: the next waypoint continues the run. (The
    flag alone says so, as for pure pursuit; a wide tolerance used to, too.) A goal with its
    own ``speed_mps`` (a route's carrot, continuous execution) is driven at that speed.
    """
    if goal.speed_mps is not None:
        return min(cfg.kinematics.max_v_mps, goal.speed_mps)
    tolerance_m = goal.xy_tolerance_m
    arrive_mps = cfg.pass_through_speed_mps if goal.pass_through else cfg.arrival_speed_mps
    to_go_m = max(distance_m - tolerance_m, 0.0)
    speed = math.sqrt(arrive_mps * arrive_mps + 2.0 * cfg.approach_decel_mps2 * to_go_m)
    return min(cfg.kinematics.max_v_mps, speed)


def _wants_reverse(state: RobotState, goal: GoalPose, frame: _Frame, cfg: DwaConfig) -> bool:
    """Reverse when asked to (``goal.reverse``) or when the goal lies straight behind, same yaw.

    Never to a route's carrot (``speed_mps`` set): it moves on along the path as the robot
    does, so a carrot behind the robot (a stop where the path turns back) would be chased
    backwards along the whole next segment at the reversing speed; the robot turns instead."""
    if not cfg.allow_reversing or frame.goal_x_m >= 0.0:
        return False
    if goal.speed_mps is not None and not goal.reverse:
        return False
    back_error_rad = abs(float(wrap_angle_rad(frame.goal_bearing_rad - math.pi)))
    if goal.reverse:
        return back_error_rad <= cfg.rotate_in_place_above_rad
    if abs(frame.goal_y_m) > cfg.reverse_lateral_tolerance_m:
        return False
    if frame.goal_distance_m > cfg.reverse_max_distance_m:
        return False
    if goal.yaw_rad is None:
        return True
    yaw_error_rad = abs(float(wrap_angle_rad(goal.yaw_rad - state.yaw_rad)))
    return yaw_error_rad <= cfg.reverse_yaw_tolerance_rad


def _straight_path_is_free(x_m: float, y_m: float, points: np.ndarray, cfg: DwaConfig) -> bool:
    """Whether sliding the rectangle (heading unchanged) from the origin to (x, y) is free."""
    steps = max(1, math.ceil(math.hypot(x_m, y_m) / cfg.path_step_m))
    fractions = np.linspace(0.0, 1.0, steps + 1)
    poses = np.stack([fractions * x_m, fractions * y_m, np.zeros_like(fractions)], axis=1)
    clearances = pose_clearances_m(
        points, poses, footprint=cfg.footprint, cap_m=cfg.clearance_cap_m
    )
    return bool(
        motion_is_free(
            clearances[1:],
            current_clearance_m=float(clearances[0]),
            margin_m=cfg.collision_margin_m,
            tolerance_m=cfg.collision_tolerance_m,
        )
    )


def _on_arc(state: RobotState, goal: GoalPose) -> bool:
    """Driving on along a route (its carrot, not a stop): a tight arc brings the carrot far off
    the heading, and stopping there to turn on the spot is what the arc is there to avoid."""
    return goal.speed_mps is not None and goal.pass_through and state.v_mps > ON_ARC_MIN_V_MPS


def _rotate_toward_goal(
    state: RobotState, frame: _Frame, points: np.ndarray, cfg: DwaConfig, *, on_arc: bool = False
) -> Command | None:
    """Turn on the spot toward the goal when the heading error is large and the turn is free
    (on a route's arc, only beyond a quarter turn)."""
    kin = cfg.kinematics
    bearing_rad = frame.goal_bearing_rad
    turning_in_place = (
        abs(state.v_mps) < 0.05
        and abs(state.w_radps) > 0.1
        and state.w_radps * bearing_rad > 0.0
        and abs(bearing_rad) > cfg.rotate_until_rad
    )
    above_rad = max(cfg.rotate_in_place_above_rad, math.pi / 2) if on_arc \
        else cfg.rotate_in_place_above_rad
    if abs(bearing_rad) <= above_rad and not turning_in_place:
        return None
    if not rotation_is_free(
        points, 0.0, bearing_rad, footprint=cfg.footprint, margin_m=cfg.collision_margin_m
    ):
        return escape_to_turn(state, frame.goal_x_m, frame.goal_y_m, points, cfg=cfg.escape)
    w = rotation_rate_radps(
        bearing_rad, kin=kin, max_w_radps=kin.max_w_radps, decel_radps2=cfg.rotate_decel_radps2
    )
    return limited_command(state, 0.0, w, reason=Reason.ROTATE_TO_HEADING, kin=kin)


def _sample_window(
    state: RobotState, goal: GoalPose, frame: _Frame, points: np.ndarray, cfg: DwaConfig
) -> Command:
    """Score the target (v, ω) samples; brake when none is collision-free."""
    kin = cfg.kinematics
    v, w = _window_samples(state, cfg)
    steps = round(cfg.sim_time_s / cfg.sim_dt_s)
    poses = ramped_poses(
        state.v_mps, state.w_radps, v, w, dt_s=cfg.sim_dt_s, steps=steps, kin=kin
    )
    clearances = pose_clearances_m(
        points, poses, footprint=cfg.footprint, cap_m=cfg.clearance_cap_m
    )
    if goal.stop_within_m is not None:  # a route's stop: the robot stops before what lies beyond
        clearances = beyond_reach_ignored(clearances, poses, reach_m=goal.stop_within_m,
                                          cap_m=cfg.clearance_cap_m)
    current = pose_clearances_m(
        points, np.zeros((1, 3)), footprint=cfg.footprint, cap_m=cfg.clearance_cap_m
    )
    free = motion_is_free(
        clearances,
        current_clearance_m=float(current[0]),
        margin_m=cfg.collision_margin_m,
        tolerance_m=cfg.collision_tolerance_m,
    )
    if not free.any():
        return limited_command(state, 0.0, 0.0, reason=Reason.BLOCKED, kin=kin)
    costs = _trajectory_costs(poses, v, clearances, goal=goal, frame=frame, cfg=cfg)
    costs[~free] = np.inf
    best = int(np.argmin(costs))
    return limited_command(state, float(v[best]), float(w[best]), reason=Reason.TRACKING, kin=kin)


def _window_samples(state: RobotState, cfg: DwaConfig) -> tuple[np.ndarray, np.ndarray]:
    """Flattened grid of target (v, ω) reachable within ``window_time_s``, plus the current
    velocity and ω = 0 (so that holding a straight run or a turn is always a candidate)."""
    kin = cfg.kinematics
    v_min = -kin.max_reverse_v_mps if cfg.allow_reversing else 0.0
    dv = kin.accel_mps2 * cfg.window_time_s
    dw = kin.accel_w_radps2 * cfg.window_time_s
    v_now = min(max(state.v_mps, v_min), kin.max_v_mps)
    w_now = min(max(state.w_radps, -kin.max_w_radps), kin.max_w_radps)
    v_lo, v_hi = max(v_min, v_now - dv), min(kin.max_v_mps, v_now + dv)
    w_lo, w_hi = max(-kin.max_w_radps, w_now - dw), min(kin.max_w_radps, w_now + dw)
    v_axis = np.unique(np.append(np.linspace(v_lo, v_hi, cfg.v_samples), [v_now, 0.0]))
    w_axis = np.unique(np.append(np.linspace(w_lo, w_hi, cfg.w_samples), [w_now, 0.0]))
    v_axis = v_axis[(v_axis >= v_lo) & (v_axis <= v_hi)]
    w_axis = w_axis[(w_axis >= w_lo) & (w_axis <= w_hi)]
    v_grid, w_grid = np.meshgrid(v_axis, w_axis)
    return v_grid.ravel(), w_grid.ravel()


def _trajectory_costs(
    poses: np.ndarray,
    v: np.ndarray,
    clearances: np.ndarray,
    *,
    goal: GoalPose,
    frame: _Frame,
    cfg: DwaConfig,
) -> np.ndarray:
    """Weighted sum of the critics for trajectories ``poses`` (T, S, 3); lower is better."""
    kin = cfg.kinematics
    to_goal_x = frame.goal_x_m - poses[..., 0]
    to_goal_y = frame.goal_y_m - poses[..., 1]
    closest_m = np.hypot(to_goal_x, to_goal_y).min(axis=1)
    travel_yaw = poses[:, -1, 2] + np.where(v < 0.0, math.pi, 0.0)
    heading_error = np.abs(
        wrap_angle_rad(np.arctan2(to_goal_y[:, -1], to_goal_x[:, -1]) - travel_yaw)
    )
    heading_error = np.where(closest_m <= goal.xy_tolerance_m, 0.0, heading_error)
    approach_mps = _approach_speed_mps(frame.goal_distance_m, goal, cfg)
    clearance_cost = np.clip(
        (cfg.clearance_cap_m - clearances.min(axis=1)) / cfg.clearance_cap_m, 0, 1
    )
    return (
        cfg.goal_weight * closest_m
        + cfg.heading_weight * heading_error / math.pi
        + cfg.align_weight * _lateral_offsets_m(poses, frame)
        + cfg.clearance_weight * clearance_cost
        + cfg.speed_weight * np.abs(v - approach_mps) / kin.max_v_mps
        + cfg.reverse_weight * np.maximum(-v, 0.0) / kin.max_reverse_v_mps
    )


def _lateral_offsets_m(poses: np.ndarray, frame: _Frame) -> np.ndarray:
    """Mean distance (capped at 1 m) of each trajectory from the line prev_waypoint → goal."""
    offsets = _line_offsets_m(poses, frame)
    if offsets is None:
        return np.zeros(poses.shape[0])
    return np.minimum(offsets, 1.0).mean(axis=1)


def _line_offsets_m(poses: np.ndarray, frame: _Frame) -> np.ndarray | None:
    """Distance of every pose (..., 3) from the line prev_waypoint → goal; None without a
    previous waypoint or when the segment is shorter than 5 cm."""
    if frame.prev_x_m is None or frame.prev_y_m is None:
        return None
    seg_x, seg_y = frame.goal_x_m - frame.prev_x_m, frame.goal_y_m - frame.prev_y_m
    length_m = math.hypot(seg_x, seg_y)
    if length_m < 0.05:
        return None
    cross = (poses[..., 0] - frame.prev_x_m) * seg_y - (poses[..., 1] - frame.prev_y_m) * seg_x
    return np.abs(cross) / length_m
