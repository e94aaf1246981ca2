"""The localizer's ``odometry`` method: dead reckoning from the initial pose, no correction.

Reads:  covnav/<robot>/sim/odom (Odometry), covnav/<robot>/sim/initial_pose (InitialPose).
Writes: covnav/<robot>/localizer/pose (PoseEstimate, source "odometry") once per odometry
        sample, stamped with it: the start composed with the odometry moved since. The start is
        ``--initial-pose`` at the first sample, else the initial-pose hint (its pose at its own
        odometry reading); there is no global localisation to fall back on, so without either
        nothing is published (warned once after ``initial_pose_wait_s``). It is the baseline
        that shows how far odometry alone drifts (``covnav bench localizer --mission`` runs it
        beside amcl). Samples that go back in time are dropped and counted
        (``REWIND_AFTER`` of them in order among themselves are taken as the time again, as in
        ``OdomHistory``). When sim time starts again (``Node.time_restarts``), dead reckoning
        starts again: from ``--initial-pose``, or from the new run's hint.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from common import messages as m
from common.runner import Input, Inputs, Out, Spec
from services.localizer.amcl import StampError
from services.localizer.amcl.pose2d import compose, relative
from services.localizer.config import LocalizerConfig
from services.localizer.odom_history import REWIND_AFTER

SOURCE = "odometry"
ODOM_QUEUE = 512  # odometry samples between two steps
log = logging.getLogger("covnav.localizer")


class OdometryCore:
    """The odometry method on the runner (``common.runner``): every odometry sample in (the
    trigger, queued), a dead-reckoned pose out for each, once a start is known."""

    def __init__(self, cfg: LocalizerConfig) -> None:
        self.cfg = cfg
        self.spec = Spec(inputs=(Input("odom", queue=ODOM_QUEUE, max_age_s=0),
                                 Input("initial_pose", max_age_s=0)),
                         trigger="odom", outputs=("pose",))
        self.cov = np.diag([cfg.initial_std_xy_m**2, cfg.initial_std_xy_m**2,
                            cfg.initial_std_yaw_rad**2])
        self.reckoner = DeadReckoning(np.array(cfg.initial_pose)) if cfg.initial_pose else None
        self.first_stamp = math.nan
        self.warned = False

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        out: list[Out] = []
        for msg in inputs.new("odom"):
            reckoner = self.reckoner or self._from_hint(msg.stamp, inputs.latest("initial_pose"))
            if reckoner is None:
                continue
            try:
                x, y, yaw = reckoner.pose_in_map(msg)
            except StampError as exc:
                inputs.reject("odom", str(exc))
                continue
            out.append(("pose", m.PoseEstimate(stamp=msg.stamp, x_m=x, y_m=y, yaw_rad=yaw,
                                               covariance=self.cov, source=SOURCE)))
        return out

    def on_time_restart(self) -> None:
        """Sim time started again (the runner dropped the old run's odometry and hint)."""
        if self.reckoner is not None and self.cfg.initial_pose:
            self.reckoner.restart()
        else:
            self.reckoner = None
        self.first_stamp, self.warned = math.nan, False
        log.warning("odometry: sim time started again: dead reckoning starts again")

    def _from_hint(self, stamp: float, hint: m.InitialPose | None) -> DeadReckoning | None:
        if hint is not None:
            log.info("odometry: starting from the initial-pose hint (%.2f, %.2f, %.3f)",
                     hint.x_m, hint.y_m, hint.yaw_rad)
            self.reckoner = DeadReckoning.from_hint(hint)
            return self.reckoner
        if math.isnan(self.first_stamp):
            self.first_stamp = stamp
        if stamp - self.first_stamp >= self.cfg.initial_pose_wait_s and not self.warned:
            self.warned = True
            log.warning("odometry: no initial-pose hint within %.1f s sim and no --initial-pose: "
                        "no pose until a hint arrives", self.cfg.initial_pose_wait_s)
        return None


class DeadReckoning:
    """Map pose = start pose ⊕ (odometry moved since the start): the start's odometry is
    ``odom_at_start``, or the first sample when that is None."""

    def __init__(self, start_in_map: np.ndarray, odom_at_start: np.ndarray | None = None) -> None:
        self._start_in_map = start_in_map
        self._odom_at_start = odom_at_start
        self.restart()

    def restart(self) -> None:
        """Start again at the start pose from the next sample (sim time started again)."""
        self._first_odom: np.ndarray | None = self._odom_at_start
        self._last_stamp = -math.inf
        self._refused: list[float] = []  # stamps of the current run of refused samples

    @classmethod
    def from_hint(cls, hint: m.InitialPose) -> DeadReckoning:
        return cls(np.array([hint.x_m, hint.y_m, hint.yaw_rad]),
                   np.array([hint.odom_x_m, hint.odom_y_m, hint.odom_yaw_rad]))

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
