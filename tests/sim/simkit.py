"""Helpers for the simulator tests: worlds built in code, and closed-loop drives on odometry."""

from __future__ import annotations

import math

import numpy as np

from services.sim.config import SimConfig
from services.sim.simulator import Simulator, Tick
from services.sim.world import Obstacle, World


def open_world(*, start=(0.0, 0.0, 0.0), obstacles: tuple[Obstacle, ...] = ()) -> World:
    """A 30 m × 30 m empty floor: nothing to hit."""
    return World("open_test", 0.05, (-15.0, -15.0, 15.0, 15.0), start, obstacles)


def simulator(world: World, **overrides) -> Simulator:
    """A Simulator with the given config overrides (a light 16 × 256 lidar unless overridden)."""
    return Simulator(world, SimConfig(**{"lidar_channels": 16, "lidar_columns": 256, **overrides}))


def run(sim: Simulator, v_mps: float, w_radps: float, seconds: float) -> list[Tick]:
    ticks = []
    for _ in range(int(round(seconds * sim.cfg.odom_hz))):
        sim.set_command(v_mps, w_radps)
        ticks.append(sim.tick())
    return ticks


def drive_by_odometry(sim: Simulator, *, distance_m: float = 0.0, turn_rad: float = 0.0,
                      gain: float = 1.5, max_s: float = 30.0) -> Tick:
    """Drive (or turn) until odometry says ``distance_m`` / ``turn_rad`` were done, braking on a
    proportional law as a simple driver would; returns the last tick after settling."""
    odom0 = sim.odom
    turned, last_yaw = 0.0, odom0.yaw_rad
    tick = sim.tick()
    for _ in range(int(max_s * sim.cfg.odom_hz)):
        o = tick.messages["odom"]
        turned += math.remainder(o.yaw_rad - last_yaw, 2 * math.pi)
        last_yaw = o.yaw_rad
        gone = math.hypot(o.x_m - odom0.x_m, o.y_m - odom0.y_m)
        v = float(np.clip(gain * (distance_m - gone), -1.0, 1.0)) if distance_m else 0.0
        w = float(np.clip(gain * (turn_rad - turned), -1.5, 1.5)) if turn_rad else 0.0
        if abs(v) < 2e-4 and abs(w) < 2e-4 and abs(o.v_mps) < 1e-3 and abs(o.w_radps) < 1e-3:
            break
        sim.set_command(v, w)
        tick = sim.tick()
    return tick
