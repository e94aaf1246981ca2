"""Rounded corners: the circular arc (fillet) tangent to both segments of a polyline's corner.

A skid-steer base turns on the spot badly (it slips and scuffs the ground) and slowly (stop,
turn, start again). Where there is room, continuous execution drives a corner of the plan as an
arc instead: the executive decides where there is room (the footprint along the arc clear of
what the map shows, ``services.executive.turns``) and the local planner's route follows the arc
(``services.local_planner.route``). Both draw it with ``fillet``.

The arc of radius r is tangent to the segment in at distance t = r·tan(θ/2) before the corner
and to the segment out at t after it, θ being the turn. So that two corners never overlap on
one segment, t is at most ``share`` of each segment's length, and r shrinks with it.

Map frame; metres. Pure.
"""

from __future__ import annotations

import math

import numpy as np

RADIUS_M = 0.3  # a quarter turn in 0.47 m at the regulated 0.33 m/s (RPP: r / 0.9 m × 1 m/s)


def turn_rad(prev: np.ndarray, corner: np.ndarray, nxt: np.ndarray) -> float:
    """The signed heading change at ``corner`` (left positive); 0 for a degenerate corner."""
    d_in, d_out = corner[:2] - prev[:2], nxt[:2] - corner[:2]
    if math.hypot(*d_in) < 1e-6 or math.hypot(*d_out) < 1e-6:
        return 0.0
    return math.atan2(d_in[0] * d_out[1] - d_in[1] * d_out[0], float(d_in @ d_out))


def fillet(prev: np.ndarray, corner: np.ndarray, nxt: np.ndarray, *, radius_m: float = RADIUS_M,
           share: float = 0.5, step_rad: float = 0.3) -> np.ndarray:
    """(N, 2) points of the arc rounding ``corner``, from the tangent point on the segment in to
    the one on the segment out, at most ``step_rad`` of arc apart; (0, 2) when the corner is
    straight or degenerate."""
    return fillet_poses(prev, corner, nxt, radius_m=radius_m, share=share, step_rad=step_rad)[:, :2]


def fillet_poses(prev: np.ndarray, corner: np.ndarray, nxt: np.ndarray, *,
                 radius_m: float = RADIUS_M, share: float = 0.5,
                 step_rad: float = 0.3) -> np.ndarray:
    """``fillet``'s points with the heading along the arc at each: (N, 3) [x, y, yaw]."""
    theta = turn_rad(prev, corner, nxt)
    if abs(theta) < 1e-3 or abs(theta) > math.pi - 1e-3:
        return np.zeros((0, 3))
    c = np.asarray(corner[:2], float)
    d_in, d_out = c - prev[:2], nxt[:2] - c
    len_in, len_out = float(np.hypot(*d_in)), float(np.hypot(*d_out))
    u_in = d_in / len_in
    half = abs(theta) / 2
    t = min(radius_m * math.tan(half), share * len_in, share * len_out)
    r = t / math.tan(half)
    start = c - u_in * t
    left = np.array([-u_in[1], u_in[0]]) * math.copysign(1.0, theta)  # toward the arc's centre
    centre = start + left * r
    n = max(2, math.ceil(abs(theta) / step_rad) + 1)
    a0 = math.atan2(start[1] - centre[1], start[0] - centre[0])
    angles = a0 + np.linspace(0.0, theta, n)
    points = centre + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    headings = angles + math.copysign(math.pi / 2, theta)  # the tangent, the way of travel
    return np.column_stack([points, np.arctan2(np.sin(headings), np.cos(headings))])
