"""Coverage judged against the true world, not the map: which cells of the area could be covered.

The simulator publishes ``TrueWorld`` (every obstacle the a-priori map does not show, where it
stands) at each change and once a second. The evaluator rasterises each sample on the map's grid
and keeps the cells that were blocked in *every* sample of the mission: ground the robot never
had a chance to cover. A cell blocked for a while and then freed (a box taken away, a door opened,
a walker gone by) counts as coverable. An obstacle blocks the ground under it only when its bottom
is below the robot's height (a table top above the robot does not; its legs do).

``coverage_true`` = covered cells / (free cells of the area on the map − cells blocked all along).
Cells are the map's (row 0 at the top, ``common.grid.GridSpec``). Pure: no bus.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common import messages as m
from common.grid import GridSpec
from services.sim.maps import rasterize
from services.sim.world import Obstacle


@dataclass
class TrueFree:
    """Accumulates TrueWorld samples into the cells blocked all along."""

    spec: GridSpec
    below_m: float  # an obstacle whose bottom is below this height blocks the ground under it
    always_blocked: np.ndarray | None = None  # bool (H, W); None until the first sample
    samples: int = 0
    seen_s: dict[str, tuple[float, float]] = field(default_factory=dict)  # id -> first, last
    _version: int = field(default=-1, repr=False)

    def add(self, msg: m.TrueWorld) -> None:
        self.samples += 1
        for p in msg.obstacles:
            if p.obstacle_id:
                first, _ = self.seen_s.get(p.obstacle_id, (msg.stamp, msg.stamp))
                self.seen_s[p.obstacle_id] = (first, msg.stamp)
        if msg.version == self._version and self.always_blocked is not None:
            return  # the same world again (the 1 Hz repeat)
        self._version = msg.version
        blocked = blocked_cells(self.spec, msg.obstacles, below_m=self.below_m)
        self.always_blocked = blocked if self.always_blocked is None else \
            self.always_blocked & blocked

    def coverable(self, area: np.ndarray) -> np.ndarray:
        """The cells of ``area`` not blocked all along (all of it before any sample)."""
        if self.always_blocked is None:
            return area.copy()
        return area & ~self.always_blocked


def blocked_cells(spec: GridSpec, prisms: list[m.Prism], *, below_m: float) -> np.ndarray:
    """bool (H, W): cells whose centre lies under an obstacle whose bottom is below ``below_m``."""
    obstacles = tuple(Obstacle(p.shape, p.x_m, p.y_m, p.yaw_rad, tuple(p.size_m), z_m=p.z_m)
                      for p in prisms if p.z_m < below_m)
    return rasterize(obstacles, spec)
