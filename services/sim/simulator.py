"""The simulator without a bus: world + physics + odometry + lidar + scripted events, advanced one
tick (1 / odom_hz sim seconds) at a time. Each tick returns the messages to publish, keyed by
their registry name, so the same class drives the service (runner.py), the tests and the bench.

Determinism: one seeded ``numpy.random.Generator`` feeds odometry and lidar noise in a fixed
order; pybullet's solver is deterministic; obstacles are kept in insertion order. Two simulators
with the same world, config, seed and command sequence produce identical messages.

Checkpoints: ``snapshot`` is everything a restarted simulator needs to go on as the robot would
(``SimState``: the base's pose and motor speeds, odometry, collisions, the run-time obstacles, the
walkers, the scenario's progress, the initial-pose hint, the noise generator's state, the sim
time); ``restore`` puts a new simulator in that state, its clock going on from a given time.
The file that holds it is ``checkpoint.py``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from common import messages as m
from common.keys import key
from common.robot import PANTHER
from services.sim.config import SimConfig
from services.sim.lidar import Lidar, LidarModel
from services.sim.odometry import OdometryParams, OdomState, integrate_wheels
from services.sim.physics import Limits, Physics
from services.sim.raycast import PrismScene
from services.sim.scenario import Event, Scenario, ScenarioProgress
from services.sim.walker import WalkerState, WalkSpec, step_walker
from services.sim.world import SHAPES, Obstacle, World

MAX_OBSTACLE_SIZE_M = 50.0
INITIAL_POSE_SOURCE = "sim world start"
ABSURD_SPEED_MPS = 20.0
ABSURD_TURN_RADPS = 20.0
CLEARANCE_RANGE_M = 2.0  # clearance is measured up to this distance (GroundTruth.clearance_m)
TRUE_WORLD_MOVING_PERIOD_S = 0.1  # a walker's steps go out on true_world at most this often


class ObstacleError(ValueError):
    """An obstacle request that cannot be honoured; ``code`` is the Reply code."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


class CommandError(ValueError):
    """A cmd_vel that is not finite or absurdly large."""


@dataclass(frozen=True)
class SimState:
    """What a simulator is at sim time ``sim_t_s``, beyond its world, scenario and config."""

    sim_t_s: float
    robot_in_map: tuple[float, float, float]  # x [m], y [m], yaw [rad]
    wheel_vel: tuple[float, float]  # what the motors run: v [m/s], ω [rad/s]
    odom: OdomState
    collisions: int
    in_contact: bool
    obstacles: tuple[tuple[str, Obstacle], ...]  # the run-time ones, in insertion order
    walkers: tuple[tuple[str, WalkSpec, WalkerState], ...]  # which of them walk, and where to
    scenario: ScenarioProgress | None
    initial_pose: m.InitialPose | None  # the hint, None once a teleport withdrew it
    true_world_version: int
    rng_state: dict[str, Any]  # ``numpy.random.Generator.bit_generator.state``


@dataclass(frozen=True)
class Tick:
    stamp: float
    messages: dict[str, m.Message]  # registry key name -> message
    events: tuple[str, ...] = ()  # scenario events that fired in this tick, for the log


