"""pybullet physics of a Panther-class skid-steer in a world: bodies, velocity control with limits,
contacts, collision counting, and the wheel motion that odometry (services/sim/odometry.py) reads.

Drive model — a velocity-controlled rigid body with real contacts, not friction-driven wheels.
The robot is one compound collision body (chassis, four wheels, lidar mast and plate); each
physics step the motors' velocity — the command, clipped to the speed limits and ramped at the
acceleration limits — is set as the body's planar velocity, minus any component that would push
into a touching obstacle, and Bullet's contact solver resolves what is left, so the robot slides
along walls and never passes through them. Why not wheels with friction: a skid-steer turns by
dragging its wheels sideways, and in Bullet the resulting slip depends on solver iterations,
contact stiffness and the one-point wheel contact, not on anything we could calibrate or document;
the issue asks for a slip of a known, configurable magnitude. So the wheel–ground skid lives in the
odometry model (the body turns ω, the wheels report ω·(1 + slip)), and pybullet does what it is
good at: body–obstacle contacts. Ground contact is not simulated (the floor is flat and the robot
is held level: z, roll and pitch fixed), which also keeps the lidar level for the analytic caster.

Collisions: an onset is counted when the body first touches a non-ground body (distance ≤ 0),
and released when it is clear by ``release_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from common.robot import RobotGeometry
from services.sim.lidar import RayMasks
from services.sim.world import Obstacle, World

STATIC_CHUNK = 16  # pybullet keeps at most 16 children per compound shape (silently drops more)


@dataclass(frozen=True)
class Limits:
    max_speed_mps: float = 2.0
    max_turn_radps: float = 1.5
    max_accel_mps2: float = 1.5
    max_turn_accel_radps2: float = 3.0


@dataclass(frozen=True)
class BodyParts:
    """Collision shapes of the robot, base frame (x fwd, y left, z up, origin on the ground)."""

    chassis_half_m: tuple[float, float, float] = (0.40, 0.29, 0.125)
    chassis_z_m: float = 0.225  # chassis from 0.10 to 0.35 m
    wheel_radius_m: float = 0.17
    wheel_width_m: float = 0.12
    wheel_xy_m: tuple[float, float] = (0.22, 0.36)  # outer wheel face at y = ±0.42 m
    mast_radius_m: float = 0.04
    plate_half_m: tuple[float, float, float] = (0.08, 0.08, 0.01)
    release_m: float = 0.005


class Physics:
    """One pybullet DIRECT client holding the world, the robot and the unmapped obstacles."""

    def __init__(self, world: World, robot: RobotGeometry, limits: Limits, *, dt_s: float,
                 parts: BodyParts | None = None, masks: RayMasks | None = None) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.geometry = robot
        self.limits = limits
        self.dt_s = dt_s
        self.parts = parts or BodyParts()
        self.masks = masks or RayMasks()
        pb.setGravity(0, 0, 0, physicsClientId=self.client)
        pb.setTimeStep(dt_s, physicsClientId=self.client)
        self.ground = self._ground()
        self.bodies: dict[int, Obstacle] = {}  # bodies added at run time
        scan_z = world.map_scan_height_m
        self.static_bodies = self._static_world(
            tuple(o for o in world.obstacles if o.shown_in_map(scan_z)))
        self.hidden_static_bodies = self._static_world(  # the world's obstacles the map lacks
            tuple(o for o in world.obstacles if not o.shown_in_map(scan_z)))
        self.robot = self._robot(world.start)
        self.footprint_shape = self._footprint_shape()
        self.cmd = (0.0, 0.0)
        self.wheel_vel = (0.0, 0.0)  # what the motors run: (v [m/s], ω [rad/s])
        self.collisions = 0
        self.in_contact = False

    # --- construction ----------------------------------------------------------------------------

    def _ground(self) -> int:
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=self.client)
        body = pb.createMultiBody(0, shape, physicsClientId=self.client)
        pb.setCollisionFilterGroupMask(body, -1, self.masks.ground, self.masks.world,
                                       physicsClientId=self.client)
        return body

    def _static_world(self, obstacles: tuple[Obstacle, ...]) -> list[int]:
        """The mapped world as few static bodies: every box in one triangle mesh (Bullet's BVH
        mesh steps in microseconds where hundreds of bodies or compounds cost milliseconds), the
        cylinders — exact shapes, few per world — in compounds of ``STATIC_CHUNK``."""
        boxes = [o for o in obstacles if o.shape == "box"]
        cylinders = tuple(o for o in obstacles if o.shape == "cylinder")
        bodies = [self._static_mesh(boxes)] if boxes else []
        bodies += [self._static_compound(cylinders[a:a + STATIC_CHUNK])
                   for a in range(0, len(cylinders), STATIC_CHUNK)]
        return bodies

    def _static_mesh(self, boxes: list[Obstacle]) -> int:
        vertices, indices = _box_mesh(boxes)
        shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=vertices, indices=indices,
                                        physicsClientId=self.client)
        return self._static_body(shape)

    def _static_body(self, shape: int) -> int:
        body = pb.createMultiBody(0, shape, useMaximalCoordinates=True,
                                  physicsClientId=self.client)
        pb.setCollisionFilterGroupMask(body, -1, self.masks.world, 0xFFFF,
                                       physicsClientId=self.client)
        return body

    def _static_compound(self, obstacles: tuple[Obstacle, ...]) -> int:
        shapes = [_shape_args(o) for o in obstacles]
        types, radii, halves, lengths, positions, orns = map(list, zip(*shapes, strict=True))
        compound = pb.createCollisionShapeArray(
            shapeTypes=types, radii=radii, halfExtents=halves, lengths=lengths,
            collisionFramePositions=positions, collisionFrameOrientations=orns,
            physicsClientId=self.client)
        return self._static_body(compound)

    def add_obstacle(self, o: Obstacle) -> int:
        if o.shape == "cylinder":
            shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=o.size_m[0],
                                            height=o.size_m[1], physicsClientId=self.client)
        else:
            half = [v / 2 for v in o.size_m[:3]]
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half,
                                            physicsClientId=self.client)
        body = pb.createMultiBody(0, shape, basePosition=[o.x_m, o.y_m, o.z_m + o.height_m / 2],
                                  baseOrientation=pb.getQuaternionFromEuler([0, 0, o.yaw_rad]),
                                  useMaximalCoordinates=True,  # a static rigid body: cheap
                                  physicsClientId=self.client)
        pb.setCollisionFilterGroupMask(body, -1, self.masks.world, 0xFFFF,
                                       physicsClientId=self.client)
        self.bodies[body] = o
        return body

    def move_body(self, body: int, o: Obstacle) -> None:
        """Put a run-time obstacle where ``o`` says (a kinematic move: a walker's next step)."""
        pb.resetBasePositionAndOrientation(
            body, [o.x_m, o.y_m, o.z_m + o.height_m / 2],
            pb.getQuaternionFromEuler([0, 0, o.yaw_rad]), physicsClientId=self.client)
        self.bodies[body] = o

    def remove_body(self, body: int) -> None:
        self.bodies.pop(body, None)
        pb.removeBody(body, physicsClientId=self.client)

    def _robot(self, start: tuple[float, float, float]) -> int:
        p, lidar = self.parts, self.geometry.lidar_xyz_m
        wx, wy = p.wheel_xy_m
        mast_h = lidar[2] - 2 * p.plate_half_m[2] - (p.chassis_z_m + p.chassis_half_m[2]) - 0.04
        mast_z = p.chassis_z_m + p.chassis_half_m[2] + mast_h / 2
        plate_z = mast_z + mast_h / 2 + p.plate_half_m[2]
        wheel_orn = pb.getQuaternionFromEuler([math.pi / 2, 0, 0])
        shapes: list[tuple] = [(pb.GEOM_BOX, 0, p.chassis_half_m, 0, (0, 0, p.chassis_z_m), (0, 0, 0, 1))]
        shapes += [(pb.GEOM_CYLINDER, p.wheel_radius_m, (0, 0, 0), p.wheel_width_m,
                    (sx * wx, sy * wy, p.wheel_radius_m), wheel_orn)
                   for sx in (1, -1) for sy in (1, -1)]
        shapes += [(pb.GEOM_CYLINDER, p.mast_radius_m, (0, 0, 0), mast_h,
                    (lidar[0], lidar[1], mast_z), (0, 0, 0, 1)),
                   (pb.GEOM_BOX, 0, p.plate_half_m, 0, (lidar[0], lidar[1], plate_z), (0, 0, 0, 1))]
        types, radii, halves, lengths, positions, orns = map(list, zip(*shapes, strict=True))
        compound = pb.createCollisionShapeArray(
            shapeTypes=types, radii=radii, halfExtents=halves, lengths=lengths,
            collisionFramePositions=positions, collisionFrameOrientations=orns,
            physicsClientId=self.client)
        robot = pb.createMultiBody(55.0, compound, basePosition=[start[0], start[1], 0.0],
                                   baseOrientation=pb.getQuaternionFromEuler([0, 0, start[2]]),
                                   physicsClientId=self.client)
        pb.changeDynamics(robot, -1, lateralFriction=0.3, restitution=0.0, linearDamping=0.0,
                          angularDamping=0.0, physicsClientId=self.client)
        pb.setCollisionFilterGroupMask(robot, -1, self.masks.robot, self.masks.world,
                                       physicsClientId=self.client)
        return robot

    def _footprint_shape(self) -> int:
        """The robot's footprint rectangle as a prism up to the lidar's height: what clearance is
        measured from (a query shape only, in no body, so it never collides)."""
        half = (self.geometry.length_m / 2, self.geometry.width_m / 2,
                self.geometry.lidar_xyz_m[2] / 2)
        return pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=self.client)

    def clearance_m(self, bodies: list[int], range_m: float) -> float:
        """Smallest distance between the robot's footprint prism and ``bodies`` (0 when touching
        or overlapping), ``range_m`` when none is nearer than that."""
        x, y, yaw = self.pose()
        position = [x, y, self.geometry.lidar_xyz_m[2] / 2]
        orientation = pb.getQuaternionFromEuler([0, 0, yaw])
        nearest = range_m
        for body in bodies:
            points = pb.getClosestPoints(
                bodyA=-1, bodyB=body, distance=range_m, collisionShapeA=self.footprint_shape,
                collisionShapePositionA=position, collisionShapeOrientationA=orientation,
                physicsClientId=self.client)
            nearest = min([nearest] + [max(0.0, p[8]) for p in points])
        return nearest

    # --- stepping --------------------------------------------------------------------------------

    def set_command(self, v_mps: float, w_radps: float) -> None:
        lim = self.limits
        self.cmd = (_clip(v_mps, lim.max_speed_mps), _clip(w_radps, lim.max_turn_radps))

    def step(self) -> tuple[float, float]:
        """Advance one physics step; returns the wheels' (forward travel [m], rotation [rad])."""
        lim, dt = self.limits, self.dt_s
        v = _ramp(self.wheel_vel[0], self.cmd[0], lim.max_accel_mps2 * dt)
        w = _ramp(self.wheel_vel[1], self.cmd[1], lim.max_turn_accel_radps2 * dt)
        self.wheel_vel = (v, w)
        x, y, yaw = self.pose()
        lin, ang = self._unblocked(np.array([v * math.cos(yaw), v * math.sin(yaw), 0.0]), w)
        pb.resetBaseVelocity(self.robot, lin.tolist(), [0.0, 0.0, ang], physicsClientId=self.client)
        pb.stepSimulation(physicsClientId=self.client)
        self._keep_level()
        self._update_contacts()
        return v * dt, w * dt

    def _unblocked(self, lin: np.ndarray, w: float) -> tuple[np.ndarray, float]:
        """Drop the part of the linear velocity that pushes into obstacles the body touches (a
        rotation into a wall is left to the solver, which pushes the body off it, as a skidding
        base does)."""
        for c in pb.getContactPoints(bodyA=self.robot, physicsClientId=self.client):
            if c[8] > self.parts.release_m:
                continue
            normal = np.array(c[7])  # on B, pointing from the obstacle towards the robot
            normal[2] = 0.0
            into = float(np.dot(lin, normal))
            if into < 0:
                lin = lin - into * normal
        return lin, w

    def _keep_level(self) -> None:
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        yaw = pb.getEulerFromQuaternion(orn)[2]
        pb.resetBasePositionAndOrientation(self.robot, [pos[0], pos[1], 0.0],
                                           pb.getQuaternionFromEuler([0, 0, yaw]),
                                           physicsClientId=self.client)

    def _update_contacts(self) -> None:
        distances = self._contact_distances()
        touching = any(d <= 0.0 for d in distances)
        clear = all(d > self.parts.release_m for d in distances)
        if touching and not self.in_contact:
            self.collisions += 1
        self.in_contact = touching or (self.in_contact and not clear)

    def teleport(self, x_m: float, y_m: float, yaw_rad: float) -> bool:
        """Put the base at (x, y, yaw), keeping the wheels' velocities (the wheels do not notice,
        so odometry does not either). Refused, with the body left where it was, when the body
        would overlap an obstacle there; returns whether it moved."""
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        pb.resetBasePositionAndOrientation(self.robot, [x_m, y_m, 0.0],
                                           pb.getQuaternionFromEuler([0, 0, yaw_rad]),
                                           physicsClientId=self.client)
        pb.performCollisionDetection(physicsClientId=self.client)
        if any(d <= 0.0 for d in self._contact_distances()):
            pb.resetBasePositionAndOrientation(self.robot, pos, orn, physicsClientId=self.client)
            pb.performCollisionDetection(physicsClientId=self.client)
            return False
        self.in_contact = False
        return True

    def restore(self, pose: tuple[float, float, float], wheel_vel: tuple[float, float], *,
                collisions: int, in_contact: bool) -> None:
        """Put the base back as a checkpoint had it: at ``pose`` (x, y, yaw; no overlap check, it
        stood there touching what it touched), the motors running ``wheel_vel`` (v, ω), the
        collision count and contact state as they were."""
        x, y, yaw = pose
        pb.resetBasePositionAndOrientation(self.robot, [x, y, 0.0],
                                           pb.getQuaternionFromEuler([0, 0, yaw]),
                                           physicsClientId=self.client)
        pb.performCollisionDetection(physicsClientId=self.client)
        self.wheel_vel = wheel_vel
        self.collisions = collisions
        self.in_contact = in_contact

    def pose(self) -> tuple[float, float, float]:
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        return pos[0], pos[1], pb.getEulerFromQuaternion(orn)[2]

    def sensor_pose(self) -> tuple[np.ndarray, float]:
        """Map-frame lidar origin and heading (the sensor is level, yawed with the base)."""
        x, y, yaw = self.pose()
        lx, ly, lz = self.geometry.lidar_xyz_m
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x + c * lx - s * ly, y + s * lx + c * ly, lz]), yaw

    def penetration_m(self) -> float:
        """Deepest current penetration into any obstacle (0 when clear)."""
        return max([0.0] + [-d for d in self._contact_distances()])

    def _contact_distances(self) -> list[float]:
        return [c[8] for c in pb.getContactPoints(bodyA=self.robot, physicsClientId=self.client)]

    def close(self) -> None:
        pb.disconnect(physicsClientId=self.client)


_BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5)
                         for sz in (-0.5, 0.5)])
_BOX_TRIANGLES = np.array([(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
                           (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)])


def _box_mesh(boxes: list[Obstacle]) -> tuple[list[list[float]], list[int]]:
    """Vertices and triangle indices of yawed boxes (8 corners, 12 triangles each)."""
    vertices, indices = [], []
    for k, o in enumerate(boxes):
        c, s = math.cos(o.yaw_rad), math.sin(o.yaw_rad)
        local = _BOX_CORNERS * np.array(o.size_m[:3])
        world = np.stack([o.x_m + c * local[:, 0] - s * local[:, 1],
                          o.y_m + s * local[:, 0] + c * local[:, 1],
                          o.z_m + o.height_m / 2 + local[:, 2]], axis=1)
        vertices += world.tolist()
        indices += (_BOX_TRIANGLES + 8 * k).ravel().tolist()
    return vertices, indices


def _shape_args(o: Obstacle) -> tuple:
    """(type, radius, half extents, length, position, orientation) of one compound child."""
    position = (o.x_m, o.y_m, o.z_m + o.height_m / 2)
    orientation = pb.getQuaternionFromEuler([0, 0, o.yaw_rad])
    if o.shape == "cylinder":
        return pb.GEOM_CYLINDER, o.size_m[0], (0, 0, 0), o.size_m[1], position, orientation
    half = tuple(v / 2 for v in o.size_m[:3])
    return pb.GEOM_BOX, 0, half, 0, position, orientation


def _ramp(current: float, target: float, max_delta: float) -> float:
    return current + _clip(target - current, max_delta)


def _clip(value: float, limit: float) -> float:
    return float(min(limit, max(-limit, value)))
