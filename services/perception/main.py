"""perception: lidar points → filtered 2D laser scan and voxelised 2D obstacle cloud.

Reads:  covnav/<robot>/sim/lidar/points (LidarPoints), covnav/<robot>/sim/clock (Clock)
Writes: covnav/<robot>/perception/scan (LaserScan), covnav/<robot>/perception/cloud2d (Cloud2D)
Outputs carry the input's stamp. When no lidar revolution arrived for ``max_input_age_s`` of sim
time, an empty scan and cloud with ``valid=False`` are published instead of going silent (when
sim time starts again, the wait starts again too). Lidar stamps ahead of the sim clock are dropped
by the Node. The core is ``services/perception/core.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.perception.config import PerceptionServiceConfig
from services.perception.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("perception", PerceptionServiceConfig, make_core, argv,
                    description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
