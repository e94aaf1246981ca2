"""Continuous execution, piece by piece: the goal's window on the wire, when a waypoint counts as
passed, where the carrot goes, the regulated speed (Nav2 RPP's rules and numbers), and the
runner's protocol: each waypoint of the window reported under its own id, without stopping."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from common import messages as m
from services.local_planner.dwa import DwaConfig, dwa_control
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import GoalPose, Reason, RobotState
from services.local_planner.route import Route, RouteConfig, Vertex, regulated_speed_mps

CFG = RouteConfig()
SHARP = RouteConfig(fillet_above_rad=math.pi)  # corners driven through stay corners
FAR = np.array([[50.0, 50.0]], np.float32)  # one obstacle point, far away


def ahead(*points: tuple[float, float], stop_last: bool = True,
          first: int = 0) -> list[m.AheadWaypoint]:
    return [m.AheadWaypoint(goal_id=f"a{first + i}", x_m=x, y_m=y, tolerance_m=0.12,
                            stop=stop_last and i == len(points) - 1)
            for i, (x, y) in enumerate(points)]


def test_a_goal_with_its_window_round_trips_and_an_old_goal_decodes_without_one():
    goal = m.Goal(stamp=1.0, goal_id="g", x_m=1.0, prev_x_m=0.0, prev_y_m=0.0,
                  pass_through=True, ahead=ahead((2.0, 0.0)))
    assert m.decode(m.encode(goal), m.Goal) == goal
    body = msgpack.unpackb(m.encode(goal))
    del body["ahead"]  # a sender that predates the field
    assert m.decode(msgpack.packb(body), m.Goal).ahead == []
    body["ahead"] = [{"goal_id": "a", "x_m": math.nan, "y_m": 0.0}]
    with pytest.raises(m.MessageError, match="ahead"):
        m.decode(msgpack.packb(body), m.Goal)


def route(*points: tuple[float, float], stops: tuple[int, ...] = (),
          cfg: RouteConfig = SHARP) -> Route:
    """A route from (0, 0) through ``points``; the indices in ``stops`` (and the last) stop."""
    vertices = [Vertex(f"v{i}", x, y, 0.12, stop=i in stops or i == len(points) - 1)
                for i, (x, y) in enumerate(points)]
    return Route(0.0, 0.0, vertices, cfg)


def test_a_waypoint_is_passed_within_tolerance_or_across_its_normal_line_close_to_it():
    r = route((2.0, 0.0), (4.0, 0.0))
    assert not r.passed(RobotState(1.5, 0.0, 0.0))
    assert r.passed(RobotState(1.9, 0.05, 0.0))  # within the tolerance
    assert r.passed(RobotState(2.05, 0.3, 0.0))  # across the line, 0.3 m to the side
    assert not r.passed(RobotState(2.05, 0.5, 0.0))  # too far to the side: not over it
    assert not r.passed(RobotState(3.5, 0.0, 0.0))  # far beyond: not by crossing
    stop = route((2.0, 0.0), (2.0, 2.0), stops=(0,))
    assert not stop.passed(RobotState(2.2, 0.0, 0.0))  # overshot, 0.14 m to the side of its line
    assert stop.passed(RobotState(2.1, 0.0, 0.0))
    # a stop where the path turns back (indoor_square's boustrophedon, a lane end by the wall):
    # the robot came to rest 8 cm off it, across its line and 6 cm to the side: reached
    back = route((3.025, 0.575), (2.725, 1.525), stops=(0,))
    assert back.passed(RobotState(3.01, 0.65, -0.1))
    assert not back.passed(RobotState(3.0, 0.45, -0.1))  # short of its line
    assert not back.passed(RobotState(2.9, 0.70, -0.1))  # across it, too far to the side


def test_the_normal_line_of_a_corner_bisects_it():
    r = route((2.0, 0.0), (2.0, 2.0))  # a 90° left turn at (2, 0), driven through
    assert r.passed(RobotState(2.0, 0.2, 0.0))  # inside the corner, past the 45° line
    assert not r.passed(RobotState(1.7, -0.1, 0.0))


def test_the_carrot_runs_ahead_along_the_path_and_stops_at_the_next_stop():
    r = route((1.0, 0.0), (1.5, 0.5), (3.0, 0.5), stops=(2,))
    moving = r.target(RobotState(0.5, 0.0, 0.0, v_mps=0.6))  # lookahead 0.9 m
    assert not moving.at_stop
    assert (moving.x_m, moving.y_m) == pytest.approx((1.0 + 0.4 / math.sqrt(2), 0.4 / math.sqrt(2)))
    length = 1.0 + math.sqrt(0.5) + 1.5
    assert moving.to_stop_m == pytest.approx(length - 0.5 - 0.12)
    r.advance()
    r.advance()
    near = r.target(RobotState(2.6, 0.5, 0.0, v_mps=0.6))
    assert near.at_stop and (near.x_m, near.y_m) == (3.0, 0.5)
    overshot = route((2.0, 0.0), (2.0, 2.0), stops=(0,)).target(RobotState(2.5, 0.0, 0.0))
    assert overshot.at_stop and (overshot.x_m, overshot.y_m) == (2.0, 0.0)  # back to it


def test_the_regulated_speed_follows_rpp():
    open_m, far_m = 1.0, 10.0
    assert regulated_speed_mps(0.0, open_m, far_m, cfg=CFG) == CFG.max_v_mps
    # curvature: r / 0.9 m below a 0.9 m radius, floored at 0.25 m/s
    assert regulated_speed_mps(1 / 0.45, open_m, far_m, cfg=CFG) == pytest.approx(0.5)
    assert regulated_speed_mps(1 / 0.1, open_m, far_m, cfg=CFG) == CFG.regulated_min_v_mps
    # proximity: the centre's distance (clearance + 0.40 m inscribed radius) / 0.6 m
    assert regulated_speed_mps(0.0, 0.05, far_m, cfg=CFG) == pytest.approx(0.45 / 0.6)
    # a stop ahead: √(0.15² + 2·0.8·d)
    assert regulated_speed_mps(0.0, open_m, 0.1, cfg=CFG) == pytest.approx(math.sqrt(0.0225 + 0.16))
    assert regulated_speed_mps(0.0, open_m, 0.0, cfg=CFG) == pytest.approx(CFG.arrival_speed_mps)


def goal(goal_id: str, x_m: float, points: list[m.AheadWaypoint], **kwargs) -> m.Goal:
    return m.Goal(stamp=0.0, goal_id=goal_id, x_m=x_m, y_m=0.0, tolerance_m=0.12,
                  pass_through=True, ahead=points, timeout_s=kwargs.pop("timeout_s", 60.0),
                  **kwargs)


def test_the_runner_reports_each_waypoint_of_the_window_as_it_passes_without_stopping():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(0.0, 0.0, 0.0, 1.0, 0.0)
    runner.offer(goal("g", 1.0, ahead((2.0, 0.0), (3.0, 0.0), stop_last=False)), 0.0, state)
    command, status = runner.step(0.05, RobotState(1.05, 0.0, 0.0, 1.0, 0.0), FAR)
    assert status is not None and status.goal_id == "g" and status.state == "succeeded"
    assert command.v_mps > 0.9  # driving on toward a0
    assert runner.heartbeat(0.1).goal_id == "a0"  # the next waypoint is the active goal now
    # the executive's goal for a0 brings a longer window; a0 itself stays the one being driven
    assert runner.offer(goal("a0", 2.0, ahead((3.0, 0.0), (4.0, 0.0), first=1)), 0.1, state).state == \
        "active"
    _, passed = runner.step(0.15, RobotState(2.02, 0.0, 0.0, 1.0, 0.0), FAR)
    assert passed is not None and passed.goal_id == "a0" and passed.state == "succeeded"
    assert runner.offer(goal("a0", 2.0, []), 0.2, state) == passed  # re-sent: the same answer
    assert [v.goal_id for v in runner.active.route.vertices] == ["g", "a0", "a1", "a2"]


def test_a_waypoint_ahead_that_fails_is_reported_under_its_id():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(0.0, 0.0, 0.0)
    runner.offer(goal("g", 1.0, ahead((2.0, 0.0)), timeout_s=1.0), 0.0, state)
    _, status = runner.step(0.05, RobotState(1.0, 0.0, 0.0), FAR)
    assert status.goal_id == "g" and status.state == "succeeded"
    _, status = runner.step(2.0, RobotState(1.0, 0.0, 0.0), FAR)
    assert status.goal_id == "a0" and status.state == m.GoalState.TIMED_OUT.value
    assert status.failure is m.GoalFailure.TIMED_OUT and runner.active is None


def test_canceling_any_waypoint_of_the_route_stops_it():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(0.0, 0.0, 0.0)
    runner.offer(goal("g", 1.0, ahead((2.0, 0.0))), 0.0, state)
    runner.step(0.05, RobotState(1.0, 0.0, 0.0), FAR)  # g passed, a0 active
    canceled = runner.offer(m.Goal(stamp=0.1, goal_id="g", cancel=True), 0.1, state)
    assert canceled is not None and canceled.goal_id == "a0" and canceled.state == "canceled"
    assert runner.active is None


def test_reverse_and_wall_lane_goals_are_never_routes():
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(0.0, 0.0, 0.0)
    for flags in ({"reverse": True}, {"straight": True}):
        runner.offer(goal(str(flags), 1.0, ahead((2.0, 0.0)), **flags), 0.0, state)
        assert runner.active.route is None


def test_the_dwa_turns_toward_a_carrot_behind_it_instead_of_reversing_to_it():
    # after a stop where the path turns back, the carrot lies straight behind the robot; as a
    # goal it would be reversed to, but a carrot moves on with the robot: chased backwards it
    # would drag the robot down the whole lane at the reversing speed (seen in a mission)
    cfg = DwaConfig()
    state = RobotState(3.0, 0.65, -1.36)
    behind = (3.0 - 0.5 * math.cos(-1.36), 0.65 - 0.5 * math.sin(-1.36))
    carrot = GoalPose(*behind, 0.12, pass_through=True, speed_mps=0.6)
    command = dwa_control(state, carrot, FAR, prev_waypoint=(3.0, 0.65), cfg=cfg)
    assert command.reason is Reason.ROTATE_TO_HEADING and command.v_mps == 0.0
    goal = GoalPose(*behind, 0.12)  # a goal of its own straight behind: reversed to, as before
    assert dwa_control(state, goal, FAR, prev_waypoint=None, cfg=cfg).reason \
        is Reason.REVERSE_TO_GOAL


def test_a_corner_driven_through_is_rounded_by_an_arc_and_passed_at_its_middle():
    r = route((2.0, 0.0), (2.0, 2.0), cfg=CFG)  # a quarter turn left at (2, 0), driven through
    corner = next(v for v in r.vertices if v.goal_id == "v0" and not v.via)
    # the arc of 0.3 m: from (1.7, 0) to (2, 0.3) about (1.7, 0.3); the waypoint at its middle
    mid = (1.7 + 0.3 * math.cos(math.pi / 4), 0.3 - 0.3 * math.sin(math.pi / 4))
    assert (corner.x_m, corner.y_m) == pytest.approx(mid)
    arc = [(v.x_m, v.y_m) for v in r.vertices if v.via]
    assert arc[0] == pytest.approx((1.7, 0.0)) and arc[-1] == pytest.approx((2.0, 0.3))
    assert all(v.goal_id == "v0" for v in r.vertices if v.via)
    assert [v.goal_id for v in r.waypoints_left()] == ["v0", "v1"]
    assert [(v.x_m, v.y_m) for v in r.waypoints_left()][0] == (2.0, 0.0)  # as given
    stop = route((2.0, 0.0), (2.0, 2.0), stops=(0,), cfg=CFG)  # a stop: turned on the spot
    assert not any(v.via for v in stop.vertices)


def test_a_longer_window_keeps_the_vertex_the_robot_drives_to():
    r = route((2.0, 0.0), (2.0, 2.0), (2.0, 3.0), cfg=CFG)
    r.advance()  # past the arc's first point: the second is next
    before = r.current
    window = goal("v0", 2.0, [m.AheadWaypoint(goal_id="v1", x_m=2.0, y_m=2.0, tolerance_m=0.12),
                              m.AheadWaypoint(goal_id="v2", x_m=2.0, y_m=3.0, tolerance_m=0.12),
                              m.AheadWaypoint(goal_id="v3", x_m=0.0, y_m=3.0, tolerance_m=0.12,
                                              stop=True)])
    r.extend(window)
    assert r.current == before
    assert [v.goal_id for v in r.waypoints_left()] == ["v0", "v1", "v2", "v3"]
    # v2, the old window's end, is now a corner with a way on: rounded too (not the next one)
    assert any(v.via and v.goal_id == "v2" for v in r.vertices)
