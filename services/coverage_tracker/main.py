"""coverage_tracker: paints the footprint along the pose stream; publishes coverage progress.

Reads:  covnav/map (query, once), covnav/<robot>/localizer/pose (PoseEstimate, the belief),
        covnav/<robot>/sim/ground_truth (GroundTruth, for evaluation)
Writes: covnav/<robot>/coverage/progress (CoverageProgress), covnav/<robot>/coverage/map
Serves: covnav/<robot>/coverage/command (reset: a new mission with its region; status: the covered
        mask; uncovered: the still uncovered free cells of a given section)
Progress is measured over the free cells of the region (the a-priori map, not eroded). The state
is saved atomically every ``save_interval_s`` of sim time and on exit, and restored on start, so a
SIGKILL loses at most one interval. Time is the latest pose's stamp (the Node drops poses stamped
ahead of the sim clock; the schedules re-anchor when stamps go back, as after a sim restart).
The core is ``services/coverage_tracker/core.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.coverage_tracker.config import TrackerConfig
from services.coverage_tracker.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("coverage_tracker", TrackerConfig, make_core, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
