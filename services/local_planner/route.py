"""Continuous execution: the goal and the waypoints streamed ahead of it, tracked as one path.

The executive sends a goal with ``Goal.ahead``, the plan's next waypoints. ``Route`` keeps the
polyline they make (vertex 0 where the robot comes from: the previous waypoint, or the robot
when there is none; vertex 1 the goal; then the ahead waypoints) and which vertex is next.

- **Passed**: a vertex counts as reached when the robot is within its tolerance, or once the
  robot crosses its normal line (through the vertex, normal to the bisector of the segments in
  and out) no farther than ``pass_beyond_m`` past it and, to its side, no farther than
  ``pass_lateral_m`` for one the path runs through, its tolerance for a stop.
  ``pass_lateral_m`` 0.35 m keeps the waypoint itself under the 0.84 m wide footprint when it is
  crossed. A stop reached across its line has the robot on the far side of where the path turns,
  no farther to the side than the tolerance allows: turning back on the spot to close the last
  centimetres along the way in (seen in a mission: a 1.3 rad turn for 8 cm) buys nothing.
- **Arcs**: a waypoint the path turns at by more than ``fillet_above_rad`` without stopping (the
  executive sends a corner that way where the arc has room, ``services.executive.turns``) is rounded
  by a circular arc of ``fillet_radius_m`` (``common.fillet``): the arc's points become path
  points (``via``) and the waypoint moves to the arc's middle, so the robot drives the corner at
  the curvature's regulated speed instead of stopping to turn on the spot.
- **Carrot**: the robot's projection onto the segment into the next vertex, moved on along the
  path by the lookahead (Nav2 RPP: speed · 1.5 s within [0.3, 0.9] m), never past the next
  stop: the first vertex flagged a stop, or the window's last vertex (what comes after it is not
  known yet). A robot that crossed the next vertex's normal line without passing it is sent
  back to the vertex itself.
- **Speed** (``regulated_speed_mps``), the regulation of Regulated Pure Pursuit (Macenski et
  al., Autonomous Robots 2023; Nav2 ``regulation_functions.hpp`` and its defaults): the top
  speed scaled by r / 0.9 m on a turn of radius r < 0.9 m (curvature), by d / 0.6 m where the
  distance d from the robot's centre to the nearest obstacle (the footprint's clearance plus its
  inscribed radius) is below 0.6 m (proximity), floored at 0.25 m/s; then capped by the speed
  from which the robot still slows to the arrival speed at the next stop,
  √(v_arrive² + 2·a·distance), as the planners' goal approach does. Since the robot can stop
  there, the DWA's collision checks and the collision monitor's end ``stop_overrun_m`` past the
  next stop (``Target.stop_reach_m``); a forward-only base keeps its full checks.

Map frame; positions in metres. Pure: no bus, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from common import fillet as fillets
from common import messages as m
from services.local_planner.footprint import Footprint, pose_clearances_m
from services.local_planner.motion import RobotState, to_base_frame


@dataclass(frozen=True)
class RouteConfig:
    """Parameters of continuous execution; the defaults are the only defaults."""

    footprint: Footprint = Footprint()
    max_v_mps: float = 1.0  # the base's limit (Kinematics.max_v_mps)
    lookahead_time_s: float = 1.5  # RPP lookahead_time
    min_lookahead_m: float = 0.3  # RPP min_lookahead_dist
    max_lookahead_m: float = 0.9  # RPP max_lookahead_dist
    regulated_min_radius_m: float = 0.9  # RPP regulated_linear_scaling_min_radius
    regulated_min_v_mps: float = 0.25  # RPP regulated_linear_scaling_min_speed
    cost_scaling_dist_m: float = 0.6  # RPP cost_scaling_dist (from the robot's centre)
    cost_scaling_gain: float = 1.0  # RPP cost_scaling_gain
    approach_decel_mps2: float = 0.8  # as the planners' goal approach
    arrival_speed_mps: float = 0.15  # at a stop's tolerance circle, as the planners'
    stop_overrun_m: float = 0.10  # collision checks of a stop's approach end this far past it
    standstill_mps: float = 0.02  # after a stop, drive on (turn) only below this speed
    pass_lateral_m: float = 0.35
    pass_beyond_m: float = 1.0
    fillet_above_rad: float = 0.5  # a corner driven through that turns more is rounded by an arc
    fillet_radius_m: float = fillets.RADIUS_M


@dataclass(frozen=True)
class Vertex:
    """A waypoint of the route (map frame); ``goal_id`` is what its status is reported under."""

    goal_id: str
    x_m: float
    y_m: float
    tolerance_m: float
    stop: bool
    via: bool = False  # a point of the navigation service's path: passed without a status


@dataclass(frozen=True)
class Target:
    """Where to drive this cycle: the carrot, the path point the robot is at, and the next stop."""

    x_m: float
    y_m: float
    from_x_m: float  # the robot's projection onto the path (the line to the carrot starts here)
    from_y_m: float
    to_stop_m: float  # along the path, from the projection to the next stop's tolerance circle
    stop_reach_m: float  # ... to the stop itself plus the overrun: collision checks end there
    at_stop: bool  # the carrot is the next stop itself
    tolerance_m: float  # of the carrot (its vertex's when at_stop)


class Route:
    """The polyline through the goal and its ahead waypoints (corners rounded), and the next
    vertex to pass."""

    def __init__(self, start_x_m: float, start_y_m: float, vertices: list[Vertex],
                 cfg: RouteConfig) -> None:
        if not vertices:
            raise ValueError("a route needs at least the goal")
        self.cfg = cfg
        self.start = (start_x_m, start_y_m)
        self.waypoints = list(vertices)  # as given; ``vertices`` adds the arcs' points
        self.sharp: set[int] = set()  # waypoints never rounded (see ``extend``)
        self._build()
        self.next = 1  # index into points; vertices[next - 1]

    def _build(self) -> None:
        """``vertices``, ``points`` and each vertex's waypoint (``owner``) from the waypoints."""
        cfg = self.cfg
        xy = np.array([self.start] + [(w.x_m, w.y_m) for w in self.waypoints])
        vertices: list[Vertex] = []
        owner: list[int] = []
        for k, w in enumerate(self.waypoints):
            arc = np.zeros((0, 2))
            if not (w.stop or w.via or k in self.sharp or k + 1 >= len(self.waypoints)) and \
                    abs(fillets.turn_rad(xy[k], xy[k + 1], xy[k + 2])) > cfg.fillet_above_rad:
                arc = fillets.fillet(xy[k], xy[k + 1], xy[k + 2], radius_m=cfg.fillet_radius_m)
            if len(arc) % 2 == 0 and len(arc):  # an odd count: the middle point is the arc's
                arc = np.insert(arc, len(arc) // 2, (arc[len(arc) // 2 - 1] + arc[len(arc) // 2]) / 2,
                                axis=0)
            mid = len(arc) // 2
            for j, (x, y) in enumerate(arc):
                if j != mid:
                    vertices.append(Vertex(w.goal_id, float(x), float(y), w.tolerance_m,
                                           stop=False, via=True))
                else:
                    vertices.append(replace(w, x_m=float(x), y_m=float(y)))
                owner.append(k)
            if not len(arc):
                vertices.append(w)
                owner.append(k)
        self.vertices, self.owner = vertices, owner
        self.points = np.array([self.start] + [(v.x_m, v.y_m) for v in vertices])

    @classmethod
    def from_goal(cls, goal: m.Goal, state: RobotState, cfg: RouteConfig) -> Route:
        """The route of a goal with ``ahead``: from its previous waypoint (the robot, if none)."""
        has_prev = math.isfinite(goal.prev_x_m) and math.isfinite(goal.prev_y_m)
        start = (goal.prev_x_m, goal.prev_y_m) if has_prev else (state.x_m, state.y_m)
        vertices = [Vertex(goal.goal_id, goal.x_m, goal.y_m, goal.tolerance_m,
                           stop=not goal.pass_through)]
        vertices += [Vertex(a.goal_id, a.x_m, a.y_m, a.tolerance_m, a.stop) for a in goal.ahead]
        return cls(start[0], start[1], vertices, cfg)

    @property
    def current(self) -> Vertex | None:
        """The next vertex to pass; None once the last one is passed."""
        return self.vertices[self.next - 1] if self.next <= len(self.vertices) else None

    @property
    def ids(self) -> set[str]:
        return {v.goal_id for v in self.vertices}

    def extend(self, goal: m.Goal) -> None:
        """Take a longer window for the current waypoint (``goal`` is its goal, re-sent): the
        waypoints after it are replaced by the goal's; the path points before it stay. A current
        waypoint that had nothing after it stays unrounded: the robot may be inside its arc."""
        fresh = [Vertex(a.goal_id, a.x_m, a.y_m, a.tolerance_m, a.stop) for a in goal.ahead]
        at = self.owner[self.next - 1]
        ordinal = self.next - 1 - self.owner.index(at)  # the next vertex within its waypoint's
        w = at
        while w < len(self.waypoints) - 1 and self.waypoints[w].via:
            w += 1
        if w == len(self.waypoints) - 1:
            self.sharp.add(w)
        self.waypoints = self.waypoints[:w + 1] + fresh
        self._build()
        self.next = self.owner.index(at) + ordinal + 1

    def waypoints_left(self) -> list[Vertex]:
        """The waypoints (not path points) as given, from the one the next vertex belongs to."""
        return [w for w in self.waypoints[self.owner[self.next - 1]:] if not w.via]

    def advance(self) -> None:
        self.next += 1

    def passed(self, state: RobotState, *, at: tuple[float, float] | None = None) -> bool:
        """Whether the robot has reached the next vertex (``at``: where it is aimed at instead)."""
        vertex = self.current
        assert vertex is not None
        vx, vy = at if at is not None else (vertex.x_m, vertex.y_m)
        dx, dy = state.x_m - vx, state.y_m - vy
        if math.hypot(dx, dy) <= vertex.tolerance_m:
            return True
        along, lateral = self._normal_offsets(dx, dy)
        lateral_m = vertex.tolerance_m if vertex.stop else self.cfg.pass_lateral_m
        return 0.0 <= along <= self.cfg.pass_beyond_m and abs(lateral) <= lateral_m

    def target(self, state: RobotState, *,
               moved: Mapping[int, tuple[float, float]] | None = None) -> Target:
        """The carrot for ``state`` (see the module docstring); ``moved`` puts points (by index
        into ``points``) elsewhere for this cycle, as a forward-only base aims at them."""
        if moved:
            shifted = Route.__new__(Route)
            shifted.cfg, shifted.vertices, shifted.next = self.cfg, self.vertices, self.next
            shifted.points = self.points.copy()
            for index, xy in moved.items():
                shifted.points[index] = xy
            return shifted.target(state)
        cfg = self.cfg
        j = self.next
        a, b = self.points[j - 1], self.points[j]
        seg = b - a
        length = float(np.hypot(*seg))
        t = 0.0 if length < 1e-9 else float(np.clip(
            ((state.x_m - a[0]) * seg[0] + (state.y_m - a[1]) * seg[1]) / length**2, 0.0, 1.0))
        from_xy = a + t * seg
        stop = self.next_stop()
        vertex = self.vertices[j - 1]
        along, _ = self._normal_offsets(state.x_m - b[0], state.y_m - b[1])
        if along > 0.0:  # beyond the vertex's normal line, not passed: back to the vertex
            back_m = math.hypot(state.x_m - b[0], state.y_m - b[1])
            return Target(float(b[0]), float(b[1]), float(from_xy[0]), float(from_xy[1]),
                          max(back_m - vertex.tolerance_m, 0.0), back_m + cfg.stop_overrun_m,
                          True, vertex.tolerance_m)
        lookahead = min(cfg.max_lookahead_m, max(cfg.min_lookahead_m,
                                                 abs(state.v_mps) * cfg.lookahead_time_s))
        # arc length from the projection to each vertex j .. stop
        lengths = np.hypot(*np.diff(self.points[j - 1:stop + 1], axis=0).T)
        to_vertex = np.cumsum(lengths) - t * length
        to_stop = float(to_vertex[-1])
        stop_tolerance_m = self.vertices[stop - 1].tolerance_m
        to_circle_m = max(to_stop - stop_tolerance_m, 0.0)
        if lookahead >= to_stop:
            end = self.points[stop]
            return Target(float(end[0]), float(end[1]), float(from_xy[0]), float(from_xy[1]),
                          to_circle_m, to_stop + cfg.stop_overrun_m, True, stop_tolerance_m)
        k = int(np.searchsorted(to_vertex, lookahead))  # the carrot is on segment j+k-1 -> j+k
        start = self.points[j + k - 1]
        before = 0.0 if k == 0 else float(to_vertex[k - 1])
        offset = (t * length if k == 0 else 0.0) + lookahead - before
        seg_k = self.points[j + k] - start
        carrot = start + seg_k * (offset / max(float(np.hypot(*seg_k)), 1e-9))
        return Target(float(carrot[0]), float(carrot[1]), float(from_xy[0]), float(from_xy[1]),
                      to_circle_m, to_stop + cfg.stop_overrun_m, False, vertex.tolerance_m)

    def next_stop(self) -> int:
        """Index (into points) of the first stop at or after the next vertex; the window's end."""
        for k in range(self.next, len(self.points)):
            if self.vertices[k - 1].stop:
                return k
        return len(self.points) - 1

    def _normal_offsets(self, dx: float, dy: float) -> tuple[float, float]:
        """(along, lateral) of the offset (dx, dy) from the next vertex: along the bisector of
        the path's directions in and out of it (positive: past it), and to its side."""
        j = self.next
        direction = _unit(self.points[j] - self.points[j - 1])
        if j + 1 < len(self.points):
            direction = _unit(direction + _unit(self.points[j + 1] - self.points[j]))
        if not direction.any():
            return -math.inf, math.inf  # no direction (the robot starts on it): no line to cross
        along = dx * direction[0] + dy * direction[1]
        lateral = -dx * direction[1] + dy * direction[0]
        return float(along), float(lateral)


