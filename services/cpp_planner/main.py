"""cpp_planner: coverage path planning as a queryable (the six ipa_room_exploration planners).

Serves: covnav/<robot>/planner/coverage (CoveragePlanRequest → CoveragePlanReply)
Each query is answered in the service loop, never in the Zenoh callback. The core is
``services/cpp_planner/core.py``, the planning ``services/cpp_planner/handler.py``.
"""

from __future__ import annotations

import sys

from common.runner import run_core
from services.cpp_planner.config import PlannerConfig
from services.cpp_planner.core import make_core


def main(argv: list[str] | None = None) -> int:
    return run_core("cpp_planner", PlannerConfig, make_core, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
