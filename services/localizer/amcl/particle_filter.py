"""AMCL-class Monte Carlo localisation on a known occupancy map.

Augmented MCL with KLD-adaptive sample size: Thrun, Burgard, Fox, Probabilistic Robotics,
Table 8.3 (random-particle injection driven by the short/long-term average likelihood ratio) and
Fox 2003 (KLD-sampling), as in ROS/Nav2 ``amcl``. Per filter update:
  1. move every particle by the odometry step (``motion_model``) — only after the robot moved
     ``update_min_d_m`` or turned ``update_min_a_rad`` since the last update;
  2. weight by the likelihood field of at most ``max_beams`` scan points (``likelihood_field``);
  3. report the weighted estimate (``estimate``) and the map → odom correction;
  4. every ``resample_interval`` updates: low-variance resampling, random free-space particles
     with probability max(0, 1 − w_fast / w_slow), then KLD trimming to the needed count.
     With ``injection_candidates`` > 0 the random particles are the best-scoring of that many
     uniform candidates each, scored against the current scan (``_inject``). Two guards
     (ours): no injection while p_random ≤ ``injection_min_p``, and the evidence gate
     (``injection_gate_margin``): the drawn particles enter only when the best of them fits
     the scan better than the belief's best particle by that log-likelihood per beam, or
     when that best particle has fitted ``injection_poor_fit_nats`` below its usual level for
     ``injection_poor_fit_updates`` updates in a row (a kidnapped belief on a mediocre pose). The
     averages dip whenever the cloud spreads, also while it is right; in a symmetric room the
     mirror poses then fit as well as the belief and, without the gate, won (false
     relocalisations). The ``injection_copied`` best drawn particles enter as
     ``injection_copies`` copies each, so that a candidate on the true pose outlives the next
     motion noise. The trickle (``injection_trickle``): at a resampling that injected nothing,
     a few scored candidates, near the estimate and uniform, and those of them that pass the
     gate's margin enter (a filter settled on a wrong mode has no dip left to inject from).
     ``last_recovery`` / ``injected_total`` / ``gated_total`` report it.

The average likelihood that drives recovery is the weighted mean over particles of the per-beam
geometric-mean likelihood exp(log L / K), so it does not depend on the beam or particle count
(AMCL divides the total weight by the particle count instead). No wall clock: time is the
``stamp`` given with each input. Inputs that fail validation raise an ``AmclInputError`` before
anything changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.grid import OccupancyMap
from services.localizer.amcl.config import AmclConfig
from services.localizer.amcl.errors import (
    InitialPoseError,
    NotInitialisedError,
    OdometryInputError,
    ScanInputError,
    StampError,
)
from services.localizer.amcl.estimate import Estimate, weighted_estimate
from services.localizer.amcl.free_space import FreeSpaceSampler
from services.localizer.amcl.kld import kld_sample_count
from services.localizer.amcl.likelihood_field import LikelihoodField
from services.localizer.amcl.motion_model import OdometryNoise, sample_odometry_motion
from services.localizer.amcl.pose2d import compose, invert, relative
from services.localizer.amcl.resampling import low_variance_indices

INJECTION_CHUNK = 8192


@dataclass(frozen=True)
class RecoveryStats:
    """What the recovery did at one resampling (``ParticleFilter.last_recovery``).

    ``best_ll`` / ``candidate_ll``: mean log-likelihood per beam of the best current particle
    and of the best injection candidate (NaN when none was drawn), on the update's beams."""

    stamp: float
    w_slow: float
    w_fast: float
    p_random: float
    drawn: int  # injection candidates drawn at this resampling
    injected: int  # particles put into the set: drawn ones (all without the gate) or trickled
    best_ll: float
    candidate_ll: float
    trickled: int = 0  # of the injected, from the trickle (AmclConfig.injection_trickle)


