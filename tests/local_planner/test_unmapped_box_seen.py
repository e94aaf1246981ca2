"""Table 5.5's unmapped box beside a lane of continuous execution, with the obstacles the local
planner really gets: each cycle's cloud is a synthetic OS0 revolution (``bench.fixtures.perception``:
the room, the box and the robot's own body) through the perception chain
(``services.perception.pipeline.process``), at the lidar's 10 Hz and held in between.

The grid_tsp lane at x = 2.48 runs south through the box (x 2.7-3.3, y 2.7-3.3): the robot's
east side would overlap it by 0.2 m, so it has to swing west round the box's corner. In a
mission (covnav demo --scenario table_5_5 --algorithm grid_tsp --execution continuous) it came
within 1 cm of the corner, where perception's box filter (5 cm round the body at every height)
dropped the box from the cloud, and then turned into it; and a voxel centroid put the corner up
to 2 cm into the box, more than the planners' margins."""

from __future__ import annotations

import math

import numpy as np
from local_planner_sim import box_points, drive_plan, room_arc_room, room_points, to_base

from bench.fixtures.perception import Box3D, cast_rays, os0_ray_directions, robot_boxes
from services.executive.config import ExecutiveConfig
from services.local_planner.footprint import Footprint, pose_clearances_m
from services.local_planner.goals import GoalRunner
from services.local_planner.motion import RobotState
from services.perception.filters import SensorMount
from services.perception.pipeline import PerceptionConfig, process

MOUNT = SensorMount(x_m=0.0, y_m=0.0, z_m=0.55, yaw_rad=0.0)
BOX = Box3D((2.7, 2.7, 0.0), (3.3, 3.3, 0.6))
WORLD = (Box3D((-0.2, -0.2, 0.0), (0.0, 6.2, 1.2)), Box3D((6.0, -0.2, 0.0), (6.2, 6.2, 1.2)),
         Box3D((0.0, -0.2, 0.0), (6.0, 0.0, 1.2)), Box3D((0.0, 6.0, 0.0), (6.0, 6.2, 1.2)), BOX)
BOX_OUTLINE = box_points(3.0, 3.0, 0.6, 0.6, spacing_m=0.01)
# the lane before, along and after the box, as grid_tsp planned it, with its ends
PLAN = np.array([(1.93, 4.83, 0.0), (2.48, 4.83, -1.57), (2.48, 3.95, -1.57), (2.48, 3.08, -1.57),
                 (2.48, 2.2, -1.57), (2.48, 1.33, -1.57), (3.03, 1.33, 0.0)])


class Lidar:
    """A 32 x 512 revolution every other cycle (10 Hz), through perception; held in between."""

    def __init__(self, cfg: PerceptionConfig) -> None:
        self.cfg = cfg
        self.dirs, _ = os0_ray_directions(n_rings=32, n_columns=512)
        self.rng = np.random.default_rng(3)
        self.self_m = cast_rays(np.array([MOUNT.x_m, MOUNT.y_m, MOUNT.z_m]), self.dirs,
                                boxes=robot_boxes(mount=MOUNT), with_ground=False)
        self.cloud = np.zeros((0, 2), np.float32)

    def __call__(self, state: RobotState, tick: int) -> np.ndarray:
        if tick % 2 == 0:
            c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
            world_dirs = self.dirs @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
            origin = np.array([state.x_m, state.y_m, MOUNT.z_m])
            t_m = np.minimum(self.self_m, cast_rays(origin, world_dirs, boxes=WORLD,
                                                    with_ground=True))
            t_m = t_m + self.rng.normal(0.0, 0.015, t_m.shape)
            points = (self.dirs * np.where(np.isfinite(t_m), t_m, np.nan)[:, None])
            self.cloud = process(points.astype(np.float32), sensor_in_base=MOUNT,
                                 cfg=self.cfg).cloud2d_m
        return self.cloud


def box_clearance_m(state: RobotState) -> float:
    """The real rectangle's clearance to the box (negative: overlapping)."""
    base = to_base(BOX_OUTLINE, state)
    return float(pose_clearances_m(base, np.zeros((1, 3)), footprint=Footprint(), cap_m=10.0)[0])


def test_the_route_swings_round_the_box_without_touching_it():
    runner = GoalRunner("dwa", forward_only=False)
    run = drive_plan(runner, PLAN, room_points(), start=RobotState(1.93, 4.83, 0.0),
                     cfg=ExecutiveConfig(execution="continuous"), max_time_s=120.0,
                     turning=room_arc_room(), sense=Lidar(PerceptionConfig()))
    # before: the box's corner left the cloud within 5 cm of the body, and the robot, turning
    # back toward the lane once the waypoint in the box was given up, overlapped it by 2 cm
    assert min(box_clearance_m(s) for s in run.states) > 0.0
    # the waypoint in the box fails; the route goes on round it, to the lane's end and beyond
    assert [run.results[k].state for k in range(len(PLAN))] == \
        ["succeeded"] * 3 + ["aborted"] + ["succeeded"] * 3
