"""Planners chosen by name, and the start cell of a map: what ``covnav plan`` and the benches share.

``resolve_algorithms("all")`` or ``resolve_algorithms("grid_tsp,boustrophedon")`` gives the
``plan`` functions in the thesis' order with one message per planner that did not import;
``start_cell`` is the admissible centre cell nearest the free-space centroid, the start every
bench and ``covnav plan`` use.
"""

from __future__ import annotations

import importlib

import numpy as np

from services.cpp_planner.problem import Algorithm, UnknownAlgorithm, erode_disk

ALGORITHM_NAMES = ("grid_tsp", "boustrophedon", "neural_network", "convex_spp",
                   "energy_functional", "contour_lines")
ALGORITHMS_PACKAGE = "services.cpp_planner.algorithms"

def resolve_algorithms(requested: str) -> tuple[dict[str, Algorithm], list[str]]:
    """Planner functions by name, in the thesis' order, and one message per planner skipped."""
    available, skipped = _available_algorithms()
    if requested.strip() == "all":
        return available, skipped
    names = [n.strip() for n in requested.split(",") if n.strip()]
    unknown = [n for n in names if n not in available and n not in ALGORITHM_NAMES]
    if unknown:
        raise UnknownAlgorithm(f"unknown algorithm(s) {unknown}; known: {list(ALGORITHM_NAMES)}")
    chosen = {n: available[n] for n in names if n in available}
    return chosen, [m for m in skipped if m.split(":")[0] in names]


def _available_algorithms() -> tuple[dict[str, Algorithm], list[str]]:
    """Every planner that imports, through the package's ``names()``/``get()`` when it has them."""
    package = importlib.import_module(ALGORITHMS_PACKAGE)
    names = package.names() if callable(getattr(package, "names", None)) else ALGORITHM_NAMES
    get = getattr(package, "get", None) or import_plan
    found, skipped = {}, []
    for name in names:
        try:
            found[name] = get(name)
        except UnknownAlgorithm as exc:
            skipped.append(f"{name}: {exc}")
        except Exception as exc:  # noqa: BLE001 - a module being written may not import yet
            skipped.append(f"{name}: import failed: {exc!r}")
    return found, skipped


def import_plan(name: str) -> Algorithm:
    module_name = f"{ALGORITHMS_PACKAGE}.{name}"
    try:
        return importlib.import_module(module_name).plan
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        raise UnknownAlgorithm(f"module {module_name} does not exist yet") from exc


def start_cell(free: np.ndarray, *, robot_radius_px: float) -> tuple[float, float]:
    """The admissible centre cell nearest the free-space centroid (else the nearest free cell)."""
    centre_free = erode_disk(free, robot_radius_px)
    candidates = np.argwhere(centre_free if centre_free.any() else free)
    if len(candidates) == 0:
        return (free.shape[0] / 2.0, free.shape[1] / 2.0)
    centroid = np.argwhere(free).mean(axis=0) if free.any() else candidates.mean(axis=0)
    nearest = candidates[int(np.argmin(np.sum((candidates - centroid) ** 2, axis=1)))]
    return float(nearest[0]), float(nearest[1])
