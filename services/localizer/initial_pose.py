"""Where a localizer's belief starts when nobody tells it: the initial-pose hint, else global
localisation. Pure: no bus, time only from odometry stamps.

The order, for the amcl method (``AmclLocalizer.start``):
1. A ``set_pose`` or ``global_localise`` command always wins, whenever it comes: it gives the
   filter a belief, and a localizer with a belief never looks at the hint again.
2. While there is no belief, the first initial-pose hint (``InitialPose``: the map pose of the
   robot at the hint's stamp and the odometry it read then) starts it, moved on by the odometry
   since then — ``pose_from_hint``. The hint may be old (a localizer started or restarted after
   the robot moved): map_from_odom holds as long as odometry has not been fooled (a teleport
   withdraws the sim's hint).
3. No hint within ``wait_s`` sim seconds of the first odometry sample this localizer saw, or a
   hint it cannot use (off the map): global localisation.
An explicit initial pose (the ``initial_pose`` option) is set before any of this; it is the
belief, so the hint is ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from common import messages as m
from services.localizer.amcl.pose2d import compose, relative


class StartAction(str, Enum):
    KEEP = "keep"  # a belief exists (or cannot be had yet): nothing to do
    WAIT = "wait"  # no belief, no hint yet, still within the wait
    HINT = "hint"  # start at the hint, moved on by odometry
    GLOBAL = "global"  # no usable hint within the wait: global localisation


@dataclass(frozen=True)
class StartDecision:
    action: StartAction
    pose: np.ndarray | None = None  # HINT: (x, y, yaw) in the map frame at the newest odometry
    reason: str = ""


def pose_from_hint(hint: m.InitialPose, odom_now: np.ndarray) -> np.ndarray:
    """The robot's map pose now: hint pose ⊕ (odometry moved since the hint)."""
    at_hint = np.array([hint.x_m, hint.y_m, hint.yaw_rad])
    odom_at_hint = np.array([hint.odom_x_m, hint.odom_y_m, hint.odom_yaw_rad])
    return compose(at_hint, relative(odom_at_hint, np.asarray(odom_now, dtype=float)))


class StartPolicy:
    """Decides, step by step while there is no belief, between waiting, the hint and global."""

    def __init__(self, *, wait_s: float) -> None:
        if not wait_s >= 0:
            raise ValueError(f"wait_s must be >= 0, got {wait_s}")
        self._wait_s = wait_s
        self._first_stamp = math.nan
        self._hint_refused = ""

    def decide(self, *, has_belief: bool, hint: m.InitialPose | None,
               odom: tuple[float, np.ndarray] | None) -> StartDecision:
        """``odom``: (stamp, pose) of the newest odometry sample, None before the first."""
        if has_belief or odom is None:
            return StartDecision(StartAction.KEEP)
        stamp, odom_pose = odom
        if math.isnan(self._first_stamp):
            self._first_stamp = stamp
        if self._hint_refused:
            return StartDecision(StartAction.GLOBAL, reason=self._hint_refused)
        if hint is not None:
            return StartDecision(StartAction.HINT, pose_from_hint(hint, odom_pose),
                                 reason=f"initial-pose hint ({hint.source or 'unnamed'}, "
                                        f"stamp {hint.stamp:.2f} s)")
        waited_s = stamp - self._first_stamp
        if waited_s >= self._wait_s:
            return StartDecision(StartAction.GLOBAL,
                                 reason=f"no initial-pose hint within {waited_s:.1f} s sim")
        return StartDecision(StartAction.WAIT)

    def refuse_hint(self, reason: str) -> None:
        """The hint could not be used (e.g. off the map): the next decision is GLOBAL."""
        self._hint_refused = f"initial-pose hint refused: {reason}"
