"""The localizer's ``odometry`` method: dead reckoning from the initial pose, no correction.

Reads:  covnav/<robot>/sim/odom (Odometry).
Writes: covnav/<robot>/localizer/pose (PoseEstimate, source "odometry") once per odometry
        sample, stamped with it: the configured initial pose composed with the odometry moved
        since the first sample. It is the baseline that shows how far odometry alone drifts
        (``covnav bench localizer --mission`` runs it beside amcl). Samples that go back in time
        are dropped and counted (``REWIND_AFTER`` of them in order among themselves are taken as
        the time again, as in ``OdomHistory``). When sim time starts again (``Node.time_restarts``), dead
        reckoning starts again from the initial pose.
"""

from __future__ import annotations

import math

import numpy as np

from common import messages as m
from common.bus import Fifo, Node
from services.localizer.amcl import StampError
from services.localizer.amcl.pose2d import compose, relative
from services.localizer.config import LocalizerConfig
from services.localizer.odom_history import REWIND_AFTER

SOURCE = "odometry"


def make_odometry_loop(node: Node, cfg: LocalizerConfig):
    odom = node.subscribe("odom", Fifo[m.Odometry](512))
    pose_pub = node.publisher("pose")
    reckoner = DeadReckoning(np.array([cfg.initial_x_m, cfg.initial_y_m, cfg.initial_yaw_rad]))
    cov = np.diag([cfg.initial_std_xy_m**2, cfg.initial_std_xy_m**2, cfg.initial_std_yaw_rad**2])
    restarts = [node.time_restarts]

    def step(timeout_s: float) -> bool:
        if node.time_restarts != restarts[0]:
            restarts[0] = node.time_restarts
            odom.drain()
            reckoner.restart()
        msg = odom.get(timeout_s)
        if msg is None:
            return False
        try:
            x, y, yaw = reckoner.pose_in_map(msg)
        except StampError as exc:
            node.drops.reject("odom", str(exc))
            return False
        pose_pub.put(m.PoseEstimate(stamp=msg.stamp, x_m=x, y_m=y, yaw_rad=yaw, covariance=cov,
                                    source=SOURCE))
        return True

    return step


class DeadReckoning:
    """Map pose = start pose ⊕ (odometry moved since the first sample)."""

    def __init__(self, start_in_map: np.ndarray) -> None:
        self._start_in_map = start_in_map
        self.restart()

    def restart(self) -> None:
        """Start again at the start pose from the next sample (sim time started again)."""
        self._first_odom: np.ndarray | None = None
        self._last_stamp = -math.inf
        self._refused: list[float] = []  # stamps of the current run of refused samples

    def pose_in_map(self, msg: m.Odometry) -> tuple[float, float, float]:
        """StampError (state unchanged) when the sample does not move forward in time."""
        if msg.stamp <= self._last_stamp:
            if self._refused and msg.stamp <= self._refused[-1]:
                self._refused.clear()
            self._refused.append(msg.stamp)
            if len(self._refused) < REWIND_AFTER:
                raise StampError(f"odometry stamp {msg.stamp:.3f} does not follow "
                                 f"{self._last_stamp:.3f}")
        self._refused.clear()
        odom = np.array([msg.x_m, msg.y_m, msg.yaw_rad])
        self._first_odom = odom if self._first_odom is None else self._first_odom
        self._last_stamp = msg.stamp
        x, y, yaw = compose(self._start_in_map, relative(self._first_odom, odom))
        return float(x), float(y), float(yaw)
