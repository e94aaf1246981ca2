"""The coverage planners, named and numbered as the thesis' Table 5.1.

Modules are imported on first use, so a planner's import cost is paid only by those who use it.
"""

from __future__ import annotations

import importlib

from services.cpp_planner.problem import Algorithm, UnknownAlgorithm

THESIS_NUMBERS = {
    "grid_tsp": 1,
    "boustrophedon": 2,
    "neural_network": 3,
    "convex_spp": 4,
    "energy_functional": 5,
    "contour_lines": 6,
}


# Not coverage planners of their own: passes the executive asks for to finish what they leave.
FINISHING_PASSES = {
    "wall_lanes": "services.cpp_planner.wall_lanes",  # the footprint's side along the walls
}


def names() -> list[str]:
    """The six coverage planners (the finishing passes are not among them)."""
    return list(THESIS_NUMBERS)


def get(name: str) -> Algorithm:
    """The ``plan`` function of algorithm ``name``; UnknownAlgorithm lists the known ones."""
    if name in FINISHING_PASSES:
        return importlib.import_module(FINISHING_PASSES[name]).plan
    if name not in THESIS_NUMBERS:
        raise UnknownAlgorithm(f"unknown algorithm {name!r}; known: "
                               f"{', '.join([*THESIS_NUMBERS, *FINISHING_PASSES])}")
    try:
        module = importlib.import_module(f"services.cpp_planner.algorithms.{name}")
    except ModuleNotFoundError as exc:
        raise UnknownAlgorithm(f"algorithm {name!r} is not available in this build: {exc}") from exc
    return module.plan
