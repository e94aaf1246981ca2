"""The local planners the service can run and each one's top forward speed, read from its config
(the one place those speeds are defaulted): what a mission's physical time limit divides by."""

from __future__ import annotations

from services.local_planner.dwa import DwaConfig
from services.local_planner.pure_pursuit import PurePursuitConfig

PLANNERS = ("dwa", "pure_pursuit")


def max_speed_mps(planner: str) -> float:
    """The fastest the planner ever drives forward [m/s]: the DWA samples up to the base's
    limit; pure pursuit regulates down from its desired speed, itself capped by the base."""
    if planner == "dwa":
        return DwaConfig().kinematics.max_v_mps
    if planner == "pure_pursuit":
        cfg = PurePursuitConfig()
        return min(cfg.desired_v_mps, cfg.kinematics.max_v_mps)
    raise ValueError(f"unknown local planner {planner!r} ({' | '.join(PLANNERS)})")
