"""The simulator's loop: advances physics in sim time, paces it against the wall clock at the
chosen real-time factor, publishes sensors, answers map and obstacle requests."""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np

from common import messages as m
from common.bus import Latest, Node
from common.grid import encode_png, save_map_yaml
from common.robot import PANTHER
from services.sim.config import SimConfig
from services.sim.lidar import Lidar, LidarModel
from services.sim.physics import Limits, Physics
from services.sim.world import Obstacle, WorldError, build_map, build_region, load_world

log = logging.getLogger("covnav.sim")

ABSURD_SPEED_MPS = 20.0
ABSURD_TURN_RADPS = 20.0


def make_loop(node: Node, cfg: SimConfig):
    try:
        world = load_world(cfg.world)
    except WorldError as exc:
        raise SystemExit(f"sim: {exc}") from None
    occ = build_map(world)
    region = build_region(world, occ)
    map_path = save_map_yaml(occ, Path(cfg.map_dir) / world.name)
    log.info("world %s: map %dx%d px at %.3f m/px written to %s", world.name, occ.spec.width,
             occ.spec.height, occ.spec.resolution_m, map_path)
    rng = np.random.default_rng(cfg.seed)
    limits = Limits(cfg.max_speed_mps, cfg.max_turn_radps, cfg.max_accel_mps2,
                    cfg.max_turn_accel_radps2)
    physics = Physics(world, PANTHER, limits, dt_s=1.0 / cfg.physics_hz, rng=rng,
                      yaw_slip=cfg.odom_yaw_slip, odom_noise=cfg.odom_noise)
    lidar = Lidar(LidarModel(cfg.lidar_channels, cfg.lidar_columns,
                             max_range_m=cfg.lidar_max_range_m, noise_m=cfg.lidar_noise_m),
                  physics.client, rng)
    map_msg = m.MapMsg(stamp=0.0, name=world.name, image_png=encode_png(occ.image),
                       region_png=encode_png(region), resolution_m=occ.spec.resolution_m,
                       origin_x_m=occ.spec.origin_x_m, origin_y_m=occ.spec.origin_y_m)
    return SimLoop(node, cfg, world.bounds_m, physics, lidar, map_msg).step