class ParticleFilter:
    """``update(odom, scan points, stamp=...)`` → ``Estimate`` when an update was due, else None."""

    def __init__(self, occ_map: OccupancyMap, cfg: AmclConfig, rng: np.random.Generator) -> None:
        self._cfg, self._rng, self._spec = cfg, rng, occ_map.spec
        self._field = LikelihoodField.from_map(
            occ_map, z_hit=cfg.z_hit, z_rand=cfg.z_rand, sigma_hit_m=cfg.sigma_hit_m,
            max_dist_m=cfg.laser_likelihood_max_dist_m, range_max_m=cfg.laser_max_range_m,
        )  # fmt: skip
        self._free = FreeSpaceSampler(occ_map)
        self._injection_field = self._field
        if cfg.injection_sigma_hit_m > 0 and cfg.injection_sigma_hit_m != cfg.sigma_hit_m:
            self._injection_field = LikelihoodField.from_map(
                occ_map, z_hit=cfg.z_hit, z_rand=cfg.z_rand, sigma_hit_m=cfg.injection_sigma_hit_m,
                max_dist_m=cfg.laser_likelihood_max_dist_m, range_max_m=cfg.laser_max_range_m,
            )  # fmt: skip
        self._noise = OdometryNoise(cfg.alpha1, cfg.alpha2, cfg.alpha3, cfg.alpha4)
        self._particles: np.ndarray | None = None  # (P, 3) map frame
        self._weights = np.zeros(0)
        self._odom_at_update: np.ndarray | None = None  # None: the next scan forces an update
        self._last_stamp = -math.inf
        self._w_slow = self._w_fast = 0.0
        self._n_weighed = 0  # sensor updates averaged into w_slow / w_fast since the reset
        self._updates_since_resample = 0
        self._estimate: Estimate | None = None
        self._map_from_odom: np.ndarray | None = None
        self._beams = np.zeros((0, 2))  # the last update's beams, for scored injection
        self._best_ll = math.nan  # the last sensor update's best log-likelihood per beam
        self._fit_level = 0.0  # slow average of _best_ll: the belief's usual fit
        self._poor_fit_run = 0  # consecutive updates with _best_ll below it by poor_fit_nats
        self.last_recovery: RecoveryStats | None = None  # the last resampling's recovery
        self.injected_total = 0  # particles injected since construction
        self.gated_total = 0  # injection candidates the evidence gate refused
        self._global_pending = False  # global_localise(): the next scan picks the candidates

    # --- state --------------------------------------------------------------------------------

    @property
    def particles(self) -> np.ndarray:
        return np.empty((0, 3)) if self._particles is None else self._particles.copy()

    @property
    def weights(self) -> np.ndarray:
        return self._weights.copy()

    @property
    def estimate(self) -> Estimate | None:
        """Latest estimate, from the last filter update (it does not follow odometry)."""
        return self._estimate

    @property
    def map_from_odom(self) -> np.ndarray | None:
        """(x, y, yaw) correction: robot_in_map = compose(map_from_odom, robot_in_odom)."""
        return None if self._map_from_odom is None else self._map_from_odom.copy()

    def pose_in_map(self, odom_pose: np.ndarray) -> np.ndarray | None:
        """The current pose at any odometry sample, between filter updates too."""
        if self._map_from_odom is None:
            return None
        return compose(self._map_from_odom, _as_pose(odom_pose))

    # --- (re)initialisation -------------------------------------------------------------------

    def initialise(self, pose: np.ndarray, cov: np.ndarray) -> None:
        """Particles ~ N(pose, cov) in the map frame; the next scan forces an update."""
        mean, cov = _check_initial_pose(pose, cov, spec=self._spec)
        draws = self._rng.multivariate_normal(mean, cov, self._cfg.max_particles, method="eigh")
        self._reset(draws)

    def global_localise(self) -> None:
        """Particles spread uniformly over the map's free space; the next scan forces an update.
        With ``global_candidates`` > 0 the next scan with enough points replaces them by the
        ``max_particles`` best of that many uniform candidates before weighing them."""
        self._reset(self._free.sample(self._cfg.max_particles, rng=self._rng))
        self._global_pending = self._cfg.global_candidates > 0

    def _reset(self, particles: np.ndarray) -> None:
        self._global_pending = False
        self._particles = particles
        self._weights = np.full(particles.shape[0], 1.0 / particles.shape[0])
        self._odom_at_update = None
        self._w_slow = self._w_fast = 0.0
        self._n_weighed = 0  # sensor updates averaged into w_slow / w_fast since the reset
        self._updates_since_resample = 0
        self._best_ll = math.nan
        self._fit_level, self._poor_fit_run = 0.0, 0

    # --- the filter ---------------------------------------------------------------------------

    def update(
        self, odom_pose: np.ndarray, scan_points_base: np.ndarray, *, stamp: float
    ) -> Estimate | None:
        """One odometry + scan pair (scan points (K, 2) in the base frame, metres)."""
        odom = _as_pose(odom_pose)
        points = _check_points(scan_points_base)
        if not math.isfinite(stamp) or stamp < self._last_stamp:
            raise StampError(f"stamp {stamp} is not finite or precedes {self._last_stamp}")
        if self._particles is None:
            raise NotInitialisedError("call initialise() or global_localise() first")
        self._last_stamp = stamp
        if self._odom_at_update is not None:
            if not self._moved_enough(self._odom_at_update, odom):
                return None
            self._particles = sample_odometry_motion(
                self._particles, odom_from=self._odom_at_update, odom_to=odom,
                noise=self._noise, rng=self._rng,
            )  # fmt: skip
        self._odom_at_update = odom
        return self._correct(odom, _select_beams(points, max_beams=self._cfg.max_beams), stamp)

    def _moved_enough(self, odom_at_update: np.ndarray, odom: np.ndarray) -> bool:
        step = relative(odom_at_update, odom)
        return bool(
            math.hypot(step[0], step[1]) >= self._cfg.update_min_d_m
            or abs(step[2]) >= self._cfg.update_min_a_rad
        )

    def _correct(self, odom: np.ndarray, beams: np.ndarray, stamp: float) -> Estimate:
        """Sensor update, estimate, map → odom correction, and resampling when due."""
        assert self._particles is not None
        measured = beams.shape[0] >= self._cfg.min_scan_points
        self._beams = beams
        if measured and self._global_pending:
            self._particles = self._best_candidates(
                self._cfg.max_particles, max(self._cfg.global_candidates, self._cfg.max_particles))
            self._weights = np.full(self._cfg.max_particles, 1.0 / self._cfg.max_particles)
            self._global_pending = False
        if measured:
            self._weigh(beams)
        estimate = weighted_estimate(
            self._particles, self._weights,
            cluster_radius_m=self._cfg.estimate_cluster_radius_m, stamp=stamp,
        )  # fmt: skip
        self._estimate = estimate
        self._map_from_odom = compose(estimate.pose, invert(odom))
        self._updates_since_resample += 1
        if measured and self._updates_since_resample >= self._cfg.resample_interval:
            self._resample()
            self._updates_since_resample = 0
        return estimate

    def _weigh(self, beams: np.ndarray) -> None:
        assert self._particles is not None
        log_l = self._field.log_weights(
            self._particles, beams, combination=self._cfg.beam_combination
        )
        if self._cfg.beam_combination == "product":
            per_beam = np.exp(log_l / beams.shape[0])  # geometric mean over beams
        else:
            per_beam = np.exp(log_l)  # AMCL's 1 + Σ p³
        w_avg = float(self._weights @ per_beam)
        self._n_weighed += 1
        self._w_slow = _smoothed(self._w_slow, w_avg, alpha=self._cfg.recovery_alpha_slow,
                                 n=self._n_weighed)
        self._w_fast = _smoothed(self._w_fast, w_avg, alpha=self._cfg.recovery_alpha_fast,
                                 n=self._n_weighed)
        self._best_ll = float(log_l.max()) / beams.shape[0]
        cfg = self._cfg
        poor = self._n_weighed > 1 and cfg.injection_poor_fit_nats > 0 \
            and self._best_ll < self._fit_level - cfg.injection_poor_fit_nats
        self._poor_fit_run = self._poor_fit_run + 1 if poor else 0
        self._fit_level = _smoothed(self._fit_level, self._best_ll,
                                    alpha=cfg.recovery_alpha_slow, n=self._n_weighed)
        log_w = np.log(np.maximum(self._weights, 1e-300)) + log_l
        w = np.exp(log_w - log_w.max())
        self._weights = w / w.sum()

    def _inject(self, n: int) -> np.ndarray:
        """(n, 3) random particles: uniform over the free space, or (injection_candidates > 0)
        the n best of n × injection_candidates uniform candidates under the current scan."""
        cfg, rng = self._cfg, self._rng
        if cfg.injection_candidates == 0 or n == 0:
            return self._free.sample(n, rng=rng)
        return self._best_candidates(
            n, min(n * cfg.injection_candidates, max(cfg.injection_max_candidates, n)))

    def _best_candidates(self, n: int, n_cand: int) -> np.ndarray:
        """The n of n_cand uniform free-space poses that explain the last scan best."""
        cfg = self._cfg
        candidates = self._free.sample(n_cand, rng=self._rng)
        beams = _select_beams(self._beams, max_beams=cfg.injection_beams)
        log_l = np.empty(n_cand)
        for a in range(0, n_cand, INJECTION_CHUNK):  # bounded (chunk × beams) temporaries
            log_l[a : a + INJECTION_CHUNK] = self._injection_field.log_weights(
                candidates[a : a + INJECTION_CHUNK], beams, combination=cfg.beam_combination)
        best = np.argpartition(-log_l, n - 1)[:n] if n < n_cand else np.arange(n_cand)
        return self._refine(candidates[best], log_l[best], beams)

    def _refine(self, poses: np.ndarray, log_l: np.ndarray, beams: np.ndarray) -> np.ndarray:
        """``injection_refine`` > 0: each pose is replaced by the best of itself and that many
        Gaussian jitters around it (std-dev injection_refine_xy_m / _yaw_rad, then a third of
        it), scored with the filter's own field. A uniform candidate lands near the true pose
        often enough, but rarely within the ~0.1 m / 1 deg the sensor model rewards."""
        cfg = self._cfg
        if cfg.injection_refine == 0 or poses.shape[0] == 0:
            return poses
        if self._injection_field is not self._field:
            log_l = self._field.log_weights(poses, beams, combination=cfg.beam_combination)
        n, k = poses.shape[0], cfg.injection_refine
        for scale in (1.0, 1.0 / 3.0):
            std = scale * np.array([cfg.injection_refine_xy_m, cfg.injection_refine_xy_m,
                                    cfg.injection_refine_yaw_rad])
            jitter = poses[:, None, :] + self._rng.normal(0.0, 1.0, (n, k, 3)) * std
            jitter = jitter.reshape(n * k, 3)
            jl = np.empty(n * k)
            for a in range(0, n * k, INJECTION_CHUNK):
                jl[a : a + INJECTION_CHUNK] = self._field.log_weights(
                    jitter[a : a + INJECTION_CHUNK], beams, combination=cfg.beam_combination)
            jl = jl.reshape(n, k)
            pick = np.argmax(jl, axis=1)
            better = jl[np.arange(n), pick] > log_l
            poses = poses.copy()
            poses[better] = jitter.reshape(n, k, 3)[better, pick[better]]
            log_l = np.where(better, jl[np.arange(n), pick], log_l)
        poses[:, 2] = np.arctan2(np.sin(poses[:, 2]), np.cos(poses[:, 2]))
        return poses

    def _copy_best(self, poses: np.ndarray, ll: np.ndarray) -> np.ndarray:
        """``poses`` (as many), the injection_copied best by ``ll`` as injection_copies copies
        each in place of the worst ones, in random order (KLD trimming keeps a prefix)."""
        cfg = self._cfg
        order = np.argsort(-ll, kind="stable")
        m = min(cfg.injection_copied, poses.shape[0])
        out = np.concatenate([np.repeat(poses[order[:m]], cfg.injection_copies, axis=0),
                              poses[order[m:]]])[: poses.shape[0]]
        return out[self._rng.permutation(out.shape[0])]

    def _trickle(self, best_ll: float) -> np.ndarray:
        """The trickle's particles (see AmclConfig.injection_trickle): the refined best of the
        scored local and uniform candidates that beat ``best_ll`` by the gate margin, each as
        injection_copies copies; (0, 3) when none does."""
        cfg, rng = self._cfg, self._rng
        assert self._estimate is not None
        n_local = int(round(cfg.injection_trickle * cfg.injection_trickle_local_share))
        cand = np.concatenate([
            self._free.sample(cfg.injection_trickle - n_local, rng=rng),
            self._free.around(self._estimate.pose, n_local, rng=rng,
                              std_xy_m=cfg.injection_trickle_local_xy_m,
                              std_yaw_rad=cfg.injection_trickle_local_yaw_rad)])
        if cand.shape[0] == 0:
            return cand
        beams = _select_beams(self._beams, max_beams=cfg.injection_beams)
        log_l = self._injection_field.log_weights(cand, beams, combination=cfg.beam_combination)
        m = min(cfg.injection_copied, cand.shape[0])
        best = np.argpartition(-log_l, m - 1)[:m]
        poses = self._refine(cand[best], log_l[best], beams)
        ll = self._field.log_weights(poses, self._beams, combination=cfg.beam_combination)
        better = ll / self._beams.shape[0] > best_ll + cfg.injection_gate_margin
        return np.repeat(poses[better], cfg.injection_copies, axis=0)[: cfg.max_particles]

    def _resample(self) -> None:
        cfg, rng = self._cfg, self._rng
        assert self._particles is not None
        picks = low_variance_indices(self._weights, cfg.max_particles, rng=rng)
        candidates = self._particles[rng.permutation(picks)]
        p_random = max(0.0, 1.0 - self._w_fast / self._w_slow) if cfg.use_recovery else 0.0
        drawn = injected = 0
        best_ll, cand_ll = self._best_ll, math.nan
        k = self._beams.shape[0]
        if p_random > max(0.0, cfg.injection_min_p):
            inject = rng.random(cfg.max_particles) < p_random
            drawn = int(inject.sum())
            poses = self._inject(drawn)
            if drawn and k > 0:
                ll = self._field.log_weights(poses, self._beams,
                                             combination=cfg.beam_combination) / k
                cand_ll = float(ll.max())
                poor_fit = cfg.injection_poor_fit_nats > 0 \
                    and self._poor_fit_run >= cfg.injection_poor_fit_updates
                if cfg.injection_gate_margin > 0 and not poor_fit \
                        and not cand_ll > best_ll + cfg.injection_gate_margin:  # NaN: closed
                    inject[:] = False
                    poses = poses[:0]
                elif cfg.injection_copies > 1:
                    poses = self._copy_best(poses, ll)
            candidates[inject] = poses
            injected = int(inject.sum())
        self.gated_total += drawn - injected
        trickled = 0
        if cfg.injection_trickle > 0 and injected == 0 and k > 0 and self._estimate is not None:
            poses = self._trickle(best_ll)
            trickled = poses.shape[0]
            candidates[:trickled] = poses  # at the front: KLD trimming keeps a prefix
            injected = trickled
        self.injected_total += injected
        self.last_recovery = RecoveryStats(self._last_stamp, self._w_slow, self._w_fast,
                                           p_random, drawn, injected, best_ll, cand_ll, trickled)
        n = kld_sample_count(
            candidates, bin_xy_m=cfg.kld_bin_xy_m, bin_yaw_rad=cfg.kld_bin_yaw_rad,
            err=cfg.kld_err, z=cfg.kld_z, n_min=cfg.min_particles,
        )  # fmt: skip
        self._particles = candidates[:n]
        self._weights = np.full(n, 1.0 / n)


