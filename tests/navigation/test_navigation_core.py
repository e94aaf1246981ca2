"""The navigation core through ``common.runner.Loop``, fed synthetic scans of indoor_square with
a box the map lacks: the straight line gets no path, a box on it bends the path round it, a goal
in the box is BLOCKED at once (and the local planner ends it IN_OBSTACLE), a goal beside a wall
is not refused."""

from __future__ import annotations

import math
from concurrent.futures import Future

import numpy as np
import pytest

from bench.fixtures.navigation import lidar_returns
from common import messages as m
from common.grid import OccupancyMap, encode_png, polygon_mask
from common.runner import Loop
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.navigation.config import NavigationConfig
from services.navigation.core import NavigationCore
from services.sim.maps import build_map
from services.sim.world import load_world

BOX_XY, BOX_HALF = (3.0, 2.5), 0.3  # a 0.6 m box, centred on the line y = 2.5
START, FAR = (1.0, 2.5), (5.0, 2.5)


class FakePorts:
    """Answers covnav/map at once with ``occupancy``."""

    service = "test"

    def __init__(self, occupancy: OccupancyMap) -> None:
        self.occupancy = occupancy

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message:
        assert name == "map"
        spec = self.occupancy.spec
        return m.MapMsg(stamp=msg.stamp, name="indoor_square",
                        image_png=encode_png(self.occupancy.image), resolution_m=spec.resolution_m,
                        origin_x_m=spec.origin_x_m, origin_y_m=spec.origin_y_m)

    def submit(self, fn, *args) -> Future:
        future: Future = Future()
        future.set_result(fn(*args))
        return future


@pytest.fixture(scope="module")
def indoor() -> OccupancyMap:
    return build_map(load_world("indoor_square"))


def _box_world(occupancy: OccupancyMap) -> np.ndarray:
    x, y = BOX_XY
    box = [(x - BOX_HALF, y - BOX_HALF), (x + BOX_HALF, y - BOX_HALF),
           (x + BOX_HALF, y + BOX_HALF), (x - BOX_HALF, y + BOX_HALF)]
    return occupancy.occupied | polygon_mask(occupancy.spec, box)


class Fixture:
    def __init__(self, occupancy: OccupancyMap) -> None:
        self.occupancy = occupancy
        self.loop = Loop(NavigationCore(NavigationConfig(), FakePorts(occupancy)))
        self.t = 0.0

    def tick(self, world: np.ndarray, xy: tuple[float, float], *, goal: m.Goal | None = None,
             status: m.GoalStatus | None = None, pose_error_xy: tuple[float, float] = (0, 0),
             dt_s: float = 1.1) -> list[m.NavPath]:
        """One scan of ``world`` from ``xy`` (the pose reported off by ``pose_error_xy``)."""
        self.t += dt_s
        hits, _ = lidar_returns(world, self.occupancy.spec, xy, n_beams=1440)
        believed = (xy[0] + pose_error_xy[0], xy[1] + pose_error_xy[1])
        points = (hits - believed).astype(np.float32)
        self.loop.offer("pose", m.PoseEstimate(stamp=self.t, x_m=believed[0], y_m=believed[1],
                                               covariance=np.zeros((3, 3))))
        if goal is not None:
            self.loop.offer("goal", goal)
        if status is not None:
            self.loop.offer("goal_status", status)
        self.loop.offer("cloud2d", m.Cloud2D(stamp=self.t, points=points))
        out = self.loop.tick() or []
        return [msg for name, msg in out if name == "nav_path"]


def _goal(goal_id: str, xy: tuple[float, float]) -> m.Goal:
    return m.Goal(stamp=0.0, goal_id=goal_id, x_m=xy[0], y_m=xy[1], prev_x_m=START[0],
                  prev_y_m=START[1])


def _clearance_to_box_m(path: np.ndarray) -> float:
    """Least distance from the path (sampled every cm) to the box's edge."""
    samples = np.concatenate([np.linspace(a, b, max(2, int(np.hypot(*(b - a)) * 100)))
                              for a, b in zip(path[:-1], path[1:], strict=True)])
    d = np.maximum(np.abs(samples - BOX_XY) - BOX_HALF, 0.0)
    return float(np.hypot(d[:, 0], d[:, 1]).min())


