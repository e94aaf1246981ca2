"""local_planner service configuration."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class LocalPlannerConfig:
    planner: str = field(
        default="dwa",
        metadata={
            "help": "dwa (reverses, reaches poses) | pure_pursuit (forward only, positions only)"
        },
    )
    control_hz: float = field(default=20.0, metadata={"help": "control rate [Hz, sim]"})
    status_hz: float = field(default=2.0, metadata={"help": "ACTIVE status heartbeat [Hz, sim]"})
    velocity_from_command: bool = field(
        default=True,
        metadata={
            "help": "plan from the last command (the base follows it within a cycle) rather than "
            "the odometry velocity, which lags it and carries the wheel slip"
        },
    )
    command_memory_s: float = field(
        default=0.25,
        metadata={"help": "older than this, the last command is not trusted [sim s]"},
    )
    max_input_age_s: float = field(
        default=0.5,
        metadata={"help": "stop when the pose or the obstacle cloud is older than this [sim s]"},
    )

    collision_margin_m: float = field(
        default=0.015,
        metadata={
            "help": "clearance the planners, the DWA's escapes and the backup recovery keep "
            "between the footprint and the obstacle cloud [m] (what stops the robot short of a "
            "wall; the cloud is within ~5 mm of the real surface)"
        },
    )

    max_speed_mps: float = field(
        default=2.0,
        metadata={
            "help": "this base's top speed [m/s] (the Panther's rated 2.0); the mission's area "
            "sets the speed limit of the place (the world's max_speed, 1.0 indoors), and the "
            "planners drive at the lower of the two; 1.0 until an area comes"
        },
    )

    virtual_boundary: bool = field(
        default=True,
        metadata={
            "help": "keep the robot inside the mission's area of interest: its edge, ray-cast from "
            "the pose, is merged into the obstacle cloud (the executive's area message can turn it "
            "off per mission)"
        },
    )
    virtual_beams: int = field(default=360, metadata={"help": "rays of the virtual boundary scan"})
    virtual_range_m: float = field(
        default=5.0, metadata={"help": "range of the virtual boundary scan [m]"}
    )
    virtual_scan_hz: float = field(
        default=2.0, metadata={"help": "publication rate of the virtual scan, for the viewer [Hz, sim]"}
    )

    def __post_init__(self) -> None:
        if self.planner not in ("dwa", "pure_pursuit"):
            raise ValueError(f"unknown planner {self.planner!r} (dwa | pure_pursuit)")
        if not 0.0 <= self.collision_margin_m < 0.5:
            raise ValueError("collision_margin_m must be in [0, 0.5) m")
        if not 0.0 < self.max_speed_mps <= 5.0:
            raise ValueError("max_speed_mps must be in (0, 5] m/s")
        if self.virtual_beams < 8 or self.virtual_range_m <= 0:
            raise ValueError("virtual_beams must be >= 8 and virtual_range_m > 0")
