"""Teleport (the kidnapped robot): the body moves, odometry does not notice, bad poses are refused
with a typed error and leave the robot where it was."""

import math

import pytest
from simkit import open_world, run, simulator

from services.sim.simulator import ObstacleError
from services.sim.world import Obstacle


@pytest.fixture
def sim():
    world = open_world(obstacles=(Obstacle("box", 4.0, 0.0, 0.0, (1.0, 1.0, 1.0)),))
    s = simulator(world)
    yield s
    s.close()


def test_teleport_moves_the_body_but_not_odometry(sim):
    run(sim, 0.5, 0.0, 1.0)
    odom_before = sim.odom
    sim.teleport(-3.0, 2.0, 1.0)
    x, y, yaw = sim.physics.pose()
    assert (x, y) == pytest.approx((-3.0, 2.0), abs=1e-6) and yaw == pytest.approx(1.0, abs=1e-6)
    assert (sim.odom.x_m, sim.odom.y_m, sim.odom.yaw_rad) == (
        odom_before.x_m, odom_before.y_m, odom_before.yaw_rad)
    tick = sim.tick()  # the wheels keep their speed: the robot drives on from the new pose
    gt = tick.messages["ground_truth"]
    assert gt.x_m - x == pytest.approx(0.5 * math.cos(1.0) * 0.02, abs=2e-3)
    assert gt.y_m - y == pytest.approx(0.5 * math.sin(1.0) * 0.02, abs=2e-3)
    assert gt.collisions == 0


@pytest.mark.parametrize(("pose", "code"), [
    ((math.nan, 0.0, 0.0), "INVALID_REQUEST"),
    ((0.0, 0.0, math.inf), "INVALID_REQUEST"),
    ((99.0, 0.0, 0.0), "INVALID_REQUEST"),  # outside the world's bounds
    ((4.0, 0.0, 0.0), "IN_OBSTACLE"),  # inside the box
    ((3.2, 0.0, 0.0), "IN_OBSTACLE"),  # the body (0.8 m long) would overlap the box's face
])
def test_teleport_refuses_bad_poses_and_keeps_the_robot(sim, pose, code):
    run(sim, 0.0, 0.0, 0.1)
    before = sim.physics.pose()
    with pytest.raises(ObstacleError) as err:
        sim.teleport(*pose)
    assert err.value.code == code and str(err.value)
    assert sim.physics.pose() == pytest.approx(before, abs=1e-9)
    run(sim, 0.0, 0.0, 0.1)  # still ticks
    assert sim.physics.collisions == 0


def test_teleport_next_to_an_obstacle_is_allowed(sim):
    sim.teleport(2.9, 0.0, 0.0)  # front face 0.4 m ahead, box face at 3.5 m: 0.2 m clear
    assert sim.physics.pose()[0] == pytest.approx(2.9, abs=1e-6)
    lidar = sim.scan()
    assert lidar.points.shape[0] > 0
