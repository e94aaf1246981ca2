"""A scripted walker: an obstacle that walks a polyline to its end and back again, for ever, at a
constant speed, and stands still while the robot is in its way — so any contact is the robot's
doing, as with a person who stops in front of a machine rather than walking into it.

The stop rule (``blocked``): the walker stops while the robot's footprint rectangle lies within
its radius of the segment it would sweep over the next ``stop_within_m`` of travel, i.e. while the
robot is less than ``stop_within_m`` ahead of it. A robot beside or behind it does not stop it.
Frames: map frame, metres; the robot rectangle is centred on the base with half extents
(length / 2, width / 2). Pure: no bus, no pybullet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class WalkSpec:
    path_m: tuple[tuple[float, float], ...]  # >= 2 points; walked to the end and back
    speed_mps: float
    stop_within_m: float = 0.3


@dataclass(frozen=True)
class WalkerState:
    x_m: float
    y_m: float
    target: int = 1  # index of the path point it walks towards
    direction: int = 1  # +1 towards the path's end, -1 back towards its start
    stopped: bool = False


def step_walker(spec: WalkSpec, state: WalkerState, *, dt_s: float, radius_m: float,
                robot_pose: tuple[float, float, float],
                robot_half_m: tuple[float, float]) -> WalkerState:
    """The walker ``dt_s`` later: ``speed_mps * dt_s`` further along its path, or where it was
    (``stopped``) while the robot is within ``stop_within_m`` ahead of it."""
    state = _turned_at_ends(spec, state)
    tx, ty = spec.path_m[state.target]
    dx, dy = tx - state.x_m, ty - state.y_m
    left = math.hypot(dx, dy)
    heading = (dx / left, dy / left) if left > 0 else (1.0, 0.0)
    if blocked((state.x_m, state.y_m), heading, radius_m=radius_m, robot_pose=robot_pose,
               robot_half_m=robot_half_m, within_m=spec.stop_within_m):
        return WalkerState(state.x_m, state.y_m, state.target, state.direction, stopped=True)
    step = spec.speed_mps * dt_s
    if step >= left:
        return _turned_at_ends(spec, WalkerState(tx, ty, state.target + state.direction,
                                                 state.direction))
    return WalkerState(state.x_m + heading[0] * step, state.y_m + heading[1] * step,
                       state.target, state.direction)


def blocked(centre: tuple[float, float], heading: tuple[float, float], *, radius_m: float,
            robot_pose: tuple[float, float, float], robot_half_m: tuple[float, float],
            within_m: float) -> bool:
    """Whether the robot's rectangle is within ``within_m`` ahead of a disc walker at ``centre``
    heading along the unit vector ``heading``: it touches the disc swept over that travel."""
    ahead = (centre[0] + heading[0] * within_m, centre[1] + heading[1] * within_m)
    return segment_to_rectangle_m(centre, ahead, robot_pose, robot_half_m) <= radius_m


def segment_to_rectangle_m(a: tuple[float, float], b: tuple[float, float],
                           pose: tuple[float, float, float], half_m: tuple[float, float]) -> float:
    """Distance from the segment a-b to a rectangle with half extents ``half_m`` at ``pose``
    (0 when they intersect)."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)

    def local(p: tuple[float, float]) -> tuple[float, float]:
        dx, dy = p[0] - x, p[1] - y
        return c * dx + s * dy, -s * dx + c * dy

    la, lb = local(a), local(b)
    hx, hy = half_m
    if _clips(la, lb, hx, hy):
        return 0.0
    corners = [(sx * hx, sy * hy) for sx in (-1, 1) for sy in (-1, 1)]
    return min(min(_point_to_box(p, hx, hy) for p in (la, lb)),
               min(_point_to_segment(q, la, lb) for q in corners))


def _turned_at_ends(spec: WalkSpec, state: WalkerState) -> WalkerState:
    if 0 <= state.target < len(spec.path_m):
        return state
    direction = -state.direction
    return WalkerState(state.x_m, state.y_m, state.target + 2 * direction, direction,
                       state.stopped)


def _clips(a: tuple[float, float], b: tuple[float, float], hx: float, hy: float) -> bool:
    """Liang–Barsky: does the segment a-b cross the box |x| <= hx, |y| <= hy?"""
    t0, t1 = 0.0, 1.0
    d = (b[0] - a[0], b[1] - a[1])
    for p, q in ((-d[0], a[0] + hx), (d[0], hx - a[0]), (-d[1], a[1] + hy), (d[1], hy - a[1])):
        if p == 0:
            if q < 0:
                return False
            continue
        t = q / p
        if p < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return True


def _point_to_box(p: tuple[float, float], hx: float, hy: float) -> float:
    return math.hypot(max(abs(p[0]) - hx, 0.0), max(abs(p[1]) - hy, 0.0))


def _point_to_segment(q: tuple[float, float], a: tuple[float, float],
                      b: tuple[float, float]) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((q[0] - a[0]) * dx + (q[1] - a[1]) * dy)
                                              / length2))
    return math.hypot(q[0] - a[0] - t * dx, q[1] - a[1] - t * dy)
