"""localizer service configuration: every service-level default in one place.

The particle filter's own parameters (particles, alphas, sensor model) keep their defaults in
``services.localizer.amcl.config.AmclConfig``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from common.config import option
from services.localizer.amcl import AmclConfig

METHODS = ("amcl", "odometry", "ground_truth")
# env overrides that restore plain AMCL recovery (the defaults before 2026-12-15's evidence
# gate: Nav2's update thresholds, uniform injection whenever w_fast < w_slow); for comparisons
PLAIN_AMCL_FIELDS = ("update_min_d_m", "update_min_a_rad", "recovery_alpha_slow",
                     "recovery_alpha_fast", "injection_candidates", "injection_refine",
                     "injection_min_p", "injection_gate_margin", "injection_poor_fit_nats",
                     "injection_copies", "injection_trickle")
PLAIN_AMCL_PROFILE = {f"COVNAV_LOCALIZER_AMCL_{name.upper()}": str(getattr(AmclConfig(), name))
                      for name in PLAIN_AMCL_FIELDS}


@dataclass(frozen=True)
class LocalizerConfig:
    method: str = option("amcl", "amcl: particle filter on odom + perception/scan + map; "
                                 "odometry: dead reckoning from the initial pose (drift baseline); "
                                 "ground_truth: republish the sim's true pose (a debugging aid)")
    position_std_m: float = option(0.01, "ground_truth: std-dev reported in the covariance [m]")
    yaw_std_rad: float = option(0.01, "ground_truth: std-dev reported in the covariance [rad]")
    # amcl / odometry: where the belief starts (services/localizer/initial_pose.py). Nobody has
    # to say: the sim's initial-pose hint (sim/initial_pose), else global localisation.
    initial_pose: tuple[float, ...] = option((), "amcl / odometry: explicit initial pose x,y,yaw "
                                                 "(map frame [m, m, rad]); empty: the "
                                                 "initial-pose hint, else global localisation")
    initial_pose_wait_s: float = option(3.0, "amcl / odometry: without a belief, wait this long "
                                             "for the initial-pose hint (sim s from the first "
                                             "odometry; the sim sends it at 1 Hz), then amcl "
                                             "localises globally")
    initial_std_xy_m: float = option(0.2, "amcl: initial pose std-dev in x and y [m]")
    initial_std_yaw_rad: float = option(0.1, "amcl: initial pose std-dev in yaw [rad]")
    start_global: bool = option(False, "amcl: start with global localisation (ignore the hint)")
    seed: int = option(0, "amcl: seed of the particle filter's random generator")
    max_odom_gap_s: float = option(0.1, "amcl: reject a scan with no odometry this close [sim s]")
    odom_history_s: float = option(2.0, "amcl: odometry kept to match scan stamps [sim s]")
    pose_at_odom_rate: bool = option(True, "amcl: publish the pose at every odometry sample "
                                         "(map_from_odom ∘ odom), not only once per scan")
    # amcl_<name> overrides AmclConfig.<name> (whose defaults are Nav2's). Tuned here to the
    # simulator's skid-steer odometry (1 % noise, 1 % yaw slip): Nav2's alphas of 0.2 spread the
    # particles by ~9 cm per 0.2 rad of on-the-spot turning (α4), and coverage turns a lot.
    amcl_alpha1: float = option(0.05, "amcl: rotation noise from rotation (Nav2 0.2)")
    amcl_alpha2: float = option(0.05, "amcl: rotation noise from translation (Nav2 0.2)")
    amcl_alpha3: float = option(0.05, "amcl: translation noise from translation (Nav2 0.2)")
    amcl_alpha4: float = option(0.01, "amcl: translation noise from rotation (Nav2 0.2)")
    amcl_sigma_hit_m: float = option(0.1, "amcl: likelihood-field std-dev [m] (Nav2 0.2)")
    amcl_max_beams: int = option(60, "amcl: beams used per update (Nav2 60)")
    # Kidnap recovery (docs/results_localizer.md): faster filter updates and averages, scored and
    # refined injection (plain AMCL's uniform draw over outdoor_open's ~1700 m² almost never
    # lands near the robot: 1/14 live kidnaps recovered within 10 s), injection only for dips
    # deeper than injection_min_p, and the evidence gate: the drawn particles enter only when
    # the best of them explains the scan better than the belief's best particle by
    # injection_gate_margin nats per beam. Without the gate, the dips of a correctly localised
    # coverage mission (the particle cloud spread by on-the-spot turns, its best particle
    # still fitting every beam) injected indoor_square's mirror poses, which fit as well, and
    # the estimate jumped to them (max error 4.5 m); with it no particle is injected in such a
    # mission (replayed: 0 of 981 drawn), while after a kidnap the gap is 0.3-2.3 nats/beam.
    # The gate's second way open (poor fit: the belief's best particle 0.2 nats/beam below its
    # usual level for 3 updates in a row) keeps candidates flowing while a kidnapped filter
    # sits on a mediocre wrong pose (replayed outdoor kidnaps, seeds 0-5, worst recovery per
    # seed: gate alone 5.1-8.8 s, median 7.4 s; with it 2.7-8.8 s, median 4.7 s; live 12/14 ->
    # 14/14 within 10 s); outdoor tracking stays below it (longest run 1), indoor never nears it.
    amcl_update_min_d_m: float = option(0.15, "amcl: filter after this much travel [m] "
                                              "(Nav2 0.25)")
    amcl_update_min_a_rad: float = option(0.1, "amcl: filter after this much turn [rad] "
                                               "(Nav2 0.2)")
    amcl_recovery_alpha_slow: float = option(0.01, "amcl: long-term likelihood average rate "
                                                   "(ROS1 suggestion 0.001)")
    amcl_recovery_alpha_fast: float = option(0.3, "amcl: short-term likelihood average rate "
                                                  "(ROS1 suggestion 0.1)")
    amcl_injection_candidates: int = option(100, "amcl: scored uniform candidates per injected "
                                                 "particle (0 = uniform injection as AMCL)")
    amcl_injection_refine: int = option(20, "amcl: jittered copies that refine each injected "
                                            "candidate against the scan (0 = off)")
    amcl_injection_min_p: float = option(0.1, "amcl: inject only when 1 - w_fast/w_slow "
                                              "exceeds this (0 = whenever positive, as AMCL)")
    amcl_injection_gate_margin: float = option(0.05, "amcl: evidence gate: inject only when the "
                                                     "best drawn particle beats the belief's "
                                                     "best by this log-likelihood per beam "
                                                     "(0 = off, as AMCL)")
    amcl_injection_poor_fit_nats: float = option(0.2, "amcl: the gate also opens when the "
                                                      "belief's best particle fits this much "
                                                      "below its usual level per beam ...")
    amcl_injection_poor_fit_updates: int = option(3, "amcl: ... for this many updates in a row")
    # Copies and the trickle (AmclConfig.injection_copies / injection_trickle): the kidnap e2e
    # test (outdoor_open, turning on the spot, teleported 3 m) failed 3 of 26 runs. The filter
    # settled on a wrong mode — 0.4-1.3 m off along the one long fence in range (once reported:
    # the yard's point mirror 18 m away) — fitting ~0.3 nats/beam worse than the true pose; w_fast
    # recovered on the concentrated cloud, p_random fell below injection_min_p and nothing was
    # drawn again. Candidates on the true pose had been drawn (and let in) before that, but
    # each as one particle, which the next turn's motion noise took off the likelihood peak.
    # Replayed (16 recorded live runs x 8 filter seeds): 15/128 not recovered within 20 s ->
    # 0/128, median 0.88 -> 0.58 s, p90 6.8 -> 1.0 s; indoor_square mission replay (8 seeds):
    # nothing injected either way, mean error 0.43 -> 0.41 cm. Cost ~1 ms per resampling.
    amcl_injection_copies: int = option(20, "amcl: copies of each of the 5 best injected "
                                            "candidates (1 = each once, as AMCL)")
    amcl_injection_trickle: int = option(1000, "amcl: scored candidates per resampling that "
                                               "injected nothing, half near the estimate; "
                                               "those beating the belief by the gate margin "
                                               "enter (0 = off)")
    amcl_global_candidates: int = option(100_000, "amcl: global localisation keeps the best "
                                                  "max_particles of this many scored candidates")

    def amcl(self) -> AmclConfig:
        """The particle filter's parameters: AmclConfig defaults with the amcl_* overrides."""
        prefix = "amcl_"
        return AmclConfig(**{f.name[len(prefix):]: getattr(self, f.name)
                             for f in dataclasses.fields(self) if f.name.startswith(prefix)})

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown localizer method {self.method!r} ({', '.join(METHODS)})")
        if min(self.initial_std_xy_m, self.initial_std_yaw_rad) < 0:
            raise ValueError("initial std-devs must be >= 0")
        if not 0 < self.max_odom_gap_s < self.odom_history_s:
            raise ValueError("need 0 < max_odom_gap_s < odom_history_s")
        if len(self.initial_pose) not in (0, 3):
            raise ValueError(f"initial_pose is x,y,yaw (3 numbers), got {self.initial_pose}")
        if self.initial_pose and self.start_global:
            raise ValueError("initial_pose and start_global exclude each other")
        if not self.initial_pose_wait_s >= 0:
            raise ValueError("initial_pose_wait_s must be >= 0")
        self.amcl()  # AmclConfig validates the overrides


def plain_amcl(cfg: LocalizerConfig) -> LocalizerConfig:
    """``cfg`` with PLAIN_AMCL_PROFILE applied: AmclConfig's plain-AMCL values of those fields."""
    plain = AmclConfig()
    return dataclasses.replace(cfg, **{f"amcl_{name}": getattr(plain, name)
                                       for name in PLAIN_AMCL_FIELDS})