class SimLoop:
    def __init__(self, node: Node, cfg: SimConfig, bounds, physics: Physics, lidar: Lidar,
                 map_msg: m.MapMsg) -> None:
        self.cfg = cfg
        self.bounds = bounds
        self.physics = physics
        self.lidar = lidar
        self.map_msg = map_msg
        self.cmd = node.subscribe("cmd_vel", Latest(), accept=_sane_command)
        self.pubs = {name: node.publisher(name) for name in ("clock", "lidar", "odom", "ground_truth")}
        self.map_q = node.queryable("map")
        self.obstacle_q = node.queryable("obstacles")
        self.sim_t = 0.0
        self.ticks = 0
        self.physics_per_tick = max(1, round(cfg.physics_hz / cfg.odom_hz))
        self.ticks_per_scan = max(1, round(cfg.odom_hz / cfg.lidar_hz))
        self.last_cmd_stamp = -math.inf
        self.wall_t0 = time.monotonic()
        self.rtf_window = (time.monotonic(), 0.0)
        self.rtf = 0.0

    def step(self, timeout_s: float) -> bool:
        self._serve()
        self._apply_command()
        for _ in range(self.physics_per_tick):
            self.physics.step()
        self.sim_t = (self.ticks + 1) * self.physics_per_tick * self.physics.dt_s
        self.ticks += 1
        self._publish_state()
        if self.ticks % self.ticks_per_scan == 0:
            self._publish_scan()
        self._pace()
        return True

    def _serve(self) -> None:
        self.map_q.poll(lambda _req: _restamp(self.map_msg, self.sim_t),
                        lambda reason: m.MapMsg(stamp=self.sim_t, name="", resolution_m=1.0))
        self.obstacle_q.poll(self._on_obstacle,
                             lambda reason: m.Reply(stamp=self.sim_t, code="INVALID_REQUEST",
                                                    message=reason))

    def _apply_command(self) -> None:
        cmd = self.cmd.take_new()
        if cmd is not None:
            self.physics.set_command(cmd.v_mps, cmd.w_radps)
            self.last_cmd_stamp = self.sim_t
        elif self.sim_t - self.last_cmd_stamp > self.cfg.cmd_timeout_s:
            self.physics.set_command(0.0, 0.0)

    def _publish_state(self) -> None:
        t = self.sim_t
        x, y, yaw = self.physics.pose()
        o = self.physics.odom
        self.pubs["clock"].put(m.Clock(stamp=t, real_time_factor=self.rtf))
        self.pubs["odom"].put(m.Odometry(stamp=t, x_m=o.x_m, y_m=o.y_m, yaw_rad=o.yaw_rad,
                                         v_mps=o.v_mps, w_radps=o.w_radps))
        self.pubs["ground_truth"].put(m.GroundTruth(
            stamp=t, x_m=x, y_m=y, yaw_rad=yaw, collisions=self.physics.collisions,
            in_contact=self.physics.in_contact))

    def _publish_scan(self) -> None:
        x, y, yaw = self.physics.pose()
        lx, ly, lz = PANTHER.lidar_xyz_m
        c, s = math.cos(yaw), math.sin(yaw)
        sensor = np.array([x + c * lx - s * ly, y + s * lx + c * ly, lz])
        points, ring = self.lidar.scan(sensor, yaw)
        self.pubs["lidar"].put(m.LidarPoints(stamp=self.sim_t, points=points, ring=ring,
                                             sensor_in_base=(lx, ly, lz, 0.0)))

    def _pace(self) -> None:
        now = time.monotonic()
        start, sim_start = self.rtf_window
        if now - start >= 1.0:
            self.rtf = (self.sim_t - sim_start) / (now - start)
            self.rtf_window = (now, self.sim_t)
        factor = self.cfg.real_time_factor
        if factor > 0:
            delay = self.wall_t0 + self.sim_t / factor - now
            if delay > 0:
                time.sleep(delay)
            elif delay < -1.0 and self.ticks % 500 == 0:
                log.warning("lagging %.1f s behind %.1fx real time", -delay, factor)

    def _on_obstacle(self, req: m.Message) -> m.Reply:
        assert isinstance(req, m.ObstacleRequest)
        def reply(code: str, message: str) -> m.Reply:
            return m.Reply(stamp=self.sim_t, code=code, message=message)
        if req.action == "clear":
            for body in self.physics.extra.values():
                self.physics.remove_body(body)
            self.physics.extra.clear()
            return reply("OK", "all unmapped obstacles removed")
        if req.action == "remove":
            body = self.physics.extra.pop(req.obstacle_id, None)
            if body is None:
                return reply("NOT_FOUND", f"no obstacle {req.obstacle_id!r}")
            self.physics.remove_body(body)
            return reply("OK", f"removed {req.obstacle_id}")
        if req.action != "add":
            return reply("INVALID_REQUEST", f"unknown action {req.action!r} (add | remove | clear)")
        problem = self._obstacle_problem(req)
        if problem:
            return reply("INVALID_REQUEST", problem)
        obstacle = Obstacle(req.shape, req.x_m, req.y_m, req.yaw_rad, req.size_m, mapped=False)
        if req.obstacle_id in self.physics.extra:
            self.physics.remove_body(self.physics.extra.pop(req.obstacle_id))
        self.physics.extra[req.obstacle_id] = self.physics.add_obstacle(obstacle)
        log.info("added %s %s at (%.2f, %.2f)", req.shape, req.obstacle_id, req.x_m, req.y_m)
        return reply("OK", f"added {req.obstacle_id}")

    def _obstacle_problem(self, req: m.ObstacleRequest) -> str:
        xmin, ymin, xmax, ymax = self.bounds
        if not req.obstacle_id:
            return "obstacle_id is required"
        if req.shape not in ("box", "cylinder"):
            return f"unknown shape {req.shape!r} (box | cylinder)"
        need = 3 if req.shape == "box" else 2
        if len(req.size_m) != need or not all(0 < v <= 50 for v in req.size_m):
            return f"{req.shape} needs {need} sizes in (0, 50] m, got {req.size_m}"
        if not (xmin <= req.x_m <= xmax and ymin <= req.y_m <= ymax):
            return f"pose ({req.x_m:.2f}, {req.y_m:.2f}) is outside the world {self.bounds}"
        return ""


def _sane_command(cmd: m.CmdVel) -> str | None:
    if abs(cmd.v_mps) > ABSURD_SPEED_MPS or abs(cmd.w_radps) > ABSURD_TURN_RADPS:
        return f"absurd command v={cmd.v_mps} w={cmd.w_radps}"
    return None


def _restamp(msg: m.MapMsg, stamp: float) -> m.MapMsg:
    return dataclasses.replace(msg, stamp=stamp)