def test_a_box_that_appears_on_the_line_bends_the_path_round_it(indoor):
    fx = Fixture(indoor)
    fx.tick(indoor.occupied, START)  # the map is asked for, the costmap built
    assert fx.tick(indoor.occupied, START, goal=_goal("g1", FAR)) == []  # the line is free
    paths = fx.tick(_box_world(indoor), START)  # the box appears: the line is blocked
    assert len(paths) == 1
    path = paths[0]
    assert path.goal_id == "g1" and path.status is m.PlanStatus.OK and path.revision == 1
    assert len(path.path_xy_m) > 2, "a path round the box bends"
    assert np.allclose(path.path_xy_m[0], START) and np.allclose(path.path_xy_m[-1], FAR)
    # the footprint's inscribed radius (0.40 m) clear of the box, with the cells' rounding
    assert _clearance_to_box_m(path.path_xy_m) >= 0.40 - 0.05
    # the robot on its way round: the planned path is not blocked, nothing more is said
    assert fx.tick(_box_world(indoor), tuple(path.path_xy_m[1])) == []


def test_a_goal_in_the_box_is_blocked_at_once_and_the_local_planner_ends_it_in_obstacle(indoor):
    fx = Fixture(indoor)
    fx.tick(_box_world(indoor), START)
    paths = fx.tick(_box_world(indoor), START, goal=_goal("g2", BOX_XY))
    assert [(p.goal_id, p.status) for p in paths] == [("g2", m.PlanStatus.BLOCKED)]
    assert fx.tick(_box_world(indoor), START) == [], "said once"
    # a goal behind the box, beyond what the robot sees of it, gets BLOCKED once it is seen
    behind = (BOX_XY[0] + 0.25, BOX_XY[1])
    assert fx.tick(_box_world(indoor), START, goal=_goal("g4", behind))[0].status is \
        m.PlanStatus.OK
    assert [p.status for p in fx.tick(_box_world(indoor), (3.0, 1.6))] == [m.PlanStatus.BLOCKED]
    runner = GoalRunner("dwa", forward_only=False)
    state = RobotState(*START, 0.0)
    runner.offer(_goal("g2", BOX_XY), 0.0, state)
    runner.take_path(paths[0])
    _, status = runner.step(0.05, state, np.zeros((0, 2), np.float32))
    assert status is not None and status.goal_id == "g2"
    assert status.state == m.GoalState.ABORTED.value
    assert status.failure is m.GoalFailure.IN_OBSTACLE


def test_a_goal_beside_a_wall_seen_through_a_pose_error_is_not_refused(indoor):
    """The wall lanes' and the lanes' ends lie within the inflation of the walls; the walls seen
    3 cm off (AMCL's error) mark nothing, so no goal there is refused or detoured."""
    fx = Fixture(indoor)
    fx.tick(indoor.occupied, START)
    near_wall = (1.5, 0.45)  # the south wall's inner face is y = 0
    spec = indoor.spec
    row, col = spec.world_to_index(*near_wall)
    wall_row = min(r for r in range(row, spec.height) if indoor.occupied[r, col])
    assert math.isclose((wall_row - row) * spec.resolution_m, 0.45, abs_tol=0.03)
    for _ in range(3):
        assert fx.tick(indoor.occupied, (1.5, 1.2), goal=_goal("g3", near_wall),
                       pose_error_xy=(0.03, -0.03)) == []


def test_a_wall_lane_goal_is_not_planned(indoor):
    fx = Fixture(indoor)
    fx.tick(_box_world(indoor), START)
    lane = m.Goal(stamp=0.0, goal_id="lane", x_m=FAR[0], y_m=FAR[1], prev_x_m=START[0],
                  prev_y_m=START[1], straight=True)
    assert fx.tick(_box_world(indoor), START, goal=lane) == []


def test_continuous_execution_the_waypoint_the_planner_moved_on_to_is_planned(indoor):
    """With a window of waypoints ahead, the planner reports the next one ACTIVE as it passes
    the goal; that one becomes the goal navigation plans for (not the earlier, stale ones)."""
    fx = Fixture(indoor)
    fx.tick(indoor.occupied, START)
    goal = m.Goal(stamp=0.0, goal_id="w0", x_m=1.5, y_m=2.5, prev_x_m=START[0], prev_y_m=START[1],
                  pass_through=True, ahead=[m.AheadWaypoint(goal_id="w1", x_m=FAR[0], y_m=FAR[1])])
    assert fx.tick(indoor.occupied, START, goal=goal) == []
    done = m.GoalStatus(stamp=fx.t, goal_id="w0", state=m.GoalState.SUCCEEDED.value)
    assert fx.tick(indoor.occupied, (1.5, 2.5), status=done) == []
    moved_on = m.GoalStatus(stamp=fx.t, goal_id="w1", state=m.GoalState.ACTIVE.value)
    paths = fx.tick(_box_world(indoor), (1.5, 2.5), status=moved_on)
    assert [(p.goal_id, p.status) for p in paths] == [("w1", m.PlanStatus.OK)]
    stale = m.GoalStatus(stamp=fx.t, goal_id="w0", state=m.GoalState.ACTIVE.value)
    assert fx.tick(_box_world(indoor), (1.5, 2.5), status=stale) == []
    assert fx.loop.core.active.goal_id == "w1"
