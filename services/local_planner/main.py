"""local_planner: drives to one waypoint goal at a time (or through the goal and the waypoints
streamed ahead of it: continuous execution), avoiding what the map does not show.

Reads:  covnav/<robot>/localizer/pose (PoseEstimate), covnav/<robot>/perception/cloud2d (Cloud2D),
        covnav/<robot>/sim/odom (Odometry: measured velocity), covnav/<robot>/local_planner/goal,
        covnav/<robot>/executive/area (AreaOfInterest: the virtual boundary),
        covnav/<robot>/navigation/path (NavPath: a path round what the map lacks, optional)
Writes: covnav/<robot>/cmd_vel (CmdVel, 20 Hz sim), covnav/<robot>/local_planner/status,
        covnav/<robot>/local_planner/virtual_scan (LaserScan, for the viewer)
Paced by the pose stream; stops (zero command) when the pose or the cloud is stale or invalid.
With the virtual boundary on, the area's edge is avoided like a wall and goals outside the area
are refused (ABORTED). The core is ``services/local_planner/core.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.local_planner.config import LocalPlannerConfig
from services.local_planner.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("local_planner", LocalPlannerConfig, make_core, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
