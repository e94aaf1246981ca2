"""Virtual boundary: the area's edge ray-cast into a scan, merged with the real cloud, and the
robot kept inside the area in closed loop (and leaving it when the boundary is off)."""

import math

import numpy as np
import pytest
from local_planner_sim import move, to_base

from common import messages as m
from common.grid import GridSpec, encode_png
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.local_planner.virtual_boundary import (
    AreaBoundary,
    VirtualBoundary,
    VirtualScan,
    merge_with_cloud,
)

SPEC = GridSpec(0.05, 0.0, 0.0, 200, 200)  # 10 m × 10 m


def _area(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    x, y = SPEC.cell_to_world(*np.indices((SPEC.height, SPEC.width)))
    return (x > x0) & (x < x1) & (y > y0) & (y < y1)


AREA = _area(2.0, 2.0, 8.0, 8.0)


def _range_at(scan: VirtualScan, base_angle: float) -> float:
    diff = np.angle(np.exp(1j * (scan.angles_rad - base_angle)))
    return float(scan.ranges_m[np.argmin(np.abs(diff))])


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_ranges_reach_the_area_edge_in_the_base_frame(yaw):
    scan = VirtualBoundary(AREA, SPEC).scan(3.0, 4.0, yaw)
    assert not scan.outside
    # World directions east (to x = 8: 5 m, beyond nothing), west (1 m), south (2 m), north (4 m).
    assert _range_at(scan, -yaw + math.pi) == pytest.approx(1.0, abs=0.05)
    assert _range_at(scan, -yaw - math.pi / 2) == pytest.approx(2.0, abs=0.05)
    assert _range_at(scan, -yaw + math.pi / 2) == pytest.approx(4.0, abs=0.05)
    diagonal = _range_at(scan, -yaw + math.atan2(-2.0, -1.0))  # towards the corner (2, 2)
    assert diagonal == pytest.approx(math.hypot(1.0, 2.0), abs=0.08)


def test_beyond_range_and_off_grid():
    everywhere = np.ones((SPEC.height, SPEC.width), bool)
    scan = VirtualBoundary(everywhere, SPEC).scan(1.0, 5.0, 0.0)
    assert _range_at(scan, math.pi) == pytest.approx(1.0, abs=0.05)  # the grid's edge is an edge
    assert math.isinf(_range_at(scan, 0.0))  # 9 m east: beyond the 5 m range


def test_centre_outside_the_area_suspends_the_boundary():
    scan = VirtualBoundary(AREA, SPEC).scan(1.0, 1.0, 0.0)
    assert scan.outside and scan.points().size == 0


def test_merge_keeps_the_nearer_of_real_and_virtual_and_frees_the_footprint():
    scan = VirtualBoundary(AREA, SPEC).scan(3.0, 4.0, 0.0)
    wall = np.array([[-0.6, y] for y in np.linspace(-0.3, 0.3, 121)], np.float32)  # nearer, west
    merged = merge_with_cloud(scan, wall)
    west = merged[(merged[:, 0] < 0) & (np.abs(merged[:, 1]) < 0.25)]
    assert west[:, 0].max() == pytest.approx(-0.6) and (west[:, 0] > -0.7).all()
    south = merged[(merged[:, 1] < -1.5) & (np.abs(merged[:, 0]) < 0.2)]
    assert south.size and np.allclose(south[:, 1], -2.0, atol=0.05)  # virtual where real is far
    # Overlapping the edge: the returns under the body are dropped, the rest stay.
    over = VirtualBoundary(AREA, SPEC).scan(2.2, 5.0, 0.0)
    points = merge_with_cloud(over, np.zeros((0, 2), np.float32))
    assert not ((np.abs(points[:, 0]) <= 0.42) & (np.abs(points[:, 1]) <= 0.44)).any()
    assert (points[:, 0] > 0).any()


def _area_msg(mask: np.ndarray, *, on: bool = True, mission: str = "m1") -> m.AreaOfInterest:
    return m.AreaOfInterest(stamp=0.0, mission_id=mission, region_png=encode_png(mask),
                            resolution_m=SPEC.resolution_m, virtual_boundary=on)


def test_area_boundary_keeps_the_last_good_area_and_obeys_the_switch():
    boundary = AreaBoundary()
    assert not boundary.enabled and boundary.admits(9.5, 9.5)
    assert boundary.update(_area_msg(AREA)) is None and boundary.enabled
    assert not boundary.admits(9.5, 9.5) and boundary.admits(5.0, 5.0)
    error = boundary.update(m.AreaOfInterest(stamp=1.0, mission_id="bad", region_png=b"not a png"))
    assert error and "bad" in error
    assert boundary.enabled and boundary.mission_id == "m1"  # the previous area stays in force
    assert boundary.update(_area_msg(np.zeros_like(AREA), mission="empty"))  # no inside cell
    assert boundary.update(_area_msg(AREA, on=False, mission="m2")) is None
    assert not boundary.enabled and boundary.admits(9.5, 9.5)
    assert not AreaBoundary(enabled=False).enabled


def _drive_towards_edge(boundary_on: bool) -> float:
    """DWA toward a goal whose footprint would cross the area's east edge (x = 8 m); returns the
    largest x any footprint corner reached."""
    boundary = AreaBoundary()
    boundary.update(_area_msg(AREA, on=boundary_on))
    runner = GoalRunner("dwa", forward_only=False)
    far_walls = np.array([[x, y] for x in (-5.0, 15.0) for y in np.linspace(-5, 15, 200)],
                         np.float32)  # real obstacles far away
    state = RobotState(5.0, 5.0, 0.0)
    runner.offer(m.Goal(stamp=0.0, goal_id="g", x_m=7.9, y_m=5.0, tolerance_m=0.1,
                        timeout_s=30.0), 0.0, state)
    corners = np.array([[0.4, 0.42], [0.4, -0.42], [-0.4, 0.42], [-0.4, -0.42]])
    max_x = -math.inf
    for k in range(600):
        points, _ = boundary.apply(state.x_m, state.y_m, state.yaw_rad, to_base(far_walls, state))
        command, status = runner.step(0.05 * k, state, points)
        if status is not None:
            break
        state = move(state, command)
        c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
        max_x = max(max_x, float((state.x_m + c * corners[:, 0] - s * corners[:, 1]).max()))
    return max_x


def test_the_robot_stays_inside_the_area_only_with_the_boundary_on():
    assert _drive_towards_edge(boundary_on=True) <= 8.02
    assert _drive_towards_edge(boundary_on=False) > 8.2
