"""The simulator service's loop: ticks the Simulator in sim time, paces it against the wall clock
at the chosen real-time factor (or not at all), publishes its messages, answers map and obstacle
requests, and pauses / single-steps on request.

Sim control travels on the obstacles queryable (``ObstacleRequest.action``): ``add`` | ``remove``
| ``clear`` | ``list`` (one line per obstacle in the reply) for unmapped obstacles, ``pause`` |
``resume`` | ``step`` (one tick, 1/odom_hz s)
for time, and ``teleport`` (the robot to x_m, y_m, yaw_rad at once: a kidnapping, unseen by
odometry; refused with IN_OBSTACLE / INVALID_REQUEST where the body cannot be). While paused
the clock is re-published with ``paused=True`` every ``PAUSED_PERIOD_S``. Every clock sample
carries the run's ``epoch`` (random at a fresh start, the checkpoint's when resumed): time
starting again at 0 under a new epoch is how the other services tell a fresh sim from a bad stamp
(``common.timesanity``).

Checkpoints (``services/sim/checkpoint.py``, at ``checkpoint_path``): the simulator's state is
written every ``checkpoint_interval_s`` of sim time and at a clean stop. A sim started with a
checkpoint of its world and scenario there (and without ``--fresh``) goes on from it, as a real
base does after a process restart: the robot where it was, the run-time obstacles and the
scenario's progress restored, and the clock keeps its epoch and goes on after the last stamp the
previous process can have published, so the other services see time go on, not restart.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import uuid
from pathlib import Path

from common import messages as m
from common.bus import Latest, Node
from common.grid import encode_png
from services.sim import checkpoint
from services.sim.config import SimConfig
from services.sim.export import export_world_maps
from services.sim.maps import build_region
from services.sim.scenario import load_scenario
from services.sim.simulator import CommandError, ObstacleError, Simulator
from services.sim.world import Obstacle, WorldError, load_world

log = logging.getLogger("covnav.sim")

PAUSED_PERIOD_S = 0.1
LAG_WARN_S = 1.0


def describe(o: Obstacle) -> str:
    """One line for people: ``box 0.60 x 0.60 x 0.60 m at (3.00, 3.00) yaw 0.00, z 0.00``."""
    size = " x ".join(f"{v:.2f}" for v in o.size_m[:3]) if o.shape == "box" else \
        f"r {o.size_m[0]:.2f} h {o.size_m[1]:.2f}"
    return f"{o.shape} {size} m at ({o.x_m:.2f}, {o.y_m:.2f}) yaw {o.yaw_rad:.2f}, z {o.z_m:.2f}"


def make_loop(node: Node, cfg: SimConfig):
    try:
        world = load_world(cfg.world)
        scenario = load_scenario(cfg.scenario) if cfg.scenario else None
    except WorldError as exc:
        raise SystemExit(f"sim: {exc}") from None
    map_path, _, occ = export_world_maps(world, cfg.map_dir)
    region = build_region(world, occ)
    log.info("world %s: %d obstacles, map %dx%d px at %.3f m/px written to %s", world.name,
             len(world.obstacles), occ.spec.width, occ.spec.height, occ.spec.resolution_m, map_path)
    sim = Simulator(world, cfg, scenario)
    log.info("lidar %dx%d at %.0f Hz, %s caster", cfg.lidar_channels, cfg.lidar_columns,
             cfg.lidar_hz, sim.lidar.backend)
    map_msg = m.MapMsg(stamp=0.0, name=world.name, image_png=encode_png(occ.image),
                       region_png=encode_png(region), resolution_m=occ.spec.resolution_m,
                       origin_x_m=occ.spec.origin_x_m, origin_y_m=occ.spec.origin_y_m,
                       max_speed_mps=world.max_speed_mps)
    path = Path(cfg.checkpoint_path.format(robot=node.bus.robot)) if cfg.checkpoint_path else None
    epoch = resume(sim, path, fresh=cfg.fresh)
    return SimLoop(node, cfg, sim, map_msg, checkpoint_path=path, epoch=epoch)


def resume(sim: Simulator, path: Path | None, *, fresh: bool) -> str | None:
    """Restore ``sim`` from the checkpoint at ``path`` and return its clock epoch; None (``sim``
    untouched) when there is none to resume or ``fresh`` says not to."""
    if path is None:
        return None
    if fresh:
        log.info("fresh start: the checkpoint %s, if any, is not resumed", path)
        return None
    saved = checkpoint.load(path, sim)
    if saved is None:
        return None
    sim.restore(saved.state, clock_s=saved.resume_at_s)
    x, y, yaw = saved.state.robot_in_map
    log.info("resumed from the checkpoint %s of t=%.2f s: robot at (%.2f, %.2f, %.2f), %d "
             "run-time obstacles (%d walking), %d collisions so far; the clock goes on from "
             "t=%.2f s (epoch %s)", path, saved.state.sim_t_s, x, y, yaw,
             len(saved.state.obstacles), len(saved.state.walkers), saved.state.collisions,
             saved.resume_at_s, saved.epoch)
    return saved.epoch


class SimLoop:
    def __init__(self, node: Node, cfg: SimConfig, sim: Simulator, map_msg: m.MapMsg, *,
                 checkpoint_path: Path | None = None, epoch: str | None = None) -> None:
        self.cfg = cfg
        self.sim = sim
        self.map_msg = map_msg
        self.drops = node.drops
        self.cmd: Latest[m.CmdVel] = Latest()
        node.subscribe("cmd_vel", self.cmd, check_stamps=False)  # the sim's own clock is sim_t
        self.epoch = epoch or uuid.uuid4().hex[:12]
        self.checkpoint_path = checkpoint_path
        self.world_key = checkpoint.world_key(sim.world, sim.scenario)
        self.next_checkpoint_s = sim.sim_t + cfg.checkpoint_interval_s
        self.checkpoint_failing = False
        self.pubs = {name: node.publisher(name)
                     for name in ("clock", "lidar", "odom", "ground_truth", "initial_pose",
                                  "true_world")}
        self.map_q = node.queryable("map")
        self.obstacle_q = node.queryable("obstacles")
        self.paused = cfg.start_paused
        self.pending_steps = 0
        self.last_cmd_stamp = -math.inf
        self.cmd_data_stamp = -math.inf
        self.wall_t0 = time.monotonic()
        self.sim_t0 = sim.sim_t
        self.rtf_window = (time.monotonic(), sim.sim_t)
        self.rtf = 0.0
        self.held_ticks = 0  # ticks the sim waited for the controller
        self.stale_ticks = 0  # ... of which the wait ran out (ticked on with a stale command)
        self.held_wall_s = 0.0

    def step(self, timeout_s: float) -> bool:
        self._serve()
        if self.paused and self.pending_steps == 0:
            self.pubs["clock"].put(m.Clock(stamp=self.sim.sim_t, real_time_factor=0.0, paused=True,
                                           epoch=self.epoch))
            self._serve(wait_s=PAUSED_PERIOD_S)
            return False
        self.pending_steps = max(0, self.pending_steps - 1)
        self._apply_command()
        self._wait_for_controller()
        tick = self.sim.tick()
        for event in tick.events:
            log.info("scenario at t=%.2f s: %s", tick.stamp, event)
        self.pubs["clock"].put(m.Clock(stamp=tick.stamp, real_time_factor=self.rtf,
                                       paused=self.paused, epoch=self.epoch))
        for name in sorted(tick.messages):
            self.pubs[name].put(tick.messages[name])
        if self.sim.sim_t >= self.next_checkpoint_s - 1e-9:
            self._checkpoint(final=False)
        self._pace()
        return True

    def _serve(self, wait_s: float = 0.0) -> None:
        t = self.sim.sim_t
        self.map_q.poll(lambda _req: dataclasses.replace(self.map_msg, stamp=t),
                        lambda reason: m.MapMsg(stamp=t, error=f"invalid map request: {reason}"))
        self.obstacle_q.poll(
            self._on_request,
            lambda reason: m.Reply(stamp=t, code="INVALID_REQUEST", message=reason),
            timeout_s=wait_s)

    def _apply_command(self, cmd: m.CmdVel | None = None) -> None:
        cmd = cmd or self.cmd.take_new()
        if cmd is not None:
            try:
                self.sim.set_command(cmd.v_mps, cmd.w_radps)
                self.last_cmd_stamp = self.sim.sim_t
                self.cmd_data_stamp = cmd.stamp
            except CommandError as exc:
                self.drops.reject("cmd_vel", str(exc))
        elif self.sim.sim_t - self.last_cmd_stamp > self.cfg.cmd_timeout_s:
            self.sim.set_command(0.0, 0.0)

    def _wait_for_controller(self) -> None:
        """Back-pressure from the control loop: while a controller is talking (a cmd_vel in the
        last second of sim time) and its newest command was computed from data older than
        ``max_control_lag_s``, hold sim time still (bounded wall wait) until a newer one arrives.
        So 'max' speed is as fast as the closed loop keeps up, on a loaded machine too."""
        bound = self.cfg.max_control_lag_s
        if bound <= 0 or self.sim.sim_t - self.last_cmd_stamp > 1.0:
            return
        if self.sim.sim_t - self.cmd_data_stamp <= bound:
            return
        start = time.monotonic()
        deadline = start + self.cfg.max_wait_per_tick_s
        while self.sim.sim_t - self.cmd_data_stamp > bound and time.monotonic() < deadline:
            cmd = self.cmd.take_new(0.005)
            if cmd is not None:
                self._apply_command(cmd)
        self.held_ticks += 1
        self.held_wall_s += time.monotonic() - start
        if self.sim.sim_t - self.cmd_data_stamp > bound:
            self.stale_ticks += 1

    def _checkpoint(self, *, final: bool) -> None:
        """Write the simulator's state. ``resume_at_s`` bounds the stamps this process publishes
        before its next write: the state's own at a clean stop, else one interval and one tick
        later (the tick that crosses ``next_checkpoint_s`` writes)."""
        self.next_checkpoint_s = self.sim.sim_t + self.cfg.checkpoint_interval_s
        if self.checkpoint_path is None:
            return
        state = self.sim.snapshot()
        resume_at_s = state.sim_t_s if final else self.next_checkpoint_s + self.sim.tick_s
        try:
            checkpoint.save(self.checkpoint_path, checkpoint.Checkpoint(
                state=state, world_key=self.world_key, epoch=self.epoch, resume_at_s=resume_at_s))
        except OSError as exc:
            if not self.checkpoint_failing:
                log.error("cannot write the checkpoint %s (%s): a restarted sim would not go on "
                          "from here", self.checkpoint_path, exc)
            self.checkpoint_failing = True
            return
        if self.checkpoint_failing:
            log.info("the checkpoint %s is written again", self.checkpoint_path)
        self.checkpoint_failing = False

    def close(self) -> None:
        self._checkpoint(final=True)
        log.info("stopped at t=%.2f s sim after %d ticks: held %d ticks for the controller "
                 "(%.1f s wall), %d of them ran out of wait (ticked with a command older than "
                 "%.2f s sim)", self.sim.sim_t, self.sim.ticks, self.held_ticks, self.held_wall_s,
                 self.stale_ticks, self.cfg.max_control_lag_s)

    def _pace(self) -> None:
        now = time.monotonic()
        start, sim_start = self.rtf_window
        if now - start >= 1.0:
            self.rtf = (self.sim.sim_t - sim_start) / (now - start)
            self.rtf_window = (now, self.sim.sim_t)
        factor = self.cfg.real_time_factor
        if factor <= 0 or self.paused:
            return
        delay = self.wall_t0 + (self.sim.sim_t - self.sim_t0) / factor - now
        if delay > 0:
            time.sleep(delay)
        elif delay < -LAG_WARN_S and self.sim.ticks % 500 == 0:
            log.warning("lagging %.1f s behind %.1fx real time", -delay, factor)

    def _on_request(self, req: m.Message) -> m.Reply:
        assert isinstance(req, m.ObstacleRequest)
        try:
            message = self._handle(req)
        except ObstacleError as exc:
            return m.Reply(stamp=self.sim.sim_t, code=exc.code, message=str(exc))
        return m.Reply(stamp=self.sim.sim_t, code="OK", message=message)

    def _handle(self, req: m.ObstacleRequest) -> str:
        if req.action == "add":
            obstacle = Obstacle(req.shape, req.x_m, req.y_m, req.yaw_rad, tuple(req.size_m),
                                mapped=False, z_m=req.z_m)
            self.sim.add_obstacle(req.obstacle_id, obstacle)
            log.info("added %s %s at (%.2f, %.2f)", req.shape, req.obstacle_id, req.x_m, req.y_m)
            return f"added {req.obstacle_id}: {describe(obstacle)}"
        if req.action == "remove":
            self.sim.remove_obstacle(req.obstacle_id)
            return f"removed {req.obstacle_id}"
        if req.action == "list":
            return "\n".join(f"{k}: {describe(o)}{' (walking)' if k in self.sim.walkers else ''}"
                             for k, o in self.sim.unmapped_obstacles())
        if req.action == "clear":
            self.sim.clear_obstacles()
            return "all unmapped obstacles removed"
        if req.action in ("pause", "resume", "step"):
            return self._time_control(req.action)
        if req.action == "teleport":
            self.sim.teleport(req.x_m, req.y_m, req.yaw_rad)
            log.info("teleported the robot to (%.2f, %.2f, %.2f) at t=%.2f s", req.x_m, req.y_m,
                     req.yaw_rad, self.sim.sim_t)
            return f"teleported to ({req.x_m:.2f}, {req.y_m:.2f}, {req.yaw_rad:.2f})"
        raise ObstacleError("INVALID_REQUEST", f"unknown action {req.action!r} "
                            "(add | remove | clear | list | pause | resume | step | teleport)")

    def _time_control(self, action: str) -> str:
        if action == "step":
            self.paused = True
            self.pending_steps += 1
            return f"stepping one tick from t={self.sim.sim_t:.3f} s"
        self.paused = action == "pause"
        self.wall_t0, self.sim_t0 = time.monotonic(), self.sim.sim_t  # pacing restarts here
        return f"{'paused' if self.paused else 'resumed'} at t={self.sim.sim_t:.3f} s"