def target_speed_mps(state: RobotState, target: Target, points_base: np.ndarray, *,
                     cfg: RouteConfig) -> tuple[float, float]:
    """(speed, curvature) toward ``target``: the pure-pursuit curvature 2y/L² of the carrot in
    the base frame and the regulated speed for it, the footprint's clearance to the float32
    (M, 2) base-frame cloud and the distance to the next stop."""
    carrot_x, carrot_y = to_base_frame(state, target.x_m, target.y_m)
    curvature = 2.0 * carrot_y / max(carrot_x * carrot_x + carrot_y * carrot_y, 1e-9)
    clearance_m = float(pose_clearances_m(points_base, np.zeros((1, 3)), footprint=cfg.footprint,
                                          cap_m=cfg.cost_scaling_dist_m)[0])
    return regulated_speed_mps(curvature, clearance_m, target.to_stop_m, cfg=cfg), curvature


def regulated_speed_mps(curvature_radpm: float, clearance_m: float, to_stop_m: float, *,
                        cfg: RouteConfig) -> float:
    """RPP's regulated linear speed (see the module docstring); ``clearance_m`` is the
    footprint's, ``to_stop_m`` the distance along the path to the next stop."""
    v = cfg.max_v_mps
    radius_m = 1.0 / max(abs(curvature_radpm), 1e-9)
    curvature_v = v * radius_m / cfg.regulated_min_radius_m \
        if radius_m < cfg.regulated_min_radius_m else v
    centre_m = max(clearance_m, 0.0) + cfg.footprint.inscribed_radius_m
    cost_v = v * cfg.cost_scaling_gain * centre_m / cfg.cost_scaling_dist_m \
        if centre_m < cfg.cost_scaling_dist_m else v
    v = max(min(curvature_v, cost_v), cfg.regulated_min_v_mps)
    stop_v = math.sqrt(cfg.arrival_speed_mps**2 + 2.0 * cfg.approach_decel_mps2 * max(to_stop_m, 0.0))
    return min(v, stop_v, cfg.max_v_mps)


def _unit(vector: np.ndarray) -> np.ndarray:
    norm = float(np.hypot(*vector))
    return vector / norm if norm > 1e-9 else np.zeros(2)
