"""localizer: publishes the robot's pose in the map frame on covnav/<robot>/localizer/pose.

method amcl (the default) — AMCL-class particle filter on odometry, perception/scan and the map;
also writes covnav/<robot>/localizer/map_from_odom and serves covnav/<robot>/localizer/command
(``set_pose`` / ``global_localise``). Nobody has to tell it where the robot starts: it takes the
simulator's initial-pose hint (covnav/<robot>/sim/initial_pose) while it has no belief, and
localises globally when none comes; see ``services/localizer/amcl_node.py``.
method odometry — dead reckoning from the initial pose (the drift baseline, no correction).
method ground_truth — a debugging aid: reads covnav/<robot>/sim/ground_truth (GroundTruth) and
republishes it as the pose, with the configured covariance. No real robot has it.
Writes: covnav/<robot>/localizer/pose (PoseEstimate), stamped with the input's stamp.
The cores are picked in ``services/localizer/core.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.localizer.config import LocalizerConfig
from services.localizer.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("localizer", LocalizerConfig, make_core, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
