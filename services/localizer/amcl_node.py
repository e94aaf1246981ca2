"""The localizer's ``amcl`` method: the particle filter between the bus and the pose stream.

Reads:  covnav/map (once, at start), covnav/<robot>/sim/odom (Odometry),
        covnav/<robot>/perception/scan (LaserScan), covnav/<robot>/sim/initial_pose
        (InitialPose, the simulator's initial-pose hint; taken only while there is no belief).
Writes: covnav/<robot>/localizer/pose (PoseEstimate, source "amcl"): by default at every
        odometry sample (map_from_odom ∘ odom, stamped with the odometry's stamp, 50 Hz in the
        sim) so that consumers paced by the pose run at that rate; with
        ``--no-pose-at-odom-rate`` once per scan with the scan's stamp (10 Hz);
        covnav/<robot>/localizer/map_from_odom (MapFromOdom) once per scan, scan stamp.
Serves: covnav/<robot>/localizer/command (LocalizerCommand → Reply): ``set_pose`` re-initialises
        at a pose with a covariance, ``global_localise`` spreads the belief over the free space
        (from a shell: ``python -m services.localizer.command global_localise``; at start:
        ``--start-global``). Kidnap recovery without a command: random-particle injection
        (AmclConfig.use_recovery, α_slow / α_fast) when the scan stops matching the belief.

Where the belief starts (``services/localizer/initial_pose.py``): ``--initial-pose x,y,yaw`` if
given; else the initial-pose hint, whenever it comes while there is no belief; with no hint
within ``--initial-pose-wait-s`` of sim time, global localisation. A command always wins.

Per scan: the odometry at the scan's stamp (interpolated in a short history), the scan's returns
as base-frame points, ``ParticleFilter.update`` (it filters only after the robot moved enough),
then the pose ``map_from_odom ∘ odom`` so the output follows odometry between filter updates.
Bad input (NaN / −inf ranges, a scan longer than a turn, odometry going back in time, no
odometry near a scan, an initial pose outside the map) raises an ``AmclInputError`` before the
filter changes; the core reports it (``Inputs.reject``: logged once, counted). Until the filter has
a belief the pose is published with ``valid=False``. Time comes only from message stamps; when sim
time starts again (the sim restarted: ``Node.time_restarts``), the odometry history and the belief
start again as at process start, from the inputs that follow.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from common import messages as m
from common.grid import OccupancyMap
from common.runner import Input, Inputs, Out, Spec
from services.localizer.amcl import (
    AmclConfig,
    AmclInputError,
    InitialPoseError,
    ParticleFilter,
    ScanInputError,
    points_from_ranges,
)
from services.localizer.amcl.particle_filter import RecoveryStats
from services.localizer.amcl.pose2d import compose
from services.localizer.config import LocalizerConfig
from services.localizer.initial_pose import StartAction, StartPolicy
from services.localizer.odom_history import OdomHistory

log = logging.getLogger("covnav.localizer")
SOURCE = "amcl"
FULL_TURN_RAD = 2.0 * math.pi
UNKNOWN_COV = np.diag([1e6, 1e6, math.pi**2])  # reported while there is no belief
ODOM_QUEUE = 512  # odometry samples between two steps


class AmclCore:
    """The amcl method on the runner (``common.runner``). Paced by the odometry (every sample
    queued; the pose at the newest one) or, with ``--no-pose-at-odom-rate``, by the scans (the
    odometry queued beside them); the newest scan is filtered at the next step either way."""

    def __init__(self, occ_map: OccupancyMap, cfg: LocalizerConfig) -> None:
        self.cfg = cfg
        trigger = "odom" if cfg.pose_at_odom_rate else "scan"
        self.spec = Spec(
            inputs=(Input("odom", queue=ODOM_QUEUE, max_age_s=0), Input("scan", max_age_s=0),
                    Input("initial_pose", max_age_s=0)),
            trigger=trigger, outputs=("pose", "map_from_odom"), serves=("localizer_cmd",))
        self.loc = AmclLocalizer(occ_map, cfg)
        self.rejects: list[tuple[str, str]] = []  # refused outside a step, reported with the next
        self._start()

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        for where, reason in self.rejects:
            inputs.reject(where, reason)
        self.rejects.clear()
        loc, out = self.loc, list[Out]()
        fed = self._feed_odometry(inputs)
        if not loc.has_belief and (reason := loc.start(inputs.latest("initial_pose"))):
            inputs.reject("initial_pose", reason)
        scans = inputs.new("scan")
        if scans:
            try:
                result: Outputs | None = loc.on_scan(scans[-1])
            except AmclInputError as exc:
                inputs.reject("scan", str(exc))
                result = None
            if result is not None and result.correction is not None:
                out.append(("map_from_odom", result.correction))
            if result is not None and not self.cfg.pose_at_odom_rate:
                return [*out, ("pose", result.pose)]
        pose = loc.pose_at_latest_odom() if self.cfg.pose_at_odom_rate and fed else None
        return [*out, ("pose", pose)] if pose is not None else out

    def handle(self, name: str, cmd: m.LocalizerCommand, now_s: float) -> m.Reply:
        reply = self.loc.handle(cmd)
        if not reply.ok:
            self.rejects.append(("localizer_cmd", reply.message))
        return reply

    def invalid(self, name: str, reason: str) -> m.Reply:
        return m.Reply(stamp=self.loc.latest_stamp, code="INVALID_REQUEST", message=reason)

    def on_time_restart(self) -> None:
        """The odometry history and the belief start again as at process start."""
        self.loc.restart()
        log.warning("amcl: sim time started again: odometry history and belief restart")
        self._start()

    def _feed_odometry(self, inputs: Inputs) -> int:
        """Hand the new odometry samples to the localizer; how many it accepted."""
        accepted = 0
        for msg in inputs.new("odom"):
            try:
                self.loc.add_odometry(msg)
                accepted += 1
            except AmclInputError as exc:
                inputs.reject("odom", str(exc))
        return accepted

    def _start(self) -> None:
        cfg, loc = self.cfg, self.loc
        if cfg.start_global:
            loc.global_localise()
            log.info("amcl: global localisation at start")
        elif cfg.initial_pose:
            pose = np.array(cfg.initial_pose, dtype=float)
            try:
                loc.set_pose(pose, loc.initial_covariance)
                log.info("amcl: initial pose (%.2f, %.2f, %.3f) from --initial-pose", *pose)
            except InitialPoseError as exc:
                self.rejects.append(("initial_pose/config",
                                     f"{exc}; the hint or global localisation"))
        else:
            log.info("amcl: waiting for the initial-pose hint (global localisation after %.1f s "
                     "sim)", cfg.initial_pose_wait_s)


@dataclass(frozen=True)
class Outputs:
    pose: m.PoseEstimate
    correction: m.MapFromOdom | None  # None while there is no belief


class AmclLocalizer:
    """Bus-free message handling around a ``ParticleFilter``: messages in, messages out."""

    def __init__(self, occ_map: OccupancyMap, cfg: LocalizerConfig,
                 amcl: AmclConfig | None = None) -> None:
        self._occ_map, self._cfg, self._amcl = occ_map, cfg, amcl or cfg.amcl()
        self.initial_covariance = np.diag(
            [cfg.initial_std_xy_m**2, cfg.initial_std_xy_m**2, cfg.initial_std_yaw_rad**2])
        self.restart()

    def restart(self) -> None:
        """Forget the odometry history and the belief, as a new process would (sim time started
        again); the initial pose is to be set again."""
        self._pf = ParticleFilter(self._occ_map, self._amcl, np.random.default_rng(self._cfg.seed))
        self._odom = OdomHistory(span_s=self._cfg.odom_history_s, max_gap_s=self._cfg.max_odom_gap_s)
        self._has_belief = False
        self._start = StartPolicy(wait_s=self._cfg.initial_pose_wait_s)

    @property
    def has_belief(self) -> bool:
        """An initial pose, a command or global localisation has given the filter particles."""
        return self._has_belief

    @property
    def last_recovery(self) -> RecoveryStats | None:
        """The particle filter's recovery at its last resampling (w_slow, w_fast, injected)."""
        return self._pf.last_recovery

    @property
    def latest_stamp(self) -> float:
        return max(0.0, self._odom.latest_stamp)

    def set_pose(self, pose: np.ndarray, cov: np.ndarray) -> None:
        """InitialPoseError (filter unchanged): pose off the map, or cov not a 3×3 PSD matrix."""
        self._pf.initialise(pose, cov)
        self._has_belief = True

    def start(self, hint: m.InitialPose | None) -> str:
        """Without a belief: start from ``hint`` (moved on by the odometry since its stamp), or
        localise globally once the wait for a hint is over (StartPolicy). Returns why a hint was
        refused ("" otherwise); a refused hint makes the next call localise globally."""
        decision = self._start.decide(has_belief=self._has_belief, hint=hint,
                                      odom=self._odom.latest)
        if decision.action is StartAction.HINT and decision.pose is not None:
            try:
                self.set_pose(decision.pose, self.initial_covariance)
            except InitialPoseError as exc:
                self._start.refuse_hint(str(exc))
                return str(exc)
            log.info("amcl: initial pose (%.2f, %.2f, %.3f) from the %s", *decision.pose,
                     decision.reason)
        elif decision.action is StartAction.GLOBAL:
            self.global_localise()
            log.info("amcl: global localisation: %s", decision.reason)
        return ""

    def global_localise(self) -> None:
        self._pf.global_localise()
        self._has_belief = True

    def handle(self, cmd: m.LocalizerCommand) -> m.Reply:
        """Answer one command; a refused one leaves the filter as it was."""
        stamp = self.latest_stamp
        if cmd.action == "global_localise":
            self.global_localise()
            return m.Reply(stamp=stamp, message="global localisation started")
        if cmd.action != "set_pose":
            return m.Reply(stamp=stamp, code="UNKNOWN_ACTION", message=f"action {cmd.action!r}")
        try:
            self.set_pose(np.array([cmd.x_m, cmd.y_m, cmd.yaw_rad]), cmd.covariance)
        except InitialPoseError as exc:
            return m.Reply(stamp=stamp, code="POSE_REJECTED", message=str(exc))
        return m.Reply(stamp=stamp, message=f"pose set to ({cmd.x_m:.2f}, {cmd.y_m:.2f})")

    def add_odometry(self, msg: m.Odometry) -> None:
        """StampError when the sample does not move forward in time."""
        self._odom.add(msg.stamp, (msg.x_m, msg.y_m, msg.yaw_rad))

    def pose_at_latest_odom(self) -> m.PoseEstimate | None:
        """map_from_odom ∘ the newest odometry sample, stamped with it; None without a belief."""
        map_from_odom, estimate = self._pf.map_from_odom, self._pf.estimate
        latest = self._odom.latest
        if not self._has_belief or map_from_odom is None or estimate is None or latest is None:
            return None
        stamp, odom = latest
        return _pose_msg(stamp, compose(map_from_odom, odom), estimate.covariance, valid=True)

    def on_scan(self, scan: m.LaserScan) -> Outputs:
        """Filter one scan; AmclInputError (filter unchanged) for unusable scans or stamps."""
        odom = self._odom.pose_at(scan.stamp)
        points = scan_points(scan) if scan.valid else np.zeros((0, 2))
        if not self._has_belief:
            return Outputs(_pose_msg(scan.stamp, odom, UNKNOWN_COV, valid=False), None)
        before = self._pf.last_recovery
        self._pf.update(odom, points, stamp=scan.stamp)
        if (rec := self._pf.last_recovery) is not before and rec is not None and rec.injected:
            log.info("amcl: injected %d particles (%d of them trickled) at %.2f s (p_random "
                     "%.2f; best drawn %.3f vs belief %.3f log-likelihood per beam)",
                     rec.injected, rec.trickled, rec.stamp, rec.p_random, rec.candidate_ll,
                     rec.best_ll)
        map_from_odom = self._pf.map_from_odom
        estimate = self._pf.estimate
        if map_from_odom is None or estimate is None:  # first scan after (re)initialisation
            return Outputs(_pose_msg(scan.stamp, odom, UNKNOWN_COV, valid=False), None)
        pose = compose(map_from_odom, odom)
        correction = m.MapFromOdom(stamp=scan.stamp, x_m=float(map_from_odom[0]),
                                   y_m=float(map_from_odom[1]), yaw_rad=float(map_from_odom[2]),
                                   source=SOURCE)
        return Outputs(_pose_msg(scan.stamp, pose, estimate.covariance, valid=scan.valid),
                       correction)


def scan_points(scan: m.LaserScan) -> np.ndarray:
    """(K, 2) base-frame points of a scan's returns; ScanInputError for an unusable scan."""
    n = scan.ranges.size
    if scan.ranges.ndim != 1 or n == 0:
        raise ScanInputError(f"scan has {scan.ranges.shape} ranges")
    if not 0.0 < scan.angle_increment_rad or n * scan.angle_increment_rad > FULL_TURN_RAD + 1e-6:
        raise ScanInputError(
            f"{n} ranges at {scan.angle_increment_rad:.5f} rad do not fit in one turn")
    if (scan.ranges < 0).any():
        raise ScanInputError("scan has negative ranges")
    angles = scan.angle_min_rad + scan.angle_increment_rad * np.arange(n)
    return points_from_ranges(scan.ranges, angles, range_max_m=scan.range_max_m)


def _pose_msg(stamp: float, pose: np.ndarray, cov: np.ndarray, *, valid: bool) -> m.PoseEstimate:
    return m.PoseEstimate(stamp=stamp, x_m=float(pose[0]), y_m=float(pose[1]),
                          yaw_rad=float(pose[2]), covariance=np.asarray(cov, np.float64),
                          source=SOURCE, valid=valid)

