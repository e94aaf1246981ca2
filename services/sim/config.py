"""Simulator configuration: every default in one place."""

from __future__ import annotations

from dataclasses import dataclass, field


def _opt(default, help_text: str):
    return field(default=default, metadata={"help": help_text})


@dataclass(frozen=True)
class SimConfig:
    world: str = _opt("indoor_square", "world name (services/sim/worlds), world yaml path, or a "
                      "map_server yaml path (extruded as a from_map world)")
    scenario: str = _opt("", "scenario yaml scripting obstacle events (services/sim/scenario.py)")
    speed: str = _opt("1", "real-time factor: a number (1 = real time) or 'max'")
    start_paused: bool = _opt(False, "start paused (resume / step through the obstacles queryable)")
    seed: int = _opt(0, "seed for every random draw (noise, slip)")
    physics_hz: float = _opt(100.0, "physics step rate [Hz, sim]")
    odom_hz: float = _opt(50.0, "odometry / ground-truth / clock rate [Hz, sim], 20..50")
    lidar_hz: float = _opt(10.0, "lidar revolution rate [Hz, sim]")
    lidar_channels: int = _opt(32, "lidar vertical channels (OS0: 16/32/64/128)")
    lidar_columns: int = _opt(512, "lidar columns per revolution (512/1024/2048)")
    lidar_max_range_m: float = _opt(35.0, "lidar max range [m]")
    lidar_noise_m: float = _opt(0.015, "lidar range noise std-dev [m]")
    lidar_backend: str = _opt("auto", "ray caster: analytic | pybullet | auto (analytic up to "
                              "lidar_analytic_max_prisms obstacles)")
    lidar_analytic_max_prisms: int = _opt(300, "auto backend: most obstacles for the analytic "
                                          "caster")
    max_speed_mps: float = _opt(1.0, "linear velocity limit [m/s]")
    max_turn_radps: float = _opt(1.5, "angular velocity limit [rad/s]")
    max_accel_mps2: float = _opt(1.5, "linear acceleration limit [m/s^2]")
    max_turn_accel_radps2: float = _opt(3.0, "angular acceleration limit [rad/s^2]")
    odom_yaw_slip: float = _opt(0.01, "odometry over-reports each rotation by this fraction "
                                "(skid; 0.01 = 3.6 deg per full turn)")
    odom_noise: float = _opt(0.01, "relative std-dev of each wheel side's travel per physics step")
    cmd_timeout_s: float = _opt(0.5, "stop the robot when no cmd_vel arrived for this long [sim s]")
    max_control_lag_s: float = _opt(0.12, "wait for the controller when the newest cmd_vel was "
                                    "computed from data older than this [sim s]; 0 = never wait")
    max_wait_per_tick_s: float = _opt(0.25, "longest wall-clock wait for the controller per tick")
    map_dir: str = _opt("out/maps", "where the world's a-priori map (PNG + YAML) is written")

    def __post_init__(self) -> None:
        if self.speed != "max":
            try:
                ok = float(self.speed) > 0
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

    @property
    def real_time_factor(self) -> float:
        """0 means as fast as possible."""
        return 0.0 if self.speed == "max" else float(self.speed)
