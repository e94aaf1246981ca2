"""sim: pybullet world + Panther-class robot + OS0-like lidar, and the owner of time.

Reads:  covnav/<robot>/cmd_vel (CmdVel)
Writes: covnav/<robot>/sim/clock, sim/lidar/points, sim/odom, sim/ground_truth,
        sim/initial_pose (the world's start as an initial-pose hint, 1 Hz, the same stamp-0 message
        each time, until a teleport withdraws it)
Serves: covnav/map (the world's a-priori map + area of interest), covnav/<robot>/sim/obstacles
        (add / remove / clear unmapped obstacles; pause / resume / step sim time)
Also writes the map as PNG + YAML (map_server conventions) and the area-of-interest mask under
--map-dir. See services/sim/README.md for the models, worlds, scenarios and their parameters.
Not on ``common.runner``: the sim owns time (it stamps the clock the cores are paced by) and
paces itself against the wall clock, so its loop (``services/sim/runner.py``) is its own.
"""

from __future__ import annotations

import sys

from common.service import run
from services.sim.config import SimConfig
from services.sim.runner import make_loop


def main(argv: list[str] | None = None) -> int:
    return run("sim", SimConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
