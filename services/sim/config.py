"""Simulator configuration: every default in one place."""

from __future__ import annotations

from dataclasses import dataclass, field


def _opt(default, help_text: str):
    return field(default=default, metadata={"help": help_text})


@dataclass(frozen=True)
class SimConfig:
    world: str = _opt("indoor_square", "world name (services/sim/worlds) or path to a world yaml")
    speed: str = _opt("1", "real-time factor: a number (1 = real time) or 'max'")
    seed: int = _opt(0, "seed for every random draw (noise, slip)")
    physics_hz: float = _opt(100.0, "physics step rate [Hz, sim]")
    odom_hz: float = _opt(50.0, "odometry / ground-truth / clock rate [Hz, sim]")
    lidar_hz: float = _opt(10.0, "lidar revolution rate [Hz, sim]")
    lidar_channels: int = _opt(16, "lidar vertical channels (OS0: 32/64/128)")
    lidar_columns: int = _opt(512, "lidar columns per revolution (512/1024/2048)")
    lidar_max_range_m: float = _opt(35.0, "lidar max range [m]")
    lidar_noise_m: float = _opt(0.015, "lidar range noise std-dev [m]")
    max_speed_mps: float = _opt(1.0, "linear velocity limit [m/s]")
    max_turn_radps: float = _opt(1.5, "angular velocity limit [rad/s]")
    max_accel_mps2: float = _opt(1.5, "linear acceleration limit [m/s^2]")
    max_turn_accel_radps2: float = _opt(3.0, "angular acceleration limit [rad/s^2]")
    odom_yaw_slip: float = _opt(0.01, "odometry yaw scale error from skid (0.01 = 3.6 deg per turn)")
    odom_noise: float = _opt(0.01, "odometry relative noise std-dev per step")
    cmd_timeout_s: float = _opt(0.5, "stop the robot when no cmd_vel arrived for this long [sim s]")
    map_dir: str = _opt("out/maps", "where the world's a-priori map (PNG + YAML) is written")

    def __post_init__(self) -> None:
        if self.speed != "max":
            try:
                ok = float(self.speed) > 0
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(f"speed must be a positive number or 'max', got {self.speed!r}")
        if self.lidar_channels * self.lidar_columns <= 0:
            raise ValueError("lidar needs at least one channel and one column")

    @property
    def real_time_factor(self) -> float:
        """0 means as fast as possible."""
        return 0.0 if self.speed == "max" else float(self.speed)
