"""Parameters of the AMCL-class particle filter, defaults in this one place.

Defaults are Nav2 ``nav2_amcl`` code defaults unless marked otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class AmclConfig:
    # particle count: KLD sampling (Fox 2003) between the bounds
    min_particles: int = 500
    max_particles: int = 2000
    kld_err: float = 0.05  # Nav2 pf_err
    kld_z: float = 0.99  # Nav2 pf_z, used as the normal quantile value itself, exactly as AMCL does
    kld_bin_xy_m: float = 0.5
    kld_bin_yaw_rad: float = math.radians(10.0)
    # when to run the filter
    update_min_d_m: float = 0.25
    update_min_a_rad: float = 0.2
    resample_interval: int = 1
    # odometry motion model (Thrun et al., Probabilistic Robotics, Table 5.6)
    alpha1: float = 0.2  # rotation noise from rotation
    alpha2: float = 0.2  # rotation noise from translation
    alpha3: float = 0.2  # translation noise from translation
    alpha4: float = 0.2  # translation noise from rotation
    # likelihood-field sensor model (Probabilistic Robotics, Table 6.3)
    z_hit: float = 0.5
    z_rand: float = 0.5
    sigma_hit_m: float = 0.2
    laser_likelihood_max_dist_m: float = 2.0
    laser_max_range_m: float = 20.0  # ours: the perception scan's range (Nav2: the laser's own)
    max_beams: int = 60
    beam_combination: Literal["product", "cube_sum"] = "product"  # cube_sum = AMCL's Σ pz³
    min_scan_points: int = 5  # fewer: motion-only update
    # recovery by random-particle injection (Thrun Table 8.3). ON here with the ROS1-suggested
    # values; Nav2's defaults are 0.0 / 0.0, i.e. recovery off.
    use_recovery: bool = True
    recovery_alpha_slow: float = 0.001
    recovery_alpha_fast: float = 0.1
    # ours: where injected particles go. 0 = uniformly over the free space (AMCL / Nav2). N > 0 =
    # drawn from N uniform candidates per injected particle, keeping the ones that explain the
    # current scan best (``injection_beams`` beams) — a sensor-based proposal in the spirit of
    # Thrun et al.'s Mixture-MCL (AIJ 2001) / Lenser & Veloso's sensor resetting (2000): in a
    # large open map a uniform draw almost never lands near the true pose.
    injection_candidates: int = 0
    injection_beams: int = 30
    injection_max_candidates: int = 100_000  # bound on the candidates scored per resampling
    injection_sigma_hit_m: float = 0.0  # candidates' likelihood-field std-dev; 0: sigma_hit_m
    # ours: each kept candidate is refined by ``injection_refine`` Gaussian jitters (two rounds,
    # the second at a third of these std-devs) scored with the filter's own field; 0 = off
    injection_refine: int = 0
    injection_refine_xy_m: float = 0.2
    injection_refine_yaw_rad: float = 0.03
    # ours: the ``injection_copied`` best injected candidates enter as ``injection_copies``
    # particles each (1 = each once, as AMCL). A single particle, even one on the true pose,
    # rarely outlives its next motion update: an on-the-spot turn of 0.1 rad draws a yaw noise
    # of ~1.5 deg (alpha1 0.05), which at 10-20 m ranges moves the beams off the sharp peak
    # (sigma_hit 0.1 m), and KLD trimming keeps a random ~25 % of the set; its copies spread
    # by the motion noise and some of them stay on the peak.
    injection_copies: int = 1
    injection_copied: int = 5
    # ours: the trickle. At a resampling that injected nothing (no dip above injection_min_p, or
    # the gate closed) score this many candidates (0 = off) — injection_trickle_local_share of
    # them ~ N(estimate, local std-devs), the rest uniform over the free space —, refine the
    # injection_copied best, and put in, as injection_copies particles each, those that fit the
    # scan better than the belief's best particle by injection_gate_margin per beam (the
    # evidence gate, without its poor-fit way open). A kidnapped filter that has settled on a
    # wrong mode no longer dips (w_fast recovers on the concentrated cloud), so injection had
    # stopped for good; the local share finds the neighbouring true pose along a direction the
    # scan barely constrains (open ground, one long fence in range), where on-the-spot turns add
    # almost no translation noise to explore it.
    injection_trickle: int = 0
    injection_trickle_local_share: float = 0.5
    injection_trickle_local_xy_m: float = 1.0
    injection_trickle_local_yaw_rad: float = 0.05
    # ours: inject only when p_random = 1 - w_fast / w_slow exceeds this (0 = whenever it is
    # positive, as AMCL). While tracking, p_random dips to ~0.07 indoors; in a symmetric room
    # scored candidates then land on the mirror poses and can win (a false relocalisation)
    injection_min_p: float = 0.0
    # ours: the evidence gate. The drawn particles enter the set only when the best of them
    # explains the current scan clearly better than the belief's best particle: mean
    # log-likelihood per beam (the update's beams, the filter's field) higher by more than this
    # margin (0 = off: drawn particles always enter, as AMCL). w_fast / w_slow dip whenever the
    # cloud spreads (turns on the spot), even while its best particle fits every beam; in a
    # symmetric room mirror poses then fit exactly as well and must never enter. A kidnapped
    # belief fits badly, so candidates near the true pose pass (all of them: recovery needs the
    # mediocre ones too, the filter refines them over the next updates).
    injection_gate_margin: float = 0.0
    # ours: the gate's second way open: the belief's best particle has fitted worse than its
    # usual level (a slow average of it, rate recovery_alpha_slow) by more than this many nats
    # per beam for ``injection_poor_fit_updates`` consecutive updates (0 = off). After a
    # kidnapping the filter can settle on a wrong pose that fits mediocrely while no candidate
    # is yet clearly better; a correct belief keeps its usual fit (symmetric room or not).
    injection_poor_fit_nats: float = 0.0
    injection_poor_fit_updates: int = 3
    # ours: global localisation. 0 = max_particles uniform particles weighed by the next scan
    # (AMCL). N > 0 = the next scan picks the max_particles best of N uniform candidates.
    global_candidates: int = 0
    # output: weighted mean of the particles within this radius of the heaviest one
    estimate_cluster_radius_m: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.min_particles <= self.max_particles:
            raise ValueError("AmclConfig: need 0 < min_particles <= max_particles")
        if self.beam_combination not in ("product", "cube_sum"):
            raise ValueError(f"AmclConfig: unknown beam_combination {self.beam_combination!r}")
        positive = (self.sigma_hit_m, self.laser_likelihood_max_dist_m, self.laser_max_range_m,
                    self.kld_err, self.kld_bin_xy_m, self.kld_bin_yaw_rad)  # fmt: skip
        if min(positive) <= 0 or self.max_beams < 2 or self.resample_interval < 1:
            raise ValueError("AmclConfig: sigma, distances, KLD bins, max_beams must be > 0")
        if min(self.alpha1, self.alpha2, self.alpha3, self.alpha4, self.z_hit, self.z_rand) < 0:
            raise ValueError("AmclConfig: alphas and z weights must be >= 0")
        if self.injection_candidates < 0 or self.injection_beams < 2 or self.global_candidates < 0 \
                or self.injection_max_candidates < 1 or self.injection_refine < 0 \
                or min(self.injection_refine_xy_m, self.injection_refine_yaw_rad) < 0:
            raise ValueError("AmclConfig: injection_candidates >= 0, injection_beams >= 2")
        if self.injection_copies < 1 or self.injection_copied < 1 or self.injection_trickle < 0 \
                or not 0 <= self.injection_trickle_local_share <= 1 \
                or min(self.injection_trickle_local_xy_m, self.injection_trickle_local_yaw_rad) < 0:
            raise ValueError("AmclConfig: need injection_copies, _copied >= 1, injection_trickle "
                             ">= 0, 0 <= injection_trickle_local_share <= 1, std-devs >= 0")
        if self.injection_poor_fit_nats < 0 or self.injection_poor_fit_updates < 1:
            raise ValueError("AmclConfig: need injection_poor_fit_nats >= 0, _updates >= 1")
        if self.injection_gate_margin < 0:
            raise ValueError("AmclConfig: need injection_gate_margin >= 0")
        if not 0 <= self.injection_min_p < 1:
            raise ValueError("AmclConfig: need 0 <= injection_min_p < 1")
        if not 0 <= self.recovery_alpha_slow < self.recovery_alpha_fast <= 1:
            raise ValueError("AmclConfig: need 0 <= recovery_alpha_slow < recovery_alpha_fast <= 1")
