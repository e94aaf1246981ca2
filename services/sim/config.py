"""Simulator configuration: every default in one place."""

from __future__ import annotations

import math
from dataclasses import dataclass

from common.config import option


@dataclass(frozen=True)
class SimConfig:
    world: str = option("indoor_square", "world name (services/sim/worlds), world yaml path, or a "
                      "map_server yaml path (extruded as a from_map world)")
    scenario: str = option("", "obstacle events: a bundled scenario's name (services/sim/scenarios, "
                           "e.g. table_5_5) or a scenario yaml path (services/sim/scenario.py)")
    speed: str = option("1", "real-time factor: a number (1 = real time) or 'max'")
    start_paused: bool = option(False, "start paused (resume / step through the obstacles queryable)")
    seed: int = option(0, "seed for every random draw (noise, slip)")
    physics_hz: float = option(100.0, "physics step rate [Hz, sim]")
    odom_hz: float = option(50.0, "odometry / ground-truth / clock rate [Hz, sim], 20..50")
    lidar_hz: float = option(10.0, "lidar revolution rate [Hz, sim]")
    lidar_channels: int = option(32, "lidar vertical channels (OS0: 16/32/64/128)")
    lidar_columns: int = option(512, "lidar columns per revolution (512/1024/2048)")
    lidar_max_range_m: float = option(35.0, "lidar max range [m]")
    lidar_noise_m: float = option(0.015, "lidar range noise std-dev [m]")
    lidar_backend: str = option("auto", "ray caster: analytic | pybullet | auto (analytic up to "
                              "lidar_analytic_max_prisms obstacles)")
    lidar_analytic_max_prisms: int = option(300, "auto backend: most obstacles for the analytic "
                                          "caster")
    max_speed_mps: float = option(2.0, "the base's linear velocity limit [m/s] (the Panther's "
                                  "rated 2.0; the place's limit is the world's max_speed)")
    max_turn_radps: float = option(1.5, "angular velocity limit [rad/s]")
    max_accel_mps2: float = option(1.5, "linear acceleration limit [m/s^2]")
    max_turn_accel_radps2: float = option(3.0, "angular acceleration limit [rad/s^2]")
    odom_yaw_slip: float = option(0.01, "odometry over-reports each rotation by this fraction "
                                "(skid; 0.01 = 3.6 deg per full turn)")
    odom_noise: float = option(0.01, "relative std-dev of each wheel side's travel per physics step")
    cmd_timeout_s: float = option(0.5, "stop the robot when no cmd_vel arrived for this long [sim s]")
    max_control_lag_s: float = option(0.12, "wait for the controller when the newest cmd_vel was "
                                    "computed from data older than this [sim s]; 0 = never wait")
    max_wait_per_tick_s: float = option(0.25, "longest wall-clock wait for the controller per tick")
    map_dir: str = option("out/maps", "where the world's a-priori map (PNG + YAML) is written")
    checkpoint_path: str = option("out/sim_checkpoint_{robot}.json",
                                  "where the sim's state (robot, clock, run-time obstacles, "
                                  "scenario progress) is written, atomically, every "
                                  "checkpoint_interval_s and at a clean stop, and resumed from "
                                  "on start when it is of this world and scenario; "
                                  "'' = not persisted")
    checkpoint_interval_s: float = option(2.0, "write the checkpoint this often [sim s]: a "
                                          "SIGKILL loses at most this much; a resumed clock "
                                          "jumps ahead by up to this (keep it under the time "
                                          "sanity margin, COVNAV_TIME_MAX_AHEAD_S)")
    fresh: bool = option(False, "start from the world's start: do not resume the checkpoint "
                         "(the first write replaces it)")

    def __post_init__(self) -> None:
        if self.speed != "max":
            try:
                ok = math.isfinite(float(self.speed)) and float(self.speed) > 0
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(f"speed must be a positive number or 'max', got {self.speed!r}")
        if self.lidar_channels <= 0 or self.lidar_columns <= 0:
            raise ValueError("lidar needs at least one channel and one column")
        if not 20.0 <= self.odom_hz <= 50.0 or self.physics_hz < self.odom_hz:
            raise ValueError("odom_hz must be in 20..50 and physics_hz at least odom_hz")
        if self.lidar_backend not in ("auto", "analytic", "pybullet"):
            raise ValueError("lidar_backend must be auto | analytic | pybullet, "
                             f"got {self.lidar_backend!r}")
        if min(self.max_speed_mps, self.max_turn_radps, self.max_accel_mps2,
               self.max_turn_accel_radps2) <= 0:
            raise ValueError("velocity and acceleration limits must be positive")
        if not (math.isfinite(self.checkpoint_interval_s) and self.checkpoint_interval_s > 0):
            raise ValueError("checkpoint_interval_s must be a positive number, got "
                             f"{self.checkpoint_interval_s}")

    @property
    def real_time_factor(self) -> float:
        """0 means as fast as possible."""
        return 0.0 if self.speed == "max" else float(self.speed)