class Simulator:
    def __init__(self, world: World, cfg: SimConfig, scenario: Scenario | None = None) -> None:
        self.world = world
        self.cfg = cfg
        self.scenario = scenario
        self.rng = np.random.default_rng(cfg.seed)
        limits = Limits(cfg.max_speed_mps, cfg.max_turn_radps, cfg.max_accel_mps2,
                        cfg.max_turn_accel_radps2)
        self.physics = Physics(world, PANTHER, limits, dt_s=1.0 / cfg.physics_hz)
        self.scene = PrismScene(world.obstacles)
        self.lidar = Lidar(
            LidarModel(cfg.lidar_channels, cfg.lidar_columns, max_range_m=cfg.lidar_max_range_m,
                       noise_m=cfg.lidar_noise_m),
            client=self.physics.client, sensor_pose=self.physics.sensor_pose(), scene=self.scene,
            rng=self.rng, backend=_backend(cfg, len(world.obstacles)))
        self.odom_params = OdometryParams(yaw_slip=cfg.odom_yaw_slip, wheel_noise=cfg.odom_noise)
        self.odom = OdomState()
        self.extra: dict[str, int] = {}  # unmapped obstacle id -> pybullet body
        self.walkers: dict[str, tuple[WalkSpec, WalkerState]] = {}  # walking ones among them
        self.hidden = tuple(o for o in world.obstacles  # the world's obstacles the map lacks
                            if not o.shown_in_map(world.map_scan_height_m))
        self.true_world_version = 0
        self._true_world_urgent = True  # an add / remove not yet published
        self._true_world_sent = (-1, -math.inf)  # (version, sim time) last published
        self.physics_per_tick = max(1, round(cfg.physics_hz / cfg.odom_hz))
        self.tick_s = self.physics_per_tick * self.physics.dt_s  # sim time per tick
        self.ticks = 0  # ticks of this simulator (since start or restore)
        self.t0_s = 0.0  # the sim time at tick 0 (a restored simulator goes on from there)
        self.sim_t = 0.0
        # The initial-pose hint: at t = 0 the robot stands at the world's start and odometry
        # reads zero. Re-published unchanged at its key's rate, so a localizer that starts (or
        # restarts) later still gets it; withdrawn by a teleport, after which it is wrong.
        x0, y0, yaw0 = world.start
        self.initial_pose: m.InitialPose | None = m.InitialPose(
            stamp=0.0, x_m=float(x0), y_m=float(y0), yaw_rad=float(yaw0),
            source=INITIAL_POSE_SOURCE)
        self.initial_pose_hz = key("initial_pose").rate_hz

    # --- inputs ----------------------------------------------------------------------------------

    def set_command(self, v_mps: float, w_radps: float) -> None:
        """Command the base; raises CommandError (and changes nothing) for NaN or absurd values."""
        if not (math.isfinite(v_mps) and math.isfinite(w_radps)):
            raise CommandError(f"cmd_vel must be finite, got v={v_mps} w={w_radps}")
        if abs(v_mps) > ABSURD_SPEED_MPS or abs(w_radps) > ABSURD_TURN_RADPS:
            raise CommandError(f"absurd cmd_vel v={v_mps} w={w_radps}")
        self.physics.set_command(v_mps, w_radps)

    def add_obstacle(self, obstacle_id: str, o: Obstacle) -> None:
        """Add (or move) an unmapped obstacle; ObstacleError says why it was refused."""
        problem = self._obstacle_problem(obstacle_id, o)
        if problem:
            raise ObstacleError("INVALID_REQUEST", problem)
        if obstacle_id in self.extra:
            self.physics.remove_body(self.extra.pop(obstacle_id))
        self.walkers.pop(obstacle_id, None)
        self.extra[obstacle_id] = self.physics.add_obstacle(o)
        self._world_changed()

    def remove_obstacle(self, obstacle_id: str) -> None:
        body = self.extra.pop(obstacle_id, None)
        if body is None:
            raise ObstacleError("NOT_FOUND", f"no unmapped obstacle {obstacle_id!r}")
        self.walkers.pop(obstacle_id, None)
        self.physics.remove_body(body)
        self._world_changed()

    def clear_obstacles(self) -> None:
        for body in self.extra.values():
            self.physics.remove_body(body)
        self.extra.clear()
        self.walkers.clear()
        self._world_changed()

    def unmapped_obstacles(self) -> list[tuple[str, Obstacle]]:
        """The run-time obstacles (scenario, requests) as they stand now, in insertion order."""
        return [(k, self.physics.bodies[b]) for k, b in self.extra.items()]

    def _world_changed(self, *, urgent: bool = True) -> None:
        self.true_world_version += 1
        self._true_world_urgent = self._true_world_urgent or urgent
        self._sync_scene()

    def teleport(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Move the robot to (x, y, yaw) at once (a kidnapping: odometry does not see it; the
        initial-pose hint is withdrawn, it would now mislead a localizer that starts from it).
        ObstacleError, robot unmoved: a pose that is not finite, outside the world, or where the
        body would overlap an obstacle (mapped or not)."""
        if not all(math.isfinite(v) for v in (x_m, y_m, yaw_rad)):
            raise ObstacleError("INVALID_REQUEST", "teleport pose must be finite")
        xmin, ymin, xmax, ymax = self.world.bounds_m
        if not (xmin <= x_m <= xmax and ymin <= y_m <= ymax):
            raise ObstacleError("INVALID_REQUEST", f"teleport pose ({x_m:.2f}, {y_m:.2f}) is "
                                f"outside the world {self.world.bounds_m}")
        if not self.physics.teleport(x_m, y_m, yaw_rad):
            raise ObstacleError("IN_OBSTACLE", f"teleport pose ({x_m:.2f}, {y_m:.2f}, "
                                f"{yaw_rad:.2f}) would put the robot inside an obstacle")
        self.initial_pose = None

    def _sync_scene(self) -> None:
        self.scene.set_obstacles(self.world.obstacles + tuple(self.physics.bodies.values()))

    def _obstacle_problem(self, obstacle_id: str, o: Obstacle) -> str:
        problem = self._obstacle_shape_problem(obstacle_id, o)
        if problem:
            return problem
        x, y, _ = self.physics.pose()
        near = math.hypot(o.x_m - x, o.y_m - y) < o.bound_radius_m + PANTHER.robot_radius_m
        if near and o.z_m < PANTHER.lidar_xyz_m[2]:
            return (f"obstacle at ({o.x_m:.2f}, {o.y_m:.2f}) would overlap the robot at "
                    f"({x:.2f}, {y:.2f})")
        return ""

    def _obstacle_shape_problem(self, obstacle_id: str, o: Obstacle) -> str:
        """What makes ``o`` no obstacle of this world, wherever the robot is ("" for nothing)."""
        xmin, ymin, xmax, ymax = self.world.bounds_m
        if not obstacle_id:
            return "obstacle_id is required"
        if o.shape not in SHAPES:
            return f"unknown shape {o.shape!r} (box | cylinder)"
        values = (o.x_m, o.y_m, o.yaw_rad, o.z_m, *o.size_m)
        if not all(math.isfinite(v) for v in values):
            return "obstacle pose and size must be finite"
        need = 3 if o.shape == "box" else 2
        if len(o.size_m) != need or not all(0 < v <= MAX_OBSTACLE_SIZE_M for v in o.size_m):
            return (f"a {o.shape} needs {need} sizes in (0, {MAX_OBSTACLE_SIZE_M:g}] m, "
                    f"got {o.size_m}")
        if not (xmin <= o.x_m <= xmax and ymin <= o.y_m <= ymax):
            return f"pose ({o.x_m:.2f}, {o.y_m:.2f}) is outside the world {self.world.bounds_m}"
        return ""

    # --- time ------------------------------------------------------------------------------------

    def tick(self) -> Tick:
        """Advance 1 / odom_hz sim seconds; return the messages due now."""
        events = self._run_scenario()
        self._walk(self.physics_per_tick * self.physics.dt_s)
        for _ in range(self.physics_per_tick):
            ds, dyaw = self.physics.step()
            self.odom = integrate_wheels(self.odom, ds_m=ds, dyaw_rad=dyaw, dt_s=self.physics.dt_s,
                                         params=self.odom_params, rng=self.rng)
        before_s = self.sim_t
        self.ticks += 1
        self.sim_t = self.t0_s + self.ticks * self.tick_s
        messages = self._state_messages()
        if _revolutions(self.sim_t, self.cfg.lidar_hz) > _revolutions(before_s, self.cfg.lidar_hz):
            messages["lidar"] = self.scan()
        hint_due = self.ticks == 1 or (_revolutions(self.sim_t, self.initial_pose_hz)
                                       > _revolutions(before_s, self.initial_pose_hz))
        if hint_due and self.initial_pose is not None:
            messages["initial_pose"] = self.initial_pose
        if self._true_world_due(before_s):
            messages["true_world"] = self.true_world()
        return Tick(self.sim_t, messages, events)

    def true_world(self) -> m.TrueWorld:
        """The obstacles the a-priori map does not show, where they stand now."""
        self._true_world_sent = (self.true_world_version, self.sim_t)
        self._true_world_urgent = False
        prisms = [_prism("", o) for o in self.hidden]
        prisms += [_prism(k, o) for k, o in self.unmapped_obstacles()]
        return m.TrueWorld(stamp=self.sim_t, version=self.true_world_version, obstacles=prisms)

    def _true_world_due(self, before_s: float) -> bool:
        """At every add / remove, at most every TRUE_WORLD_MOVING_PERIOD_S while a walker
        walks, and once a second regardless (for a subscriber that starts late)."""
        version, sent_s = self._true_world_sent
        if self.ticks == 1 or self._true_world_urgent:
            return True
        if version != self.true_world_version and \
                self.sim_t - sent_s >= TRUE_WORLD_MOVING_PERIOD_S - 1e-9:
            return True
        rate = key("true_world").rate_hz
        return _revolutions(self.sim_t, rate) > _revolutions(before_s, rate)

    def _walk(self, dt_s: float) -> None:
        """Every walker one step on (or standing, while the robot is in its way)."""
        if not self.walkers:
            return
        pose = self.physics.pose()
        half = (PANTHER.length_m / 2, PANTHER.width_m / 2)
        moved = False
        for obstacle_id, (spec, state) in self.walkers.items():
            body = self.extra[obstacle_id]
            o = self.physics.bodies[body]
            new = step_walker(spec, state, dt_s=dt_s, radius_m=o.bound_radius_m,
                              robot_pose=pose, robot_half_m=half)
            self.walkers[obstacle_id] = (spec, new)
            if (new.x_m, new.y_m) != (state.x_m, state.y_m):
                self.physics.move_body(body, replace(o, x_m=new.x_m, y_m=new.y_m))
                moved = True
        if moved:
            self._world_changed(urgent=False)

    def _run_scenario(self) -> tuple[str, ...]:
        if self.scenario is None:
            return ()
        fired = []
        x, y, _ = self.physics.pose()
        positions = {k: (self.physics.bodies[b].x_m, self.physics.bodies[b].y_m)
                     for k, b in self.extra.items()}
        for ev in self.scenario.due(self.sim_t, (x, y), positions):
            try:
                self._apply_event(ev)
                fired.append(f"{'added' if ev.add else 'removed'} {ev.obstacle_id}"
                             f"{' (walking)' if ev.walk else ''}")
            except ObstacleError as exc:
                if ev.add is None or self.scenario.rearm(ev) == 0:
                    fired.append(f"could not {'add' if ev.add else 'remove'} {ev.obstacle_id}: "
                                 f"{exc}{' (retrying every tick)' if ev.add else ''}")
        return tuple(fired)

    def _apply_event(self, ev: Event) -> None:
        if ev.add is None:
            self.remove_obstacle(ev.obstacle_id)
            return
        self.add_obstacle(ev.obstacle_id, ev.add)
        if ev.walk is not None:
            self.walkers[ev.obstacle_id] = (ev.walk, WalkerState(ev.add.x_m, ev.add.y_m))

    def _state_messages(self) -> dict[str, m.Message]:
        t, o = self.sim_t, self.odom
        x, y, yaw = self.physics.pose()
        physics = self.physics
        unmapped = physics.clearance_m(physics.hidden_static_bodies + list(self.extra.values()),
                                       CLEARANCE_RANGE_M)
        mapped = physics.clearance_m(physics.static_bodies, CLEARANCE_RANGE_M)
        return {
            "odom": m.Odometry(stamp=t, x_m=o.x_m, y_m=o.y_m, yaw_rad=o.yaw_rad, v_mps=o.v_mps,
                               w_radps=o.w_radps),
            "ground_truth": m.GroundTruth(stamp=t, x_m=x, y_m=y, yaw_rad=yaw,
                                          collisions=self.physics.collisions,
                                          in_contact=self.physics.in_contact,
                                          clearance_m=min(mapped, unmapped),
                                          clearance_unmapped_m=unmapped),
        }

    def scan(self) -> m.LidarPoints:
        sensor, yaw = self.physics.sensor_pose()
        points, ring = self.lidar.scan(sensor, yaw)
        lx, ly, lz = PANTHER.lidar_xyz_m
        return m.LidarPoints(stamp=self.sim_t, points=points, ring=ring,
                             sensor_in_base=(lx, ly, lz, 0.0))

    # --- checkpoint ------------------------------------------------------------------------------

    def snapshot(self) -> SimState:
        """The state a restarted simulator goes on from (``restore``)."""
        physics = self.physics
        return SimState(
            sim_t_s=self.sim_t, robot_in_map=physics.pose(), wheel_vel=physics.wheel_vel,
            odom=replace(self.odom), collisions=physics.collisions,
            in_contact=physics.in_contact, obstacles=tuple(self.unmapped_obstacles()),
            walkers=tuple((k, spec, state) for k, (spec, state) in self.walkers.items()),
            scenario=self.scenario.progress() if self.scenario is not None else None,
            initial_pose=self.initial_pose, true_world_version=self.true_world_version,
            rng_state=dict(self.rng.bit_generator.state))

    def state_problem(self, state: SimState) -> str:
        """Why ``state`` cannot be restored into this simulator ("" when it can)."""
        if self.ticks or self.extra:
            return "only a simulator that has not run yet can be restored"
        xmin, ymin, xmax, ymax = self.world.bounds_m
        x, y, _ = state.robot_in_map
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            return f"the robot at ({x:.2f}, {y:.2f}) is outside the world {self.world.bounds_m}"
        ids = [k for k, _ in state.obstacles]
        if len(set(ids)) != len(ids):
            return "an obstacle id appears twice"
        if not {k for k, _, _ in state.walkers} <= set(ids):
            return "a walker is none of the obstacles"
        problems = [self._obstacle_shape_problem(k, o) for k, o in state.obstacles]
        if any(problems):
            return next(p for p in problems if p)
        events = len(self.scenario.events) if self.scenario is not None else None
        done = len(state.scenario.fired) if state.scenario is not None else None
        if events != done:
            return f"scenario progress of {done} events, this scenario has {events}"
        try:
            type(self.rng.bit_generator)().state = state.rng_state
        except (ValueError, TypeError, KeyError) as exc:
            return f"not a state of the noise generator ({type(exc).__name__}: {exc})"
        return ""

    def restore(self, state: SimState, *, clock_s: float) -> None:
        """Go on from ``state`` (``state_problem`` says whether it fits; ValueError, nothing
        changed, when it does not), the clock from ``clock_s`` >= ``state.sim_t_s``: the first
        tick is stamped one tick after it."""
        problem = self.state_problem(state) or (
            f"clock {clock_s} s is before the state's {state.sim_t_s} s"
            if not clock_s >= state.sim_t_s else "")
        if problem:
            raise ValueError(problem)
        self.physics.restore(state.robot_in_map, state.wheel_vel, collisions=state.collisions,
                             in_contact=state.in_contact)
        self.odom = replace(state.odom)
        for obstacle_id, o in state.obstacles:
            self.extra[obstacle_id] = self.physics.add_obstacle(o)
        self.walkers = {k: (spec, walker) for k, spec, walker in state.walkers}
        if self.scenario is not None and state.scenario is not None:
            self.scenario.restore(state.scenario)
        self.initial_pose = state.initial_pose
        self.rng.bit_generator.state = state.rng_state
        self.t0_s = self.sim_t = clock_s
        self.true_world_version = state.true_world_version
        self._world_changed()  # a new version: the obstacles as restored go out at the first tick

    def close(self) -> None:
        self.physics.close()


def _prism(obstacle_id: str, o: Obstacle) -> m.Prism:
    return m.Prism(obstacle_id=obstacle_id, shape=m.Shape(o.shape), x_m=o.x_m, y_m=o.y_m,
                   yaw_rad=o.yaw_rad, size_m=tuple(o.size_m), z_m=o.z_m)


def _revolutions(t_s: float, rate_hz: float) -> int:
    """Lidar revolutions completed by sim time ``t_s`` (a revolution ends every 1 / rate_hz)."""
    return int(math.floor(t_s * rate_hz + 1e-9))


def _backend(cfg: SimConfig, n_obstacles: int) -> str:
    if cfg.lidar_backend != "auto":
        return cfg.lidar_backend
    return "analytic" if n_obstacles <= cfg.lidar_analytic_max_prisms else "pybullet"
