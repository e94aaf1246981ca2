"""The local planners the service can run and each one's top forward speed, read from its config
(the one place those speeds are defaulted): what a mission's physical time limit divides by."""

from __future__ import annotations

from services.local_planner.dwa import DwaConfig
from services.local_planner.pure_pursuit import PurePursuitConfig

PLANNERS = ("dwa", "pure_pursuit")


def max_speed_mps(planner: str, speed_limit_mps: float | None = None) -> float:
    """The fastest the planner ever drives forward [m/s] under the place's speed limit (None:
    the planners' default, 1.0): the DWA samples up to the limit; pure pursuit regulates down
    from its desired speed, scaled with the limit (``goals.make_planner``)."""
    if planner == "dwa":
        return DwaConfig().kinematics.max_v_mps if speed_limit_mps is None else speed_limit_mps
    if planner == "pure_pursuit":
        cfg = PurePursuitConfig()
        scale = 1.0 if speed_limit_mps is None else speed_limit_mps / cfg.kinematics.max_v_mps
        return min(cfg.desired_v_mps, cfg.kinematics.max_v_mps) * scale
    raise ValueError(f"unknown local planner {planner!r} ({' | '.join(PLANNERS)})")
