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

    def __post_init__(self) -> None:
        if self.planner not in ("dwa", "pure_pursuit"):
            raise ValueError(f"unknown planner {self.planner!r} (dwa | pure_pursuit)")
