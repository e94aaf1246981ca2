"""Atomic on-disk state of the coverage tracker: a SIGKILL loses at most one save interval.

The file is written beside its final name and renamed over it (``os.replace`` is atomic on POSIX),
so a reader sees the old state or the new one, never half of one. Pure file I/O, no bus.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

log = logging.getLogger("covnav.coverage_tracker")


@dataclass(frozen=True)
class TrackerState:
    mission_id: str
    region: np.ndarray  # bool (H, W)
    belief: np.ndarray  # uint8 (H, W) covered by the localizer's pose
    truth: np.ndarray  # uint8 (H, W) covered by ground truth
    stamp: float


def save_state(path: Path, state: TrackerState) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        np.savez_compressed(f, mission_id=np.array(state.mission_id), region=state.region,
                            belief=state.belief, truth=state.truth, stamp=np.array(state.stamp))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_state(path: Path, shape: tuple[int, int]) -> TrackerState | None:
    """The saved state if it exists and fits a map of ``shape``; None (with a log line) otherwise."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            state = TrackerState(str(data["mission_id"]), data["region"].astype(bool),
                                 data["belief"].astype(np.uint8), data["truth"].astype(np.uint8),
                                 float(data["stamp"]))
    except (OSError, KeyError, ValueError) as exc:
        log.error("cannot restore %s (%s): starting empty", path, exc)
        return None
    if state.belief.shape != shape or state.region.shape != shape:
        log.warning("saved state %s is for a %s map, this map is %s: starting empty",
                    path, state.belief.shape, shape)
        return None
    return state
