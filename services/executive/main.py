"""executive: the mission behaviour tree — split the area into sections, plan, execute, replan
what is still uncovered, until nothing coverable is left.

Reads:  covnav/map (query, once), covnav/<robot>/sim/clock, covnav/<robot>/localizer/pose,
        covnav/<robot>/local_planner/status; queries covnav/<robot>/coverage/command and
        covnav/<robot>/planner/coverage
Writes: covnav/<robot>/local_planner/goal, covnav/<robot>/executive/plan,
        covnav/<robot>/executive/state (mission state + tree snapshot),
        covnav/<robot>/executive/area (the mission's area of interest, at the state rate)
Serves: covnav/<robot>/executive/mission (start | pause | resume | cancel | status)
Files:  the mission checkpoint at ``checkpoint_path`` (written atomically; resumed on start
        unless ``--fresh``: ``services/executive/checkpoint.py``)
The tree ticks at ``tick_hz`` of sim time, paced by the clock (the Node refuses clock samples
that jump without a declared reset; the pacing re-anchors when the sim restarts). The core is
``services/executive/core.py``, the tree ``services/executive/tree.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.executive.config import ExecutiveConfig
from services.executive.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("executive", ExecutiveConfig, make_core, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
