"""navigation: a live costmap and paths round what the map lacks, for the local planner.

Reads:  covnav/<robot>/perception/cloud2d (Cloud2D, the trigger), covnav/<robot>/localizer/pose,
        covnav/<robot>/local_planner/goal (Goal), covnav/<robot>/local_planner/status, covnav/map
Writes: covnav/<robot>/navigation/path (NavPath, per goal, on a plan or a replan),
        covnav/<robot>/navigation/costmap (CostGrid, 1 Hz sim)
The core is ``services/navigation/core.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.navigation.config import NavigationConfig
from services.navigation.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("navigation", NavigationConfig, make_core, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