def _smoothed(average: float, sample: float, *, alpha: float, n: int) -> float:
    """Exponential moving average of the ``n``-th sample, with rate max(alpha, 1/n): the plain
    mean of the samples so far until there are 1/alpha of them. A plain EMA started at the
    first sample keeps that sample's weight for ~1/alpha updates; after a (re)initialisation
    the first likelihoods are low (the particles are spread), so w_slow stayed far below the
    tracking level for minutes (alpha_slow 0.001-0.01) and a kidnapping that dropped the fit
    to a wrong but better-than-that pose never triggered injection."""
    return average + max(alpha, 1.0 / n) * (sample - average)


def points_from_ranges(
    ranges_m: np.ndarray, angles_rad: np.ndarray, *, range_max_m: float
) -> np.ndarray:
    """(K, 2) base-frame points of a scan's returns. +inf ranges mean "no return" (REP-117)
    and are skipped, as are ranges ≥ range_max_m; NaN, −inf or a length mismatch raise."""
    ranges = np.asarray(ranges_m, dtype=np.float64)
    angles = np.asarray(angles_rad, dtype=np.float64)
    if ranges.ndim != 1 or ranges.shape != angles.shape:
        raise ScanInputError(f"{ranges.shape} ranges do not match {angles.shape} angles")
    if np.isnan(ranges).any() or np.isneginf(ranges).any() or not np.isfinite(angles).all():
        raise ScanInputError("scan ranges contain NaN or -inf, or angles are not finite")
    hit = ranges < range_max_m
    return np.stack([ranges[hit] * np.cos(angles[hit]), ranges[hit] * np.sin(angles[hit])], axis=1)


