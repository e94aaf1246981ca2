"""pybullet physics of a Panther-class skid-steer in a world: bodies, velocity control with limits,
contacts and collision counting, wheel odometry with yaw slip. No bus, no wall clock.

Drive model (walking-skeleton level): the body is a box with ground friction; each physics step
the commanded (v, ω), clipped to the velocity and acceleration limits, is applied as the body's
planar velocity, and the solver keeps it out of walls. Collisions are contact onsets between the
body and any non-ground body. Odometry integrates the body's measured velocity with a yaw-scale
error (skid slip) and small multiplicative noise, as a driver that trusts its wheels would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from common.robot import RobotGeometry
from services.sim.world import Obstacle, World


@dataclass(frozen=True)
class Limits:
    max_speed_mps: float
    max_turn_radps: float
    max_accel_mps2: float
    max_turn_accel_radps2: float


@dataclass
class OdomState:
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    v_mps: float = 0.0
    w_radps: float = 0.0


class Physics:
    """One pybullet DIRECT client holding the world, the robot and the unmapped obstacles."""

    def __init__(self, world: World, robot: RobotGeometry, limits: Limits, *, dt_s: float,
                 rng: np.random.Generator, yaw_slip: float, odom_noise: float) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.robot_geometry = robot
        self.limits = limits
        self.dt_s = dt_s
        self.rng = rng
        self.yaw_slip = yaw_slip
        self.odom_noise = odom_noise
        pb.setGravity(0, 0, -9.81, physicsClientId=self.client)
        pb.setTimeStep(dt_s, physicsClientId=self.client)
        self.ground = self._ground()
        self.static_ids = [self.add_obstacle(o) for o in world.obstacles]
        self.extra: dict[str, int] = {}
        self.robot = self._robot(world.start)
        self.cmd = (0.0, 0.0)
        self.vel = (0.0, 0.0)
        self.collisions = 0
        self.in_contact = False
        self.odom = OdomState()

    # --- construction ----------------------------------------------------------------------------

    def _ground(self) -> int:
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=self.client)
        body = pb.createMultiBody(0, shape, physicsClientId=self.client)
        pb.changeDynamics(body, -1, lateralFriction=0.8, physicsClientId=self.client)
        return body

    def add_obstacle(self, o: Obstacle) -> int:
        if o.shape == "cylinder":
            r, h = o.size_m[0], o.size_m[1]
            shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h,
                                            physicsClientId=self.client)
            z = h / 2
        else:
            sx, sy, sz = o.size_m[:3]
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2],
                                            physicsClientId=self.client)
            z = sz / 2
        orn = pb.getQuaternionFromEuler([0, 0, o.yaw_rad])
        return pb.createMultiBody(0, shape, basePosition=[o.x_m, o.y_m, z],
                                  baseOrientation=orn, physicsClientId=self.client)

    def remove_body(self, body: int) -> None:
        pb.removeBody(body, physicsClientId=self.client)

    def _robot(self, start: tuple[float, float, float]) -> int:
        g = self.robot_geometry
        clearance = 0.02
        half_h = (g.body_height_m - clearance) / 2
        body = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[g.length_m / 2, g.width_m / 2, half_h],
                                       physicsClientId=self.client)
        mount_h = g.lidar_xyz_m[2] - g.body_height_m - 0.04
        mount = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=0.04, height=mount_h,
                                        physicsClientId=self.client)
        base_z = clearance + half_h
        robot = pb.createMultiBody(
            baseMass=55.0, baseCollisionShapeIndex=body,
            basePosition=[start[0], start[1], base_z],
            baseOrientation=pb.getQuaternionFromEuler([0, 0, start[2]]),
            linkMasses=[0.5], linkCollisionShapeIndices=[mount], linkVisualShapeIndices=[-1],
            linkPositions=[[g.lidar_xyz_m[0], g.lidar_xyz_m[1], half_h + mount_h / 2]],
            linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
            linkJointTypes=[pb.JOINT_FIXED], linkJointAxis=[[0, 0, 1]],
            physicsClientId=self.client)
        pb.changeDynamics(robot, -1, lateralFriction=0.0, physicsClientId=self.client)
        self.base_z = base_z
        return robot

    # --- stepping --------------------------------------------------------------------------------

    def set_command(self, v_mps: float, w_radps: float) -> None:
        lim = self.limits
        self.cmd = (float(np.clip(v_mps, -lim.max_speed_mps, lim.max_speed_mps)),
                    float(np.clip(w_radps, -lim.max_turn_radps, lim.max_turn_radps)))

    def step(self) -> None:
        """Advance one physics step: ramp toward the command, apply it, integrate odometry."""
        lim, dt = self.limits, self.dt_s
        v = _ramp(self.vel[0], self.cmd[0], lim.max_accel_mps2 * dt)
        w = _ramp(self.vel[1], self.cmd[1], lim.max_turn_accel_radps2 * dt)
        self.vel = (v, w)
        x, y, yaw = self.pose()
        lin, _ = pb.getBaseVelocity(self.robot, physicsClientId=self.client)
        pb.resetBaseVelocity(self.robot, [v * math.cos(yaw), v * math.sin(yaw), min(lin[2], 0.0)],
                             [0, 0, w], physicsClientId=self.client)
        pb.stepSimulation(physicsClientId=self.client)
        self._keep_upright()
        self._update_contacts()
        self._integrate_odometry(yaw)

    def _keep_upright(self) -> None:
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        yaw = pb.getEulerFromQuaternion(orn)[2]
        pb.resetBasePositionAndOrientation(self.robot, [pos[0], pos[1], self.base_z],
                                           pb.getQuaternionFromEuler([0, 0, yaw]),
                                           physicsClientId=self.client)

    def _update_contacts(self) -> None:
        touching = any(c[2] != self.ground for c in
                       pb.getContactPoints(bodyA=self.robot, physicsClientId=self.client))
        if touching and not self.in_contact:
            self.collisions += 1
        self.in_contact = touching

    def _integrate_odometry(self, yaw_before: float) -> None:
        x, y, yaw = self.pose()
        lin, ang = pb.getBaseVelocity(self.robot, physicsClientId=self.client)
        v_true = lin[0] * math.cos(yaw) + lin[1] * math.sin(yaw)
        dyaw_true = math.atan2(math.sin(yaw - yaw_before), math.cos(yaw - yaw_before))
        noise = self.rng.normal(0.0, self.odom_noise, 2)
        ds = v_true * self.dt_s * (1 + noise[0])
        dyaw = dyaw_true * (1 + self.yaw_slip + noise[1])
        o = self.odom
        o.x_m += ds * math.cos(o.yaw_rad + dyaw / 2)
        o.y_m += ds * math.sin(o.yaw_rad + dyaw / 2)
        o.yaw_rad = math.atan2(math.sin(o.yaw_rad + dyaw), math.cos(o.yaw_rad + dyaw))
        o.v_mps, o.w_radps = ds / self.dt_s, dyaw / self.dt_s

    def pose(self) -> tuple[float, float, float]:
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        return pos[0], pos[1], pb.getEulerFromQuaternion(orn)[2]

    def close(self) -> None:
        pb.disconnect(physicsClientId=self.client)


def _ramp(current: float, target: float, max_delta: float) -> float:
    return current + float(np.clip(target - current, -max_delta, max_delta))
