"""The coverage-planning problem every algorithm solves, and the errors it may raise.

Pure: no zenoh, msgpack or wall clock. All geometry is in *pixels of the given grid*, in image
convention (row 0 = top; see ``common.grid``). The service converts to and from the map frame.

An algorithm is a function ``plan(problem) -> np.ndarray`` returning an (N, 3) float64 array of
``[row, col, yaw_rad]`` poses in visiting order, where yaw is the *map-frame* heading
(counter-clockwise from +x = +col; +y = −row). Each pose lies in ``problem.centre_free``; consecutive
poses are joined by a path through ``problem.centre_free`` (algorithms insert intermediate poses where a
straight link would leave it). The first pose is near ``problem.start_rc``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from services.cpp_planner.map_correction import correct_free_space

MAP_CORRECTION_PARAM = "map_correction_closing_neighborhood_size"  # request param, ipa's name
MAX_MAP_CORRECTION = 50


class PlanningError(Exception):
    """Base of the typed failures; ``code`` travels in the reply."""

    code = "PLANNING_FAILED"


class InvalidRequest(PlanningError):
    code = "INVALID_REQUEST"


class NoCoverableArea(PlanningError):
    code = "NO_COVERABLE_AREA"


class StartUnreachable(PlanningError):
    code = "START_UNREACHABLE"


class PlanningTimeout(PlanningError):
    code = "TIMEOUT"


class UnknownAlgorithm(PlanningError):
    code = "UNKNOWN_ALGORITHM"


@dataclass(frozen=True)
class CoverageProblem:
    """What to cover, where the robot may go, and the robot's size, in grid pixels."""

    free: np.ndarray  # bool (H, W): traversable free space of the a-priori map (not eroded)
    target: np.ndarray  # bool (H, W): cells still to cover (a subset of ``free``)
    resolution_m: float
    robot_radius_m: float  # smallest circle containing the footprint: clearance for turning
    coverage_radius_m: float  # largest circle inside the footprint: what one pose surely covers
    start_rc: tuple[float, float]  # (row, col) of the robot now
    params: Mapping[str, float] = field(default_factory=dict)
    footprint_length_m: float = 0.0  # the rectangle along the heading; 0 = not given
    footprint_width_m: float = 0.0

    def __post_init__(self) -> None:
        """Apply ipa's map correction when ``params`` asks for it (the key is then removed).

        ``params[MAP_CORRECTION_PARAM]`` = iterations (ipa's default 2; 0 or absent = off):
        ``free`` and ``target`` become the corrected free space (``map_correction.py``), keeping
        the component that holds the start.
        """
        if MAP_CORRECTION_PARAM not in self.params:
            return
        params = dict(self.params)
        raw = params.pop(MAP_CORRECTION_PARAM)
        try:
            iterations = int(raw)
        except (TypeError, ValueError) as exc:
            raise InvalidRequest(f"{MAP_CORRECTION_PARAM}={raw!r} is not an int") from exc
        if not 0 <= iterations <= MAX_MAP_CORRECTION:
            raise InvalidRequest(f"{MAP_CORRECTION_PARAM} must be in [0, {MAX_MAP_CORRECTION}]")
        free = correct_free_space(self.free, closing_neighborhood_size=iterations,
                                  keep_rc=self.start_rc)
        object.__setattr__(self, "free", free)  # frozen: set once, before any use
        object.__setattr__(self, "target", np.asarray(self.target, bool) & free)
        object.__setattr__(self, "params", params)

    @cached_property
    def centre_free(self) -> np.ndarray:
        """Cells where the robot centre may stand and turn: ``free`` eroded by the robot radius."""
        return erode_disk(self.free, self.robot_radius_m / self.resolution_m)

    @property
    def coverage_radius_px(self) -> float:
        """The coverage radius in pixels (``px_length``)."""
        return px_length(self.coverage_radius_m, self.resolution_m)

    @property
    def grid_spacing_px(self) -> float:
        """ipa's grid spacing: coverage_radius·√2, in pixels."""
        return self.coverage_radius_m * np.sqrt(2.0) / self.resolution_m


def px_length(length_m: float, resolution_m: float) -> float:
    """``length_m`` in pixels, a ratio within 1e-9 of a whole number being that number.

    0.3 m at 0.05 m/px is 5.999999999999999 px in floating point: a disc of that radius leaves
    out every cell exactly 6 px away, which on a building map is a one-pixel rim along every
    wall, 3 % of the area, that no plan could cover."""
    ratio = length_m / resolution_m
    whole = round(ratio)
    return float(whole) if abs(ratio - whole) < 1e-9 else ratio


def erode_disk(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """Cells at least ``radius_px`` from every non-mask cell (exact Euclidean distance transform)."""
    dist = cv2.distanceTransform(_as_uint8(mask), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist > radius_px


def _as_uint8(mask: np.ndarray) -> np.ndarray:
    """``mask.astype(np.uint8)``, as a view when the mask is a contiguous bool array."""
    if mask.dtype == bool and mask.flags.c_contiguous:
        return mask.view(np.uint8)
    return mask.astype(np.uint8)


Algorithm = Callable[[CoverageProblem], np.ndarray]


def coverable_target(problem: CoverageProblem) -> np.ndarray:
    """Target cells that a footprint centred somewhere in ``centre_free`` can touch.

    A cell farther than the coverage radius from every admissible centre cannot be covered by any
    plan (it lies in the wall band), so no algorithm should chase it.
    """
    reach_px = problem.coverage_radius_px
    outside = _as_uint8(~problem.centre_free)
    dist_to_centre = cv2.distanceTransform(outside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return problem.target & problem.free & (dist_to_centre <= reach_px)