def _select_beams(points: np.ndarray, *, max_beams: int) -> np.ndarray:
    """At most ``max_beams`` points evenly spread in azimuth order (AMCL's beam step)."""
    if points.shape[0] <= max_beams:
        return points
    order = np.argsort(np.arctan2(points[:, 1], points[:, 0]), kind="stable")
    step = (points.shape[0] - 1) / (max_beams - 1)
    return points[order[(np.arange(max_beams) * step).astype(np.intp)]]


def _as_pose(pose: object) -> np.ndarray:
    try:
        arr = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise OdometryInputError(f"pose is not numeric: {exc}") from exc
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise OdometryInputError(f"pose must be 3 finite numbers (x, y, yaw), got {arr!r}")
    return arr


def _check_points(points: object) -> np.ndarray:
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.issubdtype(arr.dtype, np.floating):
        raise ScanInputError(f"scan points must be float (K, 2), got {arr.dtype} {arr.shape}")
    if not np.isfinite(arr).all():
        raise ScanInputError("scan points contain NaN or inf")
    return arr.astype(np.float64, copy=False)


def _check_initial_pose(pose: object, cov: object, *, spec) -> tuple[np.ndarray, np.ndarray]:
    try:
        mean = _as_pose(pose)
    except OdometryInputError as exc:
        raise InitialPoseError(str(exc)) from exc
    if not spec.contains(mean[0], mean[1]):
        raise InitialPoseError(f"initial pose ({mean[0]:.2f}, {mean[1]:.2f}) is outside the map")
    c = np.asarray(cov, dtype=np.float64)
    if c.shape != (3, 3) or not np.isfinite(c).all() or not np.allclose(c, c.T):
        raise InitialPoseError("initial covariance must be a finite symmetric 3x3 matrix")
    if np.linalg.eigvalsh(c).min() < -1e-12:
        raise InitialPoseError("initial covariance is not positive semi-definite")
    return mean, c
